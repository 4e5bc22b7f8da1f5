"""The traffic model behind the Traffic FMU: scenario, smooth vehicle motion, slots, statistics.

This file owns the mapping from the automaton (``ca.py``, cells and steps) or a convoy
(``convoy.py``) to what the vehicle models need: per slot, whether it is active, its type, lane,
lateral lane-centre position y, front-axle position x (global road coordinate, m: the bridge
from 0 to ``bridge_length``, approach at negative x) and speed v (m/s), continuous in time.

Time: the model time t (s) starts at 0 after the warm-up. Node k of the automaton is at
t_k = k·ca_dt; the smooth motion between t_k and t_k+1 needs the CA state at k-1 .. k+2, so the
automaton runs two steps ahead of the outputs (``kinematics.py`` explains the filter).

Geometry: the CA road starts at x = -approach_length and has round(total length / cell) cells,
so it ends at ``road_end`` (the 2360 m of the paper make 315 cells, 2362.5 m). A vehicle's x is
the front edge of its front cell (the 7.5 m cell makes the metre between bumper and front axle
immaterial). On the ring, x runs from -approach_length up to ``road_end`` and starts again;
each wrap begins a new lap.

Per communication step only the current interval is evaluated and the slots updated:
``TrafficModel.advance`` runs that in one call of the compiled kernel (``kernel.py``,
``traffic_kernel.c``) when it is available; its numpy code is the definition and runs otherwise.
The automaton steps compiled too (``ca.run``, ``ca_kernel.c``); the smoothing and everything
else done once per CA step stay numpy.
"""

from __future__ import annotations

import copy
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from fmus.traffic import ca
from fmus.traffic.convoy import parse_convoy
from fmus.traffic.kernel import TrafficKernel
from fmus.traffic.kinematics import eval_quintic, evaluate, interval_speeds, quintic_to_rest
from fmus.traffic.slots import SlotTable

_CA = ca.CAParams()  # the automaton's defaults

C = "Traffic"


