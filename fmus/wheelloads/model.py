"""Equivalent dynamic wheel loads (EDWL): where every traffic vehicle's wheels press the deck.

Owns the physics of the WheelLoads FMU: the wheel geometry and static loads of the three
vehicle types, the EDWL table (dynamic wheel loads against front-axle position, per type,
lane, tyre-path entry and speed) with its NPZ file format and its interpolation, and the map
from traffic slots to wheels. No FMI here. docs/traffic_on_bridge.md derives and checks it.

Signs and units (docs/conventions.md): x along the road (m, the bridge from 0 to L), y lateral
(m, + left), Fz the load a wheel puts on the deck (N, + down), Fy the lateral force on the deck
(N, + y). A *dynamic* load is the contact force minus the static wheel load.

Wheels: a heavy truck (type 1) has 4, in Truck18's order (1 front-left, 2 front-right,
3 rear-left, 4 rear-right); a light truck (2) and a car (3) have 1, on the lane centre, as the
QuarterCar. Wheels are numbered over all slots in slot order (slots 1..N, heavy first, as the
Traffic FMU numbers them), so slot k's wheels are contiguous.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fmus.common.arrays import clip

TYPE_NAMES = {1: "heavy", 2: "light", 3: "car"}
DEFAULTS_FILE = Path(__file__).with_name("vehicle_defaults.json")
SCHEMA = "vbi.edwl/1"
PARK_X = -1000.0  # m: where the wheels of an empty slot are put, far from any deck


@dataclass(frozen=True)
class VehicleGeometry:
    """Wheels of one vehicle type.

    Attributes
    ----------
    static_load : ndarray, shape (n_wheels,)
        Static wheel loads, N (+ down).
    offset : ndarray
        Distance of each wheel behind the front axle, m (>= 0).
    lateral : ndarray
        Lateral position of each wheel left of the lane centre, m.
    """

    static_load: np.ndarray
    offset: np.ndarray
    lateral: np.ndarray

    @property
    def n_wheels(self) -> int:
        return int(self.static_load.size)

    def check(self, name: str, component: str = "WheelLoads") -> None:
        """Raise ValueError naming the first wheel value that is not finite or out of range."""
        sizes = {self.static_load.size, self.offset.size, self.lateral.size}
        if len(sizes) != 1 or self.static_load.size == 0:
            raise ValueError(f"{component}: {name} wheel arrays have sizes {sorted(sizes)}")
        for what, values, low in (
            ("static_load", self.static_load, 0.0),
            ("offset", self.offset, 0.0),
            ("lateral", self.lateral, None),
        ):
            for i, value in enumerate(values, start=1):
                if not math.isfinite(float(value)) or (low is not None and value < low):
                    rule = "a finite number" if low is None else f"finite and >= {low:g}"
                    raise ValueError(
                        f"{component}: parameter {name}.wheel[{i}].{what} = {float(value)!r} "
                        f"must be {rule}"
                    )


def default_geometries(path: Path = DEFAULTS_FILE) -> dict[int, VehicleGeometry]:
    """The three types' wheels as the vehicle models compute them (``vehicle_defaults.json``).

    The file is written by ``orchestrator.studies.edwl.write_vehicle_defaults`` from
    ssp/params/{truck18,light_truck,sedan}.ssv through the vehicles' own static-equilibrium
    code (fmus/vehicles); a unit test checks that it still agrees with that code.
    """
    data = json.loads(Path(path).read_text())
    return {
        int(t): VehicleGeometry(
            np.asarray(entry["static_load"], dtype=float),
            np.asarray(entry["offset"], dtype=float),
            np.asarray(entry["lateral"], dtype=float),
        )
        for t, entry in data["types"].items()
    }


# ------------------------------------------------------------------------ the EDWL table
def bracket(
    grid: np.ndarray, value: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Indices i0, i1 and weights w0, w1 of linear interpolation on an ascending grid.

    Outside the grid the nearest end holds (weight 1 on it, no extrapolation).
    """
    grid = np.asarray(grid, dtype=float)
    value = np.asarray(value, dtype=float)
    j = clip(np.searchsorted(grid, value, side="right") - 1, 0, grid.size - 1)
    i1 = np.minimum(j + 1, grid.size - 1)
    span = grid[i1] - grid[j]
    w1 = np.where(span > 0.0, (value - grid[j]) / np.where(span > 0.0, span, 1.0), 0.0)
    w1 = clip(w1, 0.0, 1.0)
    return j, i1, 1.0 - w1, w1


