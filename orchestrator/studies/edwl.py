"""The EDWL database: what it holds, its grid of single-vehicle runs, and its scaling.

Chen & Cai's (2007) equivalent dynamic wheel load approach, as the paper uses it: every vehicle
type crosses the bridge alone, on each lane, at each speed of a grid, with a few tyre-path seeds
for the truck. The truck runs fully coupled (vehicle FMU + Road FMU + Bridge FMU through the
master); the quarter cars drive the same road over a rigid deck (``COUPLED_TYPES``: the bridge
moves their loads by 1-2 % rms). Each wheel's contact force minus its static load is stored
against the front-axle position on a uniform grid over the deck. The WheelLoads FMU
(fmus/wheelloads) then places static + dynamic loads of every traffic vehicle on the bridge,
which is the only dynamic model left in the loop. ``orchestrator.studies.edwl_build`` runs the
cases and writes the file.

This file owns:

- ``vehicle_defaults`` / ``write_vehicle_defaults``: the wheels of the three types from their
  parameter sets through the vehicles' own physics (fmus/wheelloads/vehicle_defaults.json);
- ``DatabaseGrid``: the grid of a database (speeds, lanes, types, tyre seeds, bridge, step,
  ...), its validation, its ``cases(road)`` (``EdwlCase``, one single-vehicle run each) and the
  metadata a database records; ``GRIDS`` (``QUICK``, ...) the grids a study can name;
- ``Database``: a database read from its file once, with what the study asks of it: its road
  and bridge, ``scale_for`` (WheelLoads' ``scale`` for a road of another roughness, through
  ``road_phi``) and ``lift_off_shares`` (where that scaling stops being valid,
  ``LIFT_OFF_LIMIT``); ``assemble`` (finished runs -> table) and ``subset`` (a coarser grid).

docs/traffic_on_bridge.md gives the choices (approach length, step, speed grid) and their cost.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from fmus.traffic.model import TrafficConfig
from fmus.vehicles.quarter_car import QuarterCarModel, QuarterCarParams
from fmus.vehicles.truck18_model import Truck18Model, Truck18Params
from fmus.wheelloads.model import DEFAULTS_FILE, SCHEMA, TYPE_NAMES, EdwlTable, VehicleGeometry
from orchestrator.compose import SystemBuilder
from orchestrator.errors import VbiError
from orchestrator.simulate import simulate
from orchestrator.studies.catalogue import FIVE_SPANS, ROAD, TYPES, ssv, vehicle_parameters
from orchestrator.sweep import canonical_json

#: how a case runs through the master: "direct" by its in-process engine (our FMUs' Python
#: code called in this process: the same numbers, faster), "fmu" through FMI (the way for a
#: vehicle, road or bridge FMU of another tool)
ENGINES = ("direct", "fmu")
#: the CA's speeds (1..5 cells of 7.5 m per 1 s step)
SPEEDS = (7.5, 15.0, 22.5, 30.0, 37.5)
TYRE_SEEDS = (101, 102)
STEP = 1e-3  # s: 2 ms changes the dynamic loads by 1-8 % (docs/traffic_on_bridge.md)
DX = 0.05  # m, front-axle grid
#: approach road of a single-vehicle run, m: the traffic zone's start (systems.TRAFFIC_ZONE),
#: so a vehicle driving at constant speed in traffic has the history of its database run
APPROACH = 150.0
#: types also run on a smooth road (D0): the truck, whose "S" path and bridge-deflection loads
#: are 27 % of its rms dynamic load on a class-A road; the quarter cars' are < 0.4 %
SMOOTH_TYPES = (1,)
#: types whose runs cross the bridge fully coupled; the others drive the road over a rigid deck
#: (no Bridge FMU). The bridge changes a quarter car's loads by 1-2 % rms on the class-A study
#: road and the quick study's IM by <= 0.001 (docs/traffic_on_bridge.md section 3); their D0 is
#: zero, so a coupled run would only scale the deck's part with the roughness as if the road
#: caused it; and the bridge was two thirds of their run time
COUPLED_TYPES = (1,)
#: keys of the Road FMU that set the roughness level only; the rest fix the road's phases
ROUGHNESS_KEYS = {
    "roughness_mode",
    "phi_n0_given",
    "class_given",
    "year",
    "alpha",
    "iri0",
    "eta",
    "snc",
    "esal0",
    "deterioration_form",
    "phi_n0_max",
}
#: share of a database's on-deck samples allowed to lift off under scaling (``lift_off_shares``)
#: before a case is outside EDWL's validity: the scaling is exact only for wheels on the road
LIFT_OFF_LIMIT = 1e-3


# ------------------------------------------------------------------------ vehicle wheels
def vehicle_defaults() -> dict[int, VehicleGeometry]:
    """Static wheel loads and wheel positions of the three types, from the vehicle physics.

    Truck18 (type 1) from ssp/params/truck18.ssv: ``Truck18Model.static_load`` (lever arms),
    ``wheel_offsets`` and ``wheel_lateral``; light truck (2) and sedan (3) from their SSVs:
    ``QuarterCarModel.t0`` on one wheel under the front axle on the lane centre.
    """
    out = {}
    for vtype, kind in TYPES.items():
        params = vehicle_parameters(vtype)
        if kind.model == "truck18":
            truck = Truck18Model(Truck18Params(**params))
            out[vtype] = VehicleGeometry(
                truck.static_load.copy(), truck.wheel_offsets.copy(), truck.wheel_lateral.copy()
            )
        else:
            car = QuarterCarModel(QuarterCarParams(**params))
            out[vtype] = VehicleGeometry(
                np.array([car.t0]), car.wheel_offsets.copy(), car.wheel_lateral.copy()
            )
    return out


def vehicle_defaults_json() -> dict[str, Any]:
    """The content of fmus/wheelloads/vehicle_defaults.json."""
    types = {}
    for vtype, g in vehicle_defaults().items():
        types[str(vtype)] = {
            "name": TYPE_NAMES[vtype],
            "model": TYPES[vtype].model,
            "parameters": f"ssp/params/{TYPES[vtype].parameters}.ssv",
            "static_load": g.static_load.tolist(),
            "offset": g.offset.tolist(),
            "lateral": g.lateral.tolist(),
        }
    return {
        "source": "written by orchestrator.studies.edwl.write_vehicle_defaults() from the "
        "parameter sets through fmus/vehicles (static_load N + down, offset m behind the front "
        "axle, lateral m left of the lane centre)",
        "types": types,
    }


def write_vehicle_defaults(path: Path = DEFAULTS_FILE) -> Path:
    """Regenerate fmus/wheelloads/vehicle_defaults.json (after a vehicle parameter change)."""
    path.write_text(json.dumps(vehicle_defaults_json(), indent=2) + "\n")
    return path


# ------------------------------------------------------------------------ one case
@dataclass(frozen=True)
class EdwlCase:
    """One single-vehicle run of the database.

    ``road`` and ``bridge`` are canonical JSON of the Road and Bridge FMU parameters (so the
    case is hashable and its record shows them); ``entry`` is the tyre-path entry index and
    ``tyre_seed`` the Truck18 ``seed`` of that entry (unused by the quarter cars); a
    ``smooth`` case runs without the Road FMU (a perfectly smooth road: the loads D0 of the
    bridge's deflection and the truck's "S" path alone); a ``rigid_deck`` case runs without the
    Bridge FMU (the vehicle on the road alone, its deck inputs zero: ``COUPLED_TYPES``);
    ``engine`` is how it runs (``ENGINES``).
    """

    vtype: int
    lane: int
    speed: float
    entry: int
    tyre_seed: int
    road: str
    bridge: str
    spans: tuple[float, ...]
    step: float
    dx: float
    x_lo: float
    n_x: int
    approach: float
    smooth: bool = False
    engine: str = "direct"
    rigid_deck: bool = False

    @property
    def case_id(self) -> str:
        tail = "-smooth" if self.smooth else ""
        return f"t{self.vtype}-l{self.lane}-v{self.speed:g}-e{self.entry}{tail}"

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["spans"] = list(self.spans)
        return d

    @property
    def grid(self) -> np.ndarray:
        return self.x_lo + self.dx * np.arange(self.n_x)

    @property
    def stop_time(self) -> float:
        """Run length, s: from the approach's start until the front axle passes the grid's end."""
        return (float(self.grid[-1]) + self.approach) / self.speed + self.step

    def vehicle_parameters(self) -> dict[str, Any]:
        """The vehicle's parameter set, with this entry's tyre-path seed for a truck."""
        params = vehicle_parameters(self.vtype)
        if TYPES[self.vtype].model == "truck18":
            params["seed"] = int(self.tyre_seed)
        return params


# ------------------------------------------------------------------------ the grid
@dataclass(frozen=True)
class DatabaseGrid:
    """The single-vehicle runs a database is made of (a database of one road is one grid).

    Attributes
    ----------
    speeds : tuple of float
        Speed grid, m/s, strictly ascending (default the CA's 7.5 ... 37.5).
    lanes, types : tuple of int
        Lanes (1 right, 2 left) and vehicle types (1 heavy, 2 light, 3 car).
    tyre_seeds : tuple of int
        Truck18 ``seed`` of each tyre-path entry (a slot k truck uses entry k mod n).
    spans, bridge
        Bridge structure (m) and Bridge FMU parameters (default: the 5-span bridge's set).
    step : float
        Communication step of the runs, s (1 ms).
    dx : float
        Front-axle grid spacing, m.
    approach : float
        A vehicle starts this far (m) before the deck, on its quasi-static path, as a vehicle
        entering the traffic zone does (default the zone's 150 m).
    smooth_types : tuple of int
        Types also run on a smooth road, for the part D0 of their loads that does not scale
        with the roughness (default the truck; zeros for the others).
    coupled_types : tuple of int
        Types run over the bridge, fully coupled (default the truck); the others run on the
        road over a rigid deck.
    """

    speeds: tuple[float, ...] = SPEEDS
    lanes: tuple[int, ...] = (1, 2)
    types: tuple[int, ...] = (1, 2, 3)
    tyre_seeds: tuple[int, ...] = TYRE_SEEDS
    spans: tuple[float, ...] = FIVE_SPANS
    bridge: Mapping[str, Any] | None = field(default=None, hash=False)
    step: float = STEP
    dx: float = DX
    approach: float = APPROACH
    smooth_types: tuple[int, ...] = SMOOTH_TYPES
    coupled_types: tuple[int, ...] = COUPLED_TYPES

    def __post_init__(self) -> None:
        where = "EDWL database grid"
        speeds = tuple(float(v) for v in self.speeds)
        if not speeds or any(not (math.isfinite(v) and v > 0) for v in speeds):
            raise VbiError(f"{where}: speeds {speeds} must be finite and > 0")
        if list(speeds) != sorted(set(speeds)):
            raise VbiError(f"{where}: speeds {speeds} must be strictly ascending")
        if not set(self.types) <= set(TYPES) or not self.types:
            raise VbiError(f"{where}: types {self.types} must be among 1, 2, 3")
        if not set(self.coupled_types) <= set(TYPES):
            raise VbiError(f"{where}: coupled_types {self.coupled_types} must be among 1, 2, 3")
        if not set(self.lanes) <= {1, 2} or not self.lanes:
            raise VbiError(f"{where}: lanes {self.lanes} must be among 1, 2")
        if not self.tyre_seeds:
            raise VbiError(f"{where}: tyre_seeds must name at least one seed")
        for name, value in (("step", self.step), ("dx", self.dx), ("approach", self.approach)):
            if not (math.isfinite(value) and value > 0):
                raise VbiError(f"{where}: {name} = {value!r} must be > 0")
        object.__setattr__(self, "speeds", speeds)
        object.__setattr__(self, "spans", tuple(float(s) for s in self.spans))
        bridge = ssv("bridge_5span") if self.bridge is None else self.bridge
        object.__setattr__(self, "bridge", dict(bridge))

    def cases(self, road: Mapping[str, Any], engine: str = "direct") -> list[EdwlCase]:
        """The runs of a database of this grid on ``road`` (Road FMU parameters)."""
        if engine not in ENGINES:
            raise VbiError(f"EDWL database: engine {engine!r} is not one of {ENGINES}")
        length = sum(self.spans)
        reach = max(float(vehicle_defaults()[t].offset.max()) for t in self.types)
        x_lo = -2.0
        n_x = int(math.ceil((length + reach + 2.0 - x_lo) / self.dx)) + 1
        road_json, bridge_json = canonical_json(dict(road)), canonical_json(self.bridge)
        cases = []
        for vtype in sorted(self.types):
            seeds = list(self.tyre_seeds) if TYPES[vtype].model == "truck18" else [0]
            for lane in sorted(self.lanes):
                for entry, seed in enumerate(seeds):
                    for v in self.speeds:
                        for smooth in (False, True) if vtype in self.smooth_types else (False,):
                            cases.append(
                                EdwlCase(vtype, lane, v, entry, int(seed), road_json,
                                         bridge_json, self.spans, self.step, self.dx, x_lo, n_x,
                                         self.approach, smooth, engine,
                                         rigid_deck=vtype not in self.coupled_types)
                            )  # fmt: skip
        return cases

    def metadata(self, road: Mapping[str, Any], fmu_hashes: dict[str, str]) -> dict[str, Any]:
        """What a database of this grid on ``road`` records (and is compared by on reuse)."""
        cases = self.cases(road)
        first = cases[0]
        return {
            "schema": SCHEMA,
            "road": dict(road),
            "bridge": json.loads(first.bridge),
            "spans": list(first.spans),
            "speeds": sorted({c.speed for c in cases}),
            "lanes": sorted({c.lane for c in cases}),
            "types": sorted({c.vtype for c in cases}),
            "tyre_seeds": [int(s) for s in self.tyre_seeds],
            "smooth_types": sorted({c.vtype for c in cases if c.smooth}),
            "coupled_types": sorted({c.vtype for c in cases if not c.rigid_deck}),
            "step": first.step,
            "dx": first.dx,
            "x_lo": first.x_lo,
            "n_x": first.n_x,
            "approach_m": {c.case_id: c.approach for c in cases},
            "vehicles": {str(t): vehicle_parameters(t) for t in sorted(self.types)},
            "fmu_hashes": fmu_hashes,
        }

    @classmethod
    def from_metadata(cls, meta: Mapping[str, Any]) -> DatabaseGrid:
        """The grid a database was built on (tables from before rigid-deck runs: all coupled)."""
        return cls(
            speeds=tuple(meta["speeds"]),
            lanes=tuple(meta["lanes"]),
            types=tuple(meta["types"]),
            tyre_seeds=tuple(meta["tyre_seeds"]),
            spans=tuple(meta["spans"]),
            bridge=meta["bridge"],
            step=meta["step"],
            dx=meta["dx"],
            smooth_types=tuple(meta["smooth_types"]),
            coupled_types=tuple(meta.get("coupled_types", meta["types"])),
        )


#: a cheaper grid for quick studies: the CA's speeds from 22.5 m/s (below: linear to zero load
#: at rest) and one tyre-path entry. In median traffic (rho 0.15, the quick study's) 1-2 % of
#: the vehicle-samples on the deck are slower than 22.5 m/s and none slower than 15 m/s, in busy
#: traffic (0.30) about a third: docs/traffic_on_bridge.md gives its cost and its error
QUICK = DatabaseGrid(speeds=(22.5, 30.0, 37.5), tyre_seeds=TYRE_SEEDS[:1])
#: the databases a study can name (option ``edwl_grid``): "one_speed" is the cheapest database
#: the traffic can use (every vehicle's loads from its 37.5 m/s run, scaled by speed below it),
#: for end-to-end tests of the study, not for numbers; "quick_coupled" is the quick grid with
#: the quarter cars over the bridge too, the reference of their rigid deck
#: (scripts/compare_rigid_deck.py)
GRIDS = {
    "full": DatabaseGrid(),
    "quick": QUICK,
    "quick_coupled": replace(QUICK, coupled_types=tuple(TYPES)),
    "one_speed": DatabaseGrid(speeds=(37.5,), tyre_seeds=TYRE_SEEDS[:1]),
}


def differing_keys(a: Mapping[str, Any], b: Mapping[str, Any]) -> list[str]:
    """Keys whose values differ (JSON-normalised)."""
    a, b = json.loads(canonical_json(a)), json.loads(canonical_json(b))
    return sorted(k for k in set(a) | set(b) if k != "build" and a.get(k) != b.get(k))


def road_differences(database_road: Mapping[str, Any], road: Mapping[str, Any]) -> list[str]:
    """Road parameters (other than the roughness level) in which two roads differ."""
    a = {k: v for k, v in database_road.items() if k not in ROUGHNESS_KEYS}
    b = {k: v for k, v in road.items() if k not in ROUGHNESS_KEYS}
    return differing_keys(a, b)


# ------------------------------------------------------------------------ the road's level
def road_phi(road: Mapping[str, Any]) -> float:
    """phi(n0) (m^3/cycle) of the profile the Road FMU makes from these parameters.

    Asked of the Road FMU itself (one step of a one-component system), so the roughness
    modes, the deterioration model and the cap are exactly the FMU's; kept per process (a
    study case asks it for its year's road and the database's).
    """
    key = canonical_json(dict(road))
    if key not in _ROAD_PHI:
        builder = SystemBuilder("road_phi", stop=1e-3, step=1e-3)
        builder.add("road", ROAD, dict(road), {"n_points": 1})
        _ROAD_PHI[key] = float(simulate(builder, ["road.phi_n0"])["road.phi_n0"][-1])
    return _ROAD_PHI[key]


_ROAD_PHI: dict[str, float] = {}


# ------------------------------------------------------------------------ the database
@dataclass(frozen=True)
class Database:
    """An EDWL database as read from its file (once): ``path`` (what the WheelLoads FMU is
    given) and ``table``, the loads and the metadata of their build."""

    path: Path
    table: EdwlTable

    @classmethod
    def load(cls, path: str | Path) -> Database:
        """Read an EDWL database (VbiError naming the file if it is not one)."""
        try:
            return cls(Path(path), EdwlTable.load(path))
        except ValueError as exc:
            raise VbiError(str(exc)) from None

    @property
    def meta(self) -> dict[str, Any]:
        return self.table.meta

    @property
    def road(self) -> dict[str, Any]:
        """The Road FMU parameters of the runs (phases and reference roughness)."""
        return self.table.meta["road"]

    @property
    def grid(self) -> DatabaseGrid:
        return DatabaseGrid.from_metadata(self.table.meta)

    @property
    def coupled_types(self) -> tuple[int, ...]:
        """The types whose runs crossed the bridge (tables from before rigid-deck runs: all)."""
        return tuple(self.table.meta.get("coupled_types", self.table.meta["types"]))

    def scale_for(self, road: Mapping[str, Any]) -> float:
        """WheelLoads ``scale`` for a road: sqrt(phi(road) / phi(the database's road)).

        The two roads must have the same phases (seed, grid, tracks): only the level may differ.
        """
        differ = road_differences(self.road, road)
        if differ:
            raise VbiError(f"edwl: road differs from the database's in {differ}: another road, "
                           "not another roughness of the same road")  # fmt: skip
        return math.sqrt(road_phi(road) / road_phi(self.road))

    def lift_off_shares(self, scale: float) -> dict[str, float]:
        """Per type name: share of the scaled database's on-deck samples where a wheel lifts off.

        ``EdwlTable.lift_off_share`` over the bridge the database was built on; above
        ``LIFT_OFF_LIMIT`` the loads WheelLoads clips at zero are no longer the vehicle's.
        """
        deck = float(sum(self.table.meta["spans"]))
        return {TYPE_NAMES[t]: self.table.lift_off_share(t, scale, deck) for t in self.table.types}


def assemble(cases: list[EdwlCase], results: dict[str, dict], meta: dict) -> EdwlTable:
    """The EdwlTable of finished cases (results keyed by case id)."""
    speeds = sorted({c.speed for c in cases})
    lanes = sorted({c.lane for c in cases})
    geometry = vehicle_defaults()
    tables: dict[str, dict[int, np.ndarray]] = {"dfz": {}, "dfy": {}, "dfz0": {}, "dfy0": {}}
    s_path = {}
    for vtype in sorted({c.vtype for c in cases}):
        mine = [c for c in cases if c.vtype == vtype]
        n_e = max(c.entry for c in mine) + 1
        shape = (len(lanes), n_e, len(speeds), geometry[vtype].n_wheels, cases[0].n_x)
        for t in tables.values():
            t[vtype] = np.zeros(shape)
        s_path[vtype] = np.zeros((n_e, 3))
        for c in mine:
            r = results[c.case_id]
            at = (lanes.index(c.lane), c.entry, speeds.index(c.speed))
            tail = "0" if c.smooth else ""
            tables["dfz" + tail][vtype][at] = np.asarray(r["dFz"], dtype=float)
            tables["dfy" + tail][vtype][at] = np.asarray(r["dFy"], dtype=float)
            if lanes.index(c.lane) == 0 and speeds.index(c.speed) == 0:
                s_path[vtype][c.entry] = r["s_path"]
    # the lane centres the runs used: the Traffic FMU's lane_y_1, lane_y_2 (conventions)
    lane_y = TrafficConfig().lane_y
    return EdwlTable(
        x=cases[0].grid,
        speeds=np.array(speeds),
        lane_y=np.array([lane_y[lane - 1] for lane in lanes]),
        **tables,
        s_path=s_path,
        geometry={t: geometry[t] for t in tables["dfz"]},
        meta=meta,
    )


def subset(table: EdwlTable, speeds: tuple[float, ...], n_entries: int) -> EdwlTable:
    """The part of a table at some of its speeds and its first ``n_entries`` tyre entries.

    What a build on that smaller grid would hold (the cases are the same runs), for measuring
    what a coarser grid costs in accuracy without running it again.
    """
    pick = [int(np.flatnonzero(np.isclose(table.speeds, v))[0]) for v in speeds]
    cut = {}
    for name in ("dfz", "dfy", "dfz0", "dfy0"):
        cut[name] = {t: a[:, :n_entries][:, :, pick] for t, a in getattr(table, name).items()}
    cases = DatabaseGrid.from_metadata(table.meta).cases(table.meta["road"])
    kept = {c.case_id for c in cases if c.speed in set(speeds) and c.entry < n_entries}
    meta = {
        **table.meta,
        "speeds": list(speeds),
        "tyre_seeds": table.meta["tyre_seeds"][:n_entries],
        "approach_m": {k: v for k, v in table.meta["approach_m"].items() if k in kept},
    }
    return EdwlTable(
        table.x, table.speeds[pick], table.lane_y, **cut,
        s_path={t: s[:n_entries] for t, s in table.s_path.items()},
        geometry=table.geometry, meta=meta,
    )  # fmt: skip