@dataclass
class TrafficConfig:
    """Every parameter of the Traffic FMU (SI units unless a name says cells).

    See docs/traffic.md for the source of each default.
    """

    scenario: str = "ca"  # "ca" | "convoy"
    seed: int = 1
    occupancy: float = 0.15  # the paper's rho, read as occupancy_definition says
    cell_length: float = 7.5  # m
    ca_dt: float = 1.0  # s, one CA step
    approach_length: float = 1005.0  # m, road before the bridge
    bridge_length: float = 350.0  # m
    exit_length: float = 1005.0  # m, road after the bridge
    # the automaton's rules: its own defaults (fmus/traffic/ca.py, CAParams), not repeated here
    n_lanes: int = _CA.n_lanes
    vmax: tuple[int, int, int] = _CA.vmax  # cells/step, heavy, light, car
    lengths: tuple[int, int, int] = _CA.lengths  # cells
    mix: tuple[float, float, float] = _CA.mix
    p_slow: float = _CA.p_slow
    lambda1: float = _CA.lambda1
    lambda2: float = _CA.lambda2
    nnn_scale: str = _CA.nnn_scale
    lane_change: bool = _CA.lane_change
    p_change: float = _CA.p_change
    boundary: str = _CA.boundary  # "ring" | "open"
    occupancy_definition: str = _CA.occupancy_definition  # "cover" | "vehicles"
    arrival_rate: float = 0.3  # veh/s per lane (open road)
    warmup_factor: float = 10.0  # warm-up steps = factor x cells of all lanes
    zone_start: float = -100.0  # m
    zone_end: float = 380.0  # m
    lane_y: tuple[float, float] = (-1.875, 1.875)  # m, lane centres (docs/conventions.md)
    lane_change_duration: float = 3.0  # s
    convoy: str = ""
    stats_window: float = 60.0  # s

    @classmethod
    def from_parameters(cls, values: dict[str, object]) -> TrafficConfig:
        """A config from FMU parameter names (``vmax_heavy``, ``share_car``, ``lane_y_1``, ...)."""
        cfg = cls()
        triples = {"vmax": ("vmax", int), "length": ("lengths", int), "share": ("mix", float)}
        unknown = []
        for name, value in values.items():
            base, _, suffix = name.rpartition("_")
            if base in triples and suffix in ("heavy", "light", "car"):
                attr, typ = triples[base]
                current = list(getattr(cfg, attr))
                current[("heavy", "light", "car").index(suffix)] = typ(value)
                setattr(cfg, attr, tuple(current))
            elif base == "lane_y" and suffix in ("1", "2"):
                current = list(cfg.lane_y)
                current[int(suffix) - 1] = float(value)
                cfg.lane_y = (current[0], current[1])
            elif name in cls.__dataclass_fields__ and name not in ("vmax", "lengths", "mix"):
                default = getattr(cfg, name)
                if isinstance(default, str):
                    value = str(value).strip()
                    value = value if name == "convoy" else value.lower()
                setattr(cfg, name, type(default)(value))
            else:
                unknown.append(name)
        if unknown:
            raise ValueError(f"{C}: unknown parameter(s) {', '.join(sorted(unknown))}")
        return cfg

    @property
    def n_cells(self) -> int:
        """Cells per lane of the CA road."""
        total = self.approach_length + self.bridge_length + self.exit_length
        return int(round(total / self.cell_length))

    @property
    def road_start(self) -> float:
        return -self.approach_length

    @property
    def road_end(self) -> float:
        return self.road_start + self.n_cells * self.cell_length

    @property
    def warmup_steps(self) -> int:
        return int(round(self.warmup_factor * self.n_cells * self.n_lanes))

    def ca_params(self) -> ca.CAParams:
        return ca.CAParams(
            n_cells=self.n_cells,
            n_lanes=self.n_lanes,
            vmax=self.vmax,
            lengths=self.lengths,
            mix=self.mix,
            p_slow=self.p_slow,
            lambda1=self.lambda1,
            lambda2=self.lambda2,
            nnn_scale=self.nnn_scale,
            lane_change=self.lane_change,
            p_change=self.p_change,
            boundary=self.boundary,
            arrival_prob=self.arrival_rate * self.ca_dt,
            occupancy_definition=self.occupancy_definition,
        )

    def validate(self) -> None:
        """Raise ValueError naming the first bad parameter and its value."""
        if self.scenario not in ("ca", "convoy"):
            raise ValueError(f"{C}: scenario = {self.scenario!r} must be 'ca' or 'convoy'")
        for name in ("cell_length", "ca_dt", "bridge_length", "lane_change_duration"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{C}: parameter {name} = {v} must be > 0")
        for name in ("approach_length", "exit_length", "warmup_factor"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{C}: parameter {name} = {v} must be >= 0")
        if not (math.isfinite(self.stats_window) and self.stats_window >= self.ca_dt):
            raise ValueError(
                f"{C}: stats_window = {self.stats_window} s must be >= ca_dt = {self.ca_dt} s"
            )
        if not self.zone_start < self.zone_end:
            raise ValueError(
                f"{C}: zone_start = {self.zone_start} m must be < zone_end = {self.zone_end} m"
            )
        if len(self.lane_y) < self.n_lanes:
            raise ValueError(f"{C}: {self.n_lanes} lanes need {self.n_lanes} lane centres")
        if self.scenario == "convoy":
            parse_convoy(self.convoy, self.n_lanes)
            return
        if self.zone_start < self.road_start or self.zone_end > self.road_end:
            raise ValueError(
                f"{C}: zone [{self.zone_start}, {self.zone_end}] m must lie on the CA road "
                f"[{self.road_start}, {self.road_end}] m"
            )
        if not 0.0 <= self.occupancy < 1.0:
            raise ValueError(f"{C}: occupancy = {self.occupancy} must be in [0, 1)")
        if not 0.0 <= self.arrival_rate * self.ca_dt <= 1.0:
            raise ValueError(
                f"{C}: arrival_rate = {self.arrival_rate} veh/s gives more than one arrival "
                f"per CA step of {self.ca_dt} s"
            )
        self.ca_params()  # checks the automaton's own parameters


@dataclass
class Snapshot:
    """Vehicles at one node, ascending ``vid``; X is the unwrapped front position, m."""

    vid: np.ndarray
    X: np.ndarray
    lane: np.ndarray
    vel: np.ndarray  # m/s, speed of the move that ended at this node
    vtype: np.ndarray


#: warmed-up automata of this process: (start state, random stream) after the warm-up, by
#: everything that determines them. A study case sizes its slots by running the traffic
#: (``slot_demand``) before its Traffic FMU runs the same traffic in the same process, and the
#: cases of one traffic seed differ only in the road: the warm-up (thousands of steps, most of
#: a short case's set-up) is done once and copied, which gives the same numbers exactly.
_WARM: dict[str, tuple[ca.CAState, dict]] = {}
_WARM_KEEP = 8


class CASource:
    """Snapshots of the automaton, one per step, after the warm-up.

    ``compiled``: step the automaton with its compiled kernel when it loads (``ca.run``; the
    same states as the numpy step, which runs otherwise).
    """

    def __init__(self, cfg: TrafficConfig, compiled: bool = True) -> None:
        self.cfg = cfg
        self.compiled = compiled
        self.params = cfg.ca_params()
        self.rng = np.random.default_rng(cfg.seed)
        key = repr((self.params, cfg.occupancy, cfg.seed, cfg.warmup_steps))
        if key in _WARM:
            state, stream = _WARM[key]
            self.state = copy.deepcopy(state)
            self.rng.bit_generator.state = stream
        else:
            self.state = ca.init_ring(self.params, cfg.occupancy, self.rng)
            ca.run(self.state, self.params, self.rng, cfg.warmup_steps, compiled)
            if len(_WARM) >= _WARM_KEEP:
                _WARM.pop(next(iter(_WARM)))
            _WARM[key] = (copy.deepcopy(self.state), self.rng.bit_generator.state)
        self.wrap = cfg.n_cells * cfg.cell_length if cfg.boundary == "ring" else None
        self.x_offset = cfg.road_start

    def current(self) -> Snapshot:
        s, cell = self.state, self.cfg.cell_length
        return Snapshot(
            vid=s.vid.copy(),
            X=(s.start + s.odo + 1).astype(float) * cell,
            lane=s.lane.copy(),
            vel=s.vel.astype(float) * cell / self.cfg.ca_dt,
            vtype=s.vtype.copy(),
        )

    def next(self) -> Snapshot:
        ca.step(self.state, self.params, self.rng, self.compiled)
        return self.current()


class ConvoySource:
    """Snapshots of a convoy: constant speeds, so the smooth motion is exactly x0 + v·t."""

    def __init__(self, cfg: TrafficConfig) -> None:
        self.cfg = cfg
        self.convoy = parse_convoy(cfg.convoy, cfg.n_lanes)
        self.k = -1
        self.wrap = None
        self.x_offset = 0.0

    def current(self) -> Snapshot:
        c = self.convoy
        return Snapshot(
            vid=np.arange(c.n, dtype=np.int64),
            X=c.x0 + c.speed * self.k * self.cfg.ca_dt,
            lane=c.lane.copy(),
            vel=c.speed.copy(),
            vtype=c.vtype.copy(),
        )

    def next(self) -> Snapshot:
        self.k += 1
        return self.current()


class StatsWindow:
    """Speed, density and flow of the vehicles on the bridge over the last ``n_nodes`` nodes.

    At each node: the vehicles whose front is within [0, bridge_length] give their speeds;
    flow counts the fronts crossing the bridge's mid-length since the previous node.
    """

    def __init__(self, cfg: TrafficConfig, wrap: float | None, x_offset: float) -> None:
        self.cfg = cfg
        self.wrap = wrap
        self.x_offset = x_offset
        self.samples: deque[tuple[float, float, int, int]] = deque(
            maxlen=max(1, int(round(cfg.stats_window / cfg.ca_dt)))
        )
        self._values: tuple[float, float, float, float, int] | None = None  # of the samples

    def add(self, prev: Snapshot | None, now: Snapshot) -> None:
        x = global_x(now.X, self.wrap, self.x_offset)
        on = (x >= 0.0) & (x <= self.cfg.bridge_length)
        v = now.vel[on]
        crossings = 0
        if prev is not None and now.vid.size:
            j = np.searchsorted(prev.vid, now.vid)
            j_ok = np.minimum(j, max(prev.vid.size - 1, 0))
            found = (j < prev.vid.size) & (prev.vid[j_ok] == now.vid) if prev.vid.size else None
            if found is not None and found.any():
                X_mid = 0.5 * self.cfg.bridge_length - self.x_offset
                a, b = prev.X[j_ok[found]] - X_mid, now.X[found] - X_mid
                if self.wrap is None:
                    crossings = int(np.sum((a < 0.0) & (b >= 0.0)))
                else:
                    crossings = int(np.sum(np.floor(b / self.wrap) - np.floor(a / self.wrap)))
        self.samples.append((float(v.sum()), float(np.dot(v, v)), int(v.size), crossings))
        self._values = None

    def values(self) -> tuple[float, float, float, float, int]:
        """(mean speed m/s, its standard deviation m/s, density 1/m per lane, flow 1/s, n now)."""
        if self._values is None:  # read every communication step, changed once per node
            self._values = self._compute()
        return self._values

    def _compute(self) -> tuple[float, float, float, float, int]:
        if not self.samples:
            return 0.0, 0.0, 0.0, 0.0, 0
        s = np.array(self.samples, dtype=float)
        count = s[:, 2].sum()
        mean = s[:, 0].sum() / count if count else 0.0
        var = s[:, 1].sum() / count - mean * mean if count else 0.0
        density = s[:, 2].mean() / (self.cfg.bridge_length * self.cfg.n_lanes)
        flow = s[:, 3].sum() / (len(self.samples) * self.cfg.ca_dt)
        return mean, math.sqrt(max(var, 0.0)), density, flow, int(s[-1, 2])


def global_x(X: np.ndarray, wrap: float | None, x_offset: float) -> np.ndarray:
    """Global road coordinate of unwrapped positions X (m)."""
    return x_offset + (X if wrap is None else np.mod(X, wrap))


class TrafficModel:
    """Vehicles, slots and statistics at any time t >= 0 (advance monotonically).

    Parameters
    ----------
    cfg : TrafficConfig
    n_slots : tuple of 3 int
        Slots for heavy trucks, light trucks, cars.
    assign : bool
        Assign the slots at t = 0 (False: the vehicles only, for ``goto``).
    compiled : bool
        Run the automaton and step ``advance`` with their compiled kernels when they are
        available (else the numpy code; the same numbers either way).

    After ``advance(t)`` the slot outputs are in ``active``, ``slot_type``, ``lane`` (1-based),
    ``y``, ``x`` (m) and ``v`` (m/s); an inactive slot is parked at x = zone_start, v = 0, lane 1.
    """

    def __init__(
        self,
        cfg: TrafficConfig,
        n_slots: tuple[int, int, int],
        assign: bool = True,
        compiled: bool = True,
    ) -> None:
        cfg.validate()
        self.cfg = cfg
        self.kernel: TrafficKernel | None = None  # set once the slots and outputs exist
        self.dt = cfg.ca_dt
        self.source = CASource(cfg, compiled) if cfg.scenario == "ca" else ConvoySource(cfg)
        self.wrap = self.source.wrap
        self.x_offset = self.source.x_offset
        first = self.source.current()
        self.snaps = [first] + [self.source.next() for _ in range(3)]  # nodes -1, 0, 1, 2
        self.K = 0
        self.lane_y = np.asarray(cfg.lane_y[: cfg.n_lanes], dtype=float)
        self._lat_vid = np.zeros(0, dtype=np.int64)
        self._lat_t0 = np.zeros(0)
        self._lat_coef = np.zeros((0, 6))
        self._build_interval()
        self.stats = StatsWindow(cfg, self.wrap, self.x_offset)
        self.stats.add(self.snaps[0], self.snaps[1])
        self.slots = SlotTable(n_slots)
        n = self.slots.n
        self.active = np.zeros(n, dtype=bool)
        self.slot_type = self.slots.slot_type.copy()
        self.lane = np.ones(n, dtype=np.int64)
        self.y = np.full(n, self.lane_y[0])
        self.x = np.full(n, float(cfg.zone_start))
        self.v = np.zeros(n)
        self.n_in_zone = 0
        self.t = 0.0
        self._bind_kernel(compiled)
        if assign:
            self.advance(0.0)

    def _bind_kernel(self, compiled: bool) -> None:
        kernel = TrafficKernel(self) if compiled else None
        self.kernel_reason = "compiled=False" if kernel is None else kernel.reason
        self.kernel = kernel if kernel is not None and kernel.available else None

    def use_outputs(
        self, active: np.ndarray, lane: np.ndarray, y: np.ndarray, x: np.ndarray, v: np.ndarray
    ) -> None:
        """Write the slot outputs into these arrays from now on (an FMU's own variables):
        bool, int64 and float arrays of one slot each, C-contiguous; they take the values now."""
        for name, array in zip(("active", "lane", "y", "x", "v"), (active, lane, y, x, v),
                               strict=True):  # fmt: skip
            current = getattr(self, name)
            if array.shape != current.shape or array.dtype != current.dtype:
                raise ValueError(f"{C}: output {name} must be {current.shape} {current.dtype}")
            array[:] = current
            setattr(self, name, array)
        if self.kernel is not None:
            self.kernel.bind_outputs()

    def __getstate__(self) -> dict:
        # a copy (an FMU state) binds a kernel of its own to its own arrays (__setstate__)
        state = self.__dict__.copy()
        state["kernel"] = None
        state["_compiled"] = self.kernel is not None
        return state

    def __setstate__(self, state: dict) -> None:
        compiled = state.pop("_compiled")
        self.__dict__.update(state)
        self._bind_kernel(compiled)

    # ---------------------------------------------------------------------- intervals
    def _build_interval(self) -> None:
        """Coefficients of the motion between nodes K and K+1 for the vehicles at K+1."""
        s_prev, s_k, s_k1, s_k2 = self.snaps
        ids = s_k1.vid
        v1 = s_k1.vel
        P = np.empty((ids.size, 4))
        P[:, 2] = s_k1.X
        for col, snap in ((0, s_prev), (1, s_k), (3, s_k2)):
            P[:, col] = _align(snap.vid, snap.X, ids)
        # a vehicle that arrived or left (open road) is extended at its CA speed
        miss = np.isnan(P[:, 1])
        P[miss, 1] = P[miss, 2] - v1[miss] * self.dt
        miss = np.isnan(P[:, 0])
        P[miss, 0] = P[miss, 1] - v1[miss] * self.dt
        miss = np.isnan(P[:, 3])
        P[miss, 3] = P[miss, 2] + v1[miss] * self.dt
        self.iv_vid = ids
        self.iv_p = P[:, 1]
        self.iv_V = interval_speeds(P, self.dt)
        self.iv_lane = s_k1.lane
        self.iv_type = s_k1.vtype
        self._update_lateral(_align(s_k.vid, s_k.lane.astype(float), ids))
        if self.kernel is not None:
            self.kernel.bind_interval()

    def _update_lateral(self, lane_before: np.ndarray) -> None:
        """Carry each vehicle's lateral quintic over; start a new one where the lane changed."""
        t_k = self.K * self.dt
        T = self.cfg.lane_change_duration
        ids = self.iv_vid
        target = self.lane_y[self.iv_lane]
        coef = np.zeros((ids.size, 6))
        coef[:, 0] = target
        t0 = np.full(ids.size, t_k)
        j = np.searchsorted(self._lat_vid, ids)
        j_ok = np.minimum(j, max(self._lat_vid.size - 1, 0))
        if self._lat_vid.size:
            known = (j < self._lat_vid.size) & (self._lat_vid[j_ok] == ids)
        else:
            known = np.zeros(ids.size, dtype=bool)
        coef[known] = self._lat_coef[j_ok[known]]
        t0[known] = self._lat_t0[j_ok[known]]
        changed = known & ~np.isnan(lane_before) & (lane_before != self.iv_lane)
        if changed.any():
            y, yd, ydd = eval_quintic(coef[changed], t_k - t0[changed], T)
            coef[changed] = quintic_to_rest(y, yd, ydd, target[changed], T)
            t0[changed] = t_k
        self._lat_vid, self._lat_t0, self._lat_coef = ids, t0, coef

    def _next_node(self) -> None:
        self.K += 1
        self.snaps = self.snaps[1:] + [self.source.next()]
        self._build_interval()
        self.stats.add(self.snaps[0], self.snaps[1])

    # ---------------------------------------------------------------------- evaluation
    def vehicles_at(self, t: float) -> dict[str, np.ndarray]:
        """Every vehicle of the current interval at t in [t_K, t_K+1]: id, x, v, a, y, lane."""
        tau = (t - self.K * self.dt) / self.dt
        X, v, a = evaluate(self.iv_p, self.iv_V, tau, self.dt)
        y, _, _ = eval_quintic(self._lat_coef, t - self._lat_t0, self.cfg.lane_change_duration)
        lap = np.zeros(X.size, dtype=np.int64) if self.wrap is None else np.floor(X / self.wrap)
        return {
            "vid": self.iv_vid,
            "X": X,
            "x": global_x(X, self.wrap, self.x_offset),
            "lap": lap.astype(np.int64),
            "v": v,
            "a": a,
            "y": y,
            "lane": self.iv_lane,
            "type": self.iv_type,
        }

    def positions_at(self, times: list[float]) -> np.ndarray:
        """Global x (m, shape (vehicles, times)) of the current interval's vehicles at ``times``
        (s, in [t_K, t_K+1]; the model does not move): ``vehicles_at(t)["x"]`` to the bit.

        The basis integrals of ``evaluate`` are computed per time in scalar arithmetic, as
        ``evaluate`` computes them for one tau (Python and numpy scalars both take x ** 3 from
        the C library's pow); the per-vehicle sums are the same elementwise operations in the
        same order, broadcast over the times.
        """
        dt = self.dt
        basis = np.empty((3, len(times)))
        for j, t in enumerate(times):
            tau = min(max((t - self.K * dt) / dt, 0.0), 1.0)  # evaluate's clip
            s = 1.0 - tau
            i_p = tau**3 / 6.0
            i_m = (1.0 - s**3) / 6.0
            basis[:, j] = i_m, tau - i_p - i_m, i_p
        I_m, I_0, I_p = basis[0:1], basis[1:2], basis[2:3]
        Vm, V0, Vp = self.iv_V[:, 0:1], self.iv_V[:, 1:2], self.iv_V[:, 2:3]
        X = self.iv_p[:, None] + dt * ((V0 - Vm) / 6.0 + Vm * I_m + V0 * I_0 + Vp * I_p)
        return global_x(X, self.wrap, self.x_offset)

    def goto(self, t: float) -> dict[str, np.ndarray]:
        """Move the model to time t (s); return the vehicles there, with an ``in_zone`` mask."""
        if t < self.t - 1e-9:
            raise ValueError(f"{C}: time {t} s is before the model time {self.t} s")
        while t > (self.K + 1) * self.dt * (1.0 + 1e-12) + 1e-12:
            self._next_node()
        self.t = t
        veh = self.vehicles_at(t)
        x = veh["x"]
        veh["in_zone"] = (x >= self.cfg.zone_start) & (x <= self.cfg.zone_end)
        return veh

    def advance(self, t: float) -> None:
        """Move the model to time t (s) and update slots and outputs."""
        if self.kernel is not None:
            # the nodes as in goto, then vehicles_at, the zone and the slots in one C call
            if t < self.t - 1e-9:
                raise ValueError(f"{C}: time {t} s is before the model time {self.t} s")
            while t > (self.K + 1) * self.dt * (1.0 + 1e-12) + 1e-12:
                self._next_node()
            self.t = t
            n_in_zone = self.kernel.step(t)
            if n_in_zone < 0:
                self.n_in_zone = self.kernel.struct.n_in_zone
                raise self.slots.shortage(*self.kernel.shortage(), t)
            self.n_in_zone = n_in_zone
            return
        veh = self.goto(t)
        x, in_zone = veh["x"], veh["in_zone"]
        self.n_in_zone = int(in_zone.sum())
        idx = self.slots.update(veh["vid"], veh["type"], veh["lap"], in_zone, t)
        on = idx >= 0
        i = idx[on]
        self.active[:] = on
        self.x[:] = self.cfg.zone_start
        self.v[:] = 0.0
        self.lane[:] = 1
        self.y[:] = self.lane_y[0]
        self.x[on] = x[i]
        self.v[on] = veh["v"][i]
        self.lane[on] = veh["lane"][i] + 1
        self.y[on] = veh["y"][i]

    def statistics(self) -> tuple[float, float, float, float, int]:
        """(mean speed m/s, std m/s, density 1/m per lane, flow 1/s, vehicles on bridge now)."""
        return self.stats.values()


def _align(vid: np.ndarray, values: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """values of ``vid`` looked up for ``ids`` (both ascending); NaN where absent."""
    out = np.full(ids.size, np.nan)
    if vid.size == 0 or ids.size == 0:
        return out
    j = np.searchsorted(vid, ids)
    j_ok = np.minimum(j, vid.size - 1)
    found = (j < vid.size) & (vid[j_ok] == ids)
    out[found] = values[j_ok[found]]
    return out


def slot_demand(cfg: TrafficConfig, duration: float, step: float = 1.0) -> tuple[int, int, int]:
    """Most vehicles of each type in the zone at once over ``duration`` s (sampled every step).

    Use it to size ``n_slots_heavy``, ``n_slots_light`` and ``n_slots_car`` before a build.
    The samples are ``TrafficModel.goto``'s at t = 0, step, 2 step, ... (the times accumulated
    as a loop adds them), their positions goto's to the bit; the samples of one CA interval
    are evaluated together (``positions_at``).
    """
    model = TrafficModel(cfg, (0, 0, 0), assign=False)
    times = []
    t = 0.0
    while t <= duration + 1e-9:
        times.append(t)
        t += step
    most = np.zeros(3, dtype=np.int64)
    i = 0
    while i < len(times):
        model.goto(times[i])  # the interval of sample i, as goto finds it
        end = (model.K + 1) * model.dt * (1.0 + 1e-12) + 1e-12
        j = i + 1
        while j < len(times) and not times[j] > end:
            j += 1  # the samples goto would evaluate in the same interval
        x = model.positions_at(times[i:j])
        model.t = times[j - 1]
        in_zone = (x >= cfg.zone_start) & (x <= cfg.zone_end)
        for k in (1, 2, 3):
            count = (in_zone & (model.iv_type == k)[:, None]).sum(axis=0)
            most[k - 1] = max(most[k - 1], int(count.max()))
        i = j
    return int(most[0]), int(most[1]), int(most[2])