def speed_weights(
    speeds: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Indices and weights of linear interpolation in speed.

    Between two grid speeds: linear. Below the lowest: linear to zero dynamic load at v = 0
    (both indices the lowest speed, weights v/s_1 and 0). Above the highest: the highest
    speed's entry (no extrapolation).

    Returns
    -------
    i0, i1 : ndarray of int
        Speed indices.
    w0, w1 : ndarray of float
        Their weights.
    """
    speeds = np.asarray(speeds, dtype=float)
    v = np.maximum(np.asarray(v, dtype=float), 0.0)
    j, i1, w0, w1 = bracket(speeds, v)
    low = v < speeds[0]
    w0 = np.where(low, v / speeds[0], w0)
    w1 = np.where(low, 0.0, w1)
    return j, i1, w0, w1


@dataclass
class EdwlTable:
    """Dynamic wheel loads of single-vehicle coupled runs, on a uniform front-axle grid.

    Attributes
    ----------
    x : ndarray, shape (n_x,)
        Front-axle positions, m, uniform (spacing ``dx``).
    speeds : ndarray, shape (n_v,)
        Speed grid, m/s, ascending, > 0.
    lane_y : ndarray, shape (n_lanes,)
        Lateral lane centres of the table's lanes, m.
    dfz, dfy : dict type -> ndarray, shape (n_lanes, n_entries, n_v, n_wheels, n_x)
        Dynamic vertical and lateral load of each wheel (N) on the table's road (roughness
        phi_ref), as functions of the front-axle position; zero outside the grid.
    dfz0, dfy0 : dict type -> ndarray, same shapes
        The same on a perfectly smooth road: what the bridge's deflection and the truck's
        "S" path cause alone (zeros for a type run on the rough road only). For a linear
        vehicle on a linear bridge the loads on a road of roughness phi are exactly
        D0 + sqrt(phi / phi_ref) (D - D0) (``combined``).
    s_path : dict type -> ndarray, shape (n_entries, 3)
        Amplitude (m), wavelength (m) and phase (rad) of the lateral "S" path of each entry's
        vehicle (Truck18, eq. 5); zeros for vehicles without one.
    geometry : dict type -> VehicleGeometry
        The wheels of the vehicle that produced the loads.
    meta : dict
        How the table was built (road, bridge, vehicles, step; ``orchestrator.studies.edwl``).
    """

    x: np.ndarray
    speeds: np.ndarray
    lane_y: np.ndarray
    dfz: dict[int, np.ndarray]
    dfy: dict[int, np.ndarray]
    dfz0: dict[int, np.ndarray]
    dfy0: dict[int, np.ndarray]
    s_path: dict[int, np.ndarray]
    geometry: dict[int, VehicleGeometry]
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.x = np.asarray(self.x, dtype=float)
        self.speeds = np.asarray(self.speeds, dtype=float)
        self.lane_y = np.asarray(self.lane_y, dtype=float)
        self._combined: dict[tuple[int, float], np.ndarray] = {}
        self.check()

    @property
    def dx(self) -> float:
        return float(self.x[1] - self.x[0])

    @property
    def types(self) -> list[int]:
        return sorted(self.dfz)

    def n_entries(self, vtype: int) -> int:
        """Tyre-path entries of a type (1 for vehicles without a random path)."""
        return int(self.dfz[vtype].shape[1])

    def check(self, where: str = "EDWL table") -> None:
        """Raise ValueError naming the first inconsistent array."""
        if self.x.ndim != 1 or self.x.size < 2:
            raise ValueError(f"{where}: x grid needs >= 2 points, has shape {self.x.shape}")
        steps = np.diff(self.x)
        if not (np.all(steps > 0) and np.allclose(steps, steps[0], rtol=1e-9, atol=0.0)):
            raise ValueError(f"{where}: x grid is not uniform and ascending")
        if self.speeds.size == 0 or np.any(self.speeds <= 0) or np.any(np.diff(self.speeds) <= 0):
            raise ValueError(f"{where}: speeds {self.speeds.tolist()} must be > 0 and ascending")
        for t in self.dfz:
            shape = (self.lane_y.size, None, self.speeds.size, self.geometry[t].n_wheels)
            arrays = (("dFz", self.dfz[t]), ("dFy", self.dfy[t]), ("dFz0", self.dfz0[t]),
                      ("dFy0", self.dfy0[t]))  # fmt: skip
            for name, arr in arrays:
                expect = shape[:1] + (arr.shape[1],) + shape[2:] + (self.x.size,)
                if arr.shape != expect or (name != "dFz" and arr.shape != self.dfz[t].shape):
                    raise ValueError(f"{where}: {name} of type {t} has shape {arr.shape}, "
                                     f"expected {expect}")  # fmt: skip
                if not np.all(np.isfinite(arr)):
                    raise ValueError(f"{where}: {name} of type {t} holds non-finite values")
            if self.s_path[t].shape != (self.dfz[t].shape[1], 3):
                raise ValueError(f"{where}: s_path of type {t} has shape {self.s_path[t].shape}")

    def lane_weights(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Lane indices and weights at lateral positions y (m): linear between lane centres.

        A vehicle changing lanes (the Traffic FMU moves y over 3 s) blends the loads of the two
        lanes, so its loads change continuously; beyond the outer lane centres that lane holds.
        """
        order = np.argsort(self.lane_y)
        i0, i1, w0, w1 = bracket(self.lane_y[order], y)
        return order[i0], order[i1], w0, w1

    def combined(self, vtype: int, scale: float) -> tuple[np.ndarray, np.ndarray]:
        """Tables of the dynamic Fz and Fy at ``scale`` = sqrt(phi / phi_ref): D0 + s (D - D0)."""
        both = self._stacked(vtype, scale)
        return both[0], both[1]

    def _stacked(self, vtype: int, scale: float) -> np.ndarray:
        """Fz and Fy tables at ``scale`` in one array (2, lanes, entries, speeds, wheels, x)."""
        key = (vtype, float(scale))
        if key not in self._combined:
            s = float(scale)
            fz, fy = self.dfz[vtype], self.dfy[vtype]
            if s != 1.0:  # at 1 the stored table itself, bit for bit
                fz = self.dfz0[vtype] + s * (fz - self.dfz0[vtype])
                fy = self.dfy0[vtype] + s * (fy - self.dfy0[vtype])
            self._combined[key] = np.stack([fz, fy])
        return self._combined[key]

    def lift_off_share(self, vtype: int, scale: float, deck_length: float) -> float:
        """Share of the table's on-deck samples where the scaled load would pull the wheel down.

        A sample is one lane, entry, speed, wheel and grid position with the wheel on the deck
        (0 <= x - offset <= ``deck_length``, m); it lifts off where static + D0 + s (D - D0)
        < 0. Scaling is exact only for a wheel that stays on the road (the vehicles are linear
        otherwise): where this share is not ~0, WheelLoads clips the load at zero and the
        time-mean load of the wheel exceeds its weight, so EDWL is outside its validity there.
        """
        g = self.geometry[vtype]
        fz = self._stacked(vtype, scale)[0]  # (lane, entry, speed, wheel, x)
        on_deck = self.x[None, :] - g.offset[:, None]  # (wheel, x)
        on_deck = (on_deck >= 0.0) & (on_deck <= deck_length)
        if not on_deck.any():
            return 0.0
        lifted = (fz + g.static_load[:, None]) < 0.0
        samples = on_deck.sum() * fz.shape[0] * fz.shape[1] * fz.shape[2]
        return float((lifted & on_deck).sum() / samples)

    def dynamic(
        self,
        vtype: int,
        y: np.ndarray,
        entry: np.ndarray,
        v: np.ndarray,
        x: np.ndarray,
        scale: float = 1.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Dynamic loads (dFz, dFy), N, shape (n, n_wheels), of n vehicles of one type.

        Linear in front-axle position x (zero off the grid), in speed v (``speed_weights``)
        and in lateral position y between lane centres (``lane_weights``); ``entry`` is the
        tyre-path entry index; ``scale`` as in ``combined``.
        """
        x = np.asarray(x, dtype=float)
        n, n_w = x.size, self.geometry[vtype].n_wheels
        if n == 0:
            return np.zeros((0, n_w)), np.zeros((0, n_w))
        i, a, inside = self.grid_weights(x)
        s0, s1, ws0, ws1 = speed_weights(self.speeds, v)
        l0, l1, wl0, wl1 = self.lane_weights(y)
        table = self._stacked(vtype, scale)  # (Fz/Fy, lane, entry, speed, wheel, x)
        entry = np.asarray(entry, dtype=np.int64)[:, None]
        wheel = np.arange(n_w)[None, :]
        total = np.zeros((2, n, n_w))
        for lane, wl in ((l0, wl0), (l1, wl1)):
            for speed, ws in ((s0, ws0), (s1, ws1)):
                for di, wx in ((0, 1.0 - a), (1, a)):
                    rows = table[:, lane[:, None], entry, speed[:, None], wheel, (i + di)[:, None]]
                    total += (wl * ws * wx)[None, :, None] * rows  # rows: (2, n, n_w)
        total *= inside[None, :, None]
        return total[0], total[1]

    def grid_weights(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Left grid index, weight of the right neighbour and whether x is on the grid."""
        f = (np.asarray(x, dtype=float) - self.x[0]) / self.dx
        inside = (f >= 0.0) & (f <= self.x.size - 1)
        i = clip(np.floor(f).astype(np.int64), 0, self.x.size - 2)
        return i, clip(f - i, 0.0, 1.0), inside

    # ------------------------------------------------------------------ file format
    def save(self, path: str | Path) -> Path:
        """Write the table as one NPZ file (atomically: a reader never sees half a file)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, np.ndarray] = {
            "schema": np.array(SCHEMA),
            "meta": np.array(json.dumps(self.meta, sort_keys=True)),
            "x": self.x,
            "speeds": self.speeds,
            "lane_y": self.lane_y,
        }
        for t in self.types:
            g = self.geometry[t]
            arrays[f"dFz_{t}"] = self.dfz[t]
            arrays[f"dFy_{t}"] = self.dfy[t]
            arrays[f"dFz0_{t}"] = self.dfz0[t]
            arrays[f"dFy0_{t}"] = self.dfy0[t]
            arrays[f"s_path_{t}"] = self.s_path[t]
            arrays[f"static_load_{t}"] = g.static_load
            arrays[f"offset_{t}"] = g.offset
            arrays[f"lateral_{t}"] = g.lateral
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | Path, component: str = "EDWL database") -> EdwlTable:
        """Read a table written by ``save``; ValueError with the file name if it is not one."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"{component}: file {str(path)!r} not found")
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise ValueError(f"{component}: {str(path)!r} is not an NPZ file ({exc})") from None
        if str(data.get("schema", "")) != SCHEMA:
            raise ValueError(f"{component}: {str(path)!r} is not an EDWL table ({SCHEMA})")
        types = sorted(int(k.split("_")[1]) for k in data if k.startswith("dFz_"))
        return cls(
            x=data["x"],
            speeds=data["speeds"],
            lane_y=data["lane_y"],
            dfz={t: data[f"dFz_{t}"] for t in types},
            dfy={t: data[f"dFy_{t}"] for t in types},
            dfz0={t: data[f"dFz0_{t}"] for t in types},
            dfy0={t: data[f"dFy0_{t}"] for t in types},
            s_path={t: data[f"s_path_{t}"] for t in types},
            geometry={
                t: VehicleGeometry(
                    data[f"static_load_{t}"], data[f"offset_{t}"], data[f"lateral_{t}"]
                )
                for t in types
            },
            meta=json.loads(str(data["meta"])),
        )


# ------------------------------------------------------------------------ slots -> wheels
@dataclass
class WheelOutputs:
    """Per wheel: contact point x, y (m), loads Fz, Fy (N) and the static part of Fz (N)."""

    x: np.ndarray
    y: np.ndarray
    fz: np.ndarray
    fy: np.ndarray
    fz_static: np.ndarray


class WheelLoadsModel:
    """Static + dynamic wheel loads of the vehicles in traffic slots.

    Parameters
    ----------
    n_slots : (int, int, int)
        Slots of heavy trucks, light trucks and cars (slots 1..N in this order).
    geometries : dict type -> VehicleGeometry
        Wheels of each type (static loads, offsets behind the front axle, lateral offsets).
    table : EdwlTable or None
        Dynamic loads; None gives static loads only.
    scale : float
        sqrt(phi_t / phi_ref) (>= 0): the table built on a road of roughness phi_ref gives
        the loads D0 + scale (D - D0) on the same road at roughness phi_t
        (``EdwlTable.combined``; exact for linear vehicles).
    park_x : float
        Position given to the wheels of an empty slot, m (off every deck).
    component : str
        Name in error messages.

    Notes
    -----
    Slot k (1-based) of type t uses tyre-path entry ``k mod n_entries(t)`` of the table (the
    Traffic FMU has no vehicle identity, so a slot stands for its vehicles); its loads are
    interpolated in y between the table's lane centres (a lane change blends the two lanes).
    The vertical load is clipped at 0 (a scaled table can ask for tension; the contact cannot
    give it).
    """

    def __init__(
        self,
        n_slots: tuple[int, int, int],
        geometries: dict[int, VehicleGeometry],
        table: EdwlTable | None = None,
        scale: float = 1.0,
        park_x: float = PARK_X,
        component: str = "WheelLoads",
    ) -> None:
        self.component = component
        if len(n_slots) != 3 or any(int(n) < 0 for n in n_slots):
            raise ValueError(f"{component}: slot counts {tuple(n_slots)} must be 3 values >= 0")
        if not (math.isfinite(scale) and scale >= 0.0):
            raise ValueError(f"{component}: parameter scale = {scale!r} must be finite and >= 0")
        if not math.isfinite(park_x):
            raise ValueError(f"{component}: parameter park_x = {park_x!r} is not finite")
        for t, name in TYPE_NAMES.items():
            geometries[t].check(name, component)
        self.n_slots = tuple(int(n) for n in n_slots)
        self.geometries = geometries
        self.table = table
        self.scale = float(scale)
        self.park_x = float(park_x)
        self.slot_type = np.repeat(np.array([1, 2, 3]), self.n_slots)
        counts = np.array([geometries[int(t)].n_wheels for t in self.slot_type], dtype=np.int64)
        self.first_wheel = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        self.n_wheels = int(counts.sum())
        self.wheel_slot = np.repeat(np.arange(self.slot_type.size), counts)
        # per wheel, fixed for the run: its slot's type, its geometry and its tyre-path entry
        wheel_in_vehicle = np.arange(self.n_wheels) - self.first_wheel[self.wheel_slot]
        wheel_type = self.slot_type[self.wheel_slot]
        self._static = np.zeros(self.n_wheels)
        self._offset = np.zeros(self.n_wheels)
        self._lateral = np.zeros(self.n_wheels)
        for t in (1, 2, 3):
            sel = wheel_type == t
            g = geometries[t]
            self._static[sel] = g.static_load[wheel_in_vehicle[sel]]
            self._offset[sel] = g.offset[wheel_in_vehicle[sel]]
            self._lateral[sel] = g.lateral[wheel_in_vehicle[sel]]
        if table is not None:
            self._check_table(table)
            self._index_table(table, wheel_type, wheel_in_vehicle)

    def _index_table(
        self, table: EdwlTable, wheel_type: np.ndarray, wheel_in_vehicle: np.ndarray
    ) -> None:
        """Flat offsets into one buffer of all types' tables, so a step is one gather.

        Each type's table at this scale, shaped (Fz/Fy, lane, entry, speed, wheel, x), is
        flattened into ``self._buffer``; per wheel, the offset of its own (entry, wheel) and the
        strides of lane, speed and Fz/Fy are kept.
        """
        parts, start = [], 0
        self._base = np.zeros(self.n_wheels, dtype=np.int64)
        strides = np.zeros((3, self.n_wheels), dtype=np.int64)  # lane, speed, Fz/Fy
        self._s_path = np.zeros((3, self.n_wheels))  # amplitude, wave number, phase
        for t in (1, 2, 3):
            sel = wheel_type == t
            if not sel.any():
                continue
            stacked = table._stacked(t, self.scale)
            _, _, n_e, n_v, n_w, n_x = stacked.shape
            entry = (self.wheel_slot[sel] + 1) % n_e  # slot k (1-based) -> entry k mod n
            self._base[sel] = start + (entry * n_v * n_w + wheel_in_vehicle[sel]) * n_x
            strides[:, sel] = np.array([[n_e * n_v * n_w * n_x], [n_w * n_x], [stacked[0].size]])
            amp, length, phase = table.s_path[t][entry].T
            self._s_path[:, sel] = (
                amp,
                np.where(length > 0, 2 * np.pi / np.where(length > 0, length, 1.0), 0.0),
                phase,
            )
            parts.append(stacked.reshape(-1))
            start += stacked.size
        self._buffer = np.concatenate(parts) if parts else np.zeros(0)
        self._lane_stride, self._speed_stride, self._q_stride = strides

    def _check_table(self, table: EdwlTable) -> None:
        c = self.component
        for t, name in TYPE_NAMES.items():
            if self.n_slots[t - 1] == 0:
                continue
            if t not in table.dfz:
                raise ValueError(f"{c}: the database has no loads of type {t} ({name}) but "
                                 f"there are {self.n_slots[t - 1]} {name} slots")  # fmt: skip
            mine, theirs = self.geometries[t], table.geometry[t]
            for what in ("static_load", "offset", "lateral"):
                a, b = getattr(mine, what), getattr(theirs, what)
                if a.shape != b.shape or not np.allclose(a, b, rtol=1e-9, atol=1e-9):
                    raise ValueError(
                        f"{c}: parameter {name}.wheel[*].{what} = {a.tolist()} differs from the "
                        f"database's {b.tolist()} (built for another vehicle)"
                    )

    def evaluate(
        self, active: np.ndarray, x: np.ndarray, v: np.ndarray, y: np.ndarray
    ) -> WheelOutputs:
        """Wheel positions and loads for the slots' current state.

        Parameters
        ----------
        active : ndarray of bool, shape (n_slots,)
        x, v, y : ndarray, shape (n_slots,)
            Front-axle position (m), speed (m/s, >= 0) and lane-centre lateral position (m).
        """
        active = np.asarray(active, dtype=bool)
        x, v, y = (np.asarray(a, dtype=float) for a in (x, v, y))
        self.check_inputs(active, x, v, y)
        n = self.n_wheels
        on = active[self.wheel_slot]
        slot = self.wheel_slot[on]
        xw = x[slot] - self._offset[on]
        yw = y[slot] + self._lateral[on]
        static = self._static[on]
        fz, fy = static, np.zeros(static.size)
        table = self.table
        if table is not None and slot.size:
            amp, k, phase = self._s_path[:, on]
            yw = yw + amp * np.sin(k * xw + phase)
            # per slot: position on the grid, lane and speed weights; then one gather per wheel
            i, a, inside = table.grid_weights(x)
            l0, l1, wl0, wl1 = table.lane_weights(y)
            s0, s1, ws0, ws1 = speed_weights(table.speeds, v)
            idx = self._base[on] + i[slot]
            lanes = np.stack([l0[slot], l1[slot]]) * self._lane_stride[on]  # (2, m)
            speeds = np.stack([s0[slot], s1[slot]]) * self._speed_stride[on]
            q = np.arange(2)[:, None] * self._q_stride[on]
            flat = (
                (idx + q)[:, None, None, None, :]
                + lanes[None, :, None, None, :]
                + speeds[None, None, :, None, :]
                + np.arange(2)[None, None, None, :, None]
            )
            values = self._buffer[flat]  # (Fz/Fy, lane 0/1, speed 0/1, left/right, m)
            wl = np.stack([wl0[slot], wl1[slot]])
            ws = np.stack([ws0[slot], ws1[slot]])
            wx = np.stack([1.0 - a[slot], a[slot]])
            weight = wl[:, None, None, :] * ws[None, :, None, :] * wx[None, None, :, :]
            total = (values * weight).reshape(2, 8, -1).sum(axis=1) * inside[slot]
            fz = np.maximum(static + total[0], 0.0)
            fy = total[1]
        out = WheelOutputs(
            np.full(n, self.park_x), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        )
        out.x[on], out.y[on] = xw, yw
        out.fz[on], out.fy[on], out.fz_static[on] = fz, fy, static
        return out

    def check_inputs(self, active: np.ndarray, x: np.ndarray, v: np.ndarray, y: np.ndarray) -> None:
        """Raise ValueError naming the first active slot with a non-finite input or v < 0."""
        for name, values in (("x", x), ("v", v), ("y", y)):
            bad = np.flatnonzero(active & ~np.isfinite(values))
            if bad.size:
                k = int(bad[0])
                raise ValueError(f"{self.component}: input slot[{k + 1}].{name} = "
                                 f"{float(values[k])!r} is not finite")  # fmt: skip
        bad = np.flatnonzero(active & (v < 0.0))
        if bad.size:
            k = int(bad[0])
            raise ValueError(
                f"{self.component}: input slot[{k + 1}].v = {float(v[k])!r} m/s must be >= 0"
            )
