"""Two-lane Nagel–Schreckenberg cellular automaton with a next-nearest-neighbour braking term.

This file owns the discrete traffic model: the road of cells, the vehicles on it (integer front
cell, integer speed in cells per step, lane, type, length in cells) and one parallel update
step. It knows nothing about metres, slots or FMI: ``fmus/traffic/model.py`` maps cells to the
global road coordinate and smooths the motion for the vehicle models.

One step (all vehicles in parallel, from the state at the start of the step), after Nagel &
Schreckenberg (1992), Rickert et al. (1996) and eq. 21 of the seed paper:

0. lane change (two lanes only; symmetric rules of Rickert, Nagel, Schreckenberg & Latour,
   Physica A 231, 1996): a vehicle moves sideways to the other lane if
   incentive  ``gap < v + 1`` (it is hindered) and ``gap_other > v + 1`` (the other lane is
   not), safety  the cells beside it are empty and ``gap_back_other >= v_safe_back`` (the
   follower there cannot hit it), and a uniform draw ``< p_change``;
1. accelerate  ``v <- min(v + 1, vmax_type)``;
2. brake       ``v <- min(v, gap)`` (gap: empty cells to the rear of the vehicle ahead);
3. next-nearest-neighbour braking, our CA reading of eq. 21 (see docs/traffic.md): the stimulus
   ``s = kappa * (v_{n+2} - v_n)`` from the vehicle two ahead, with the speeds at the start of
   the step (time lag T2 = one step) and ``kappa = lambda2 / lambda1``; if ``s < 0`` the speed
   drops by ``floor(-s)`` plus one more with probability ``frac(-s)``, so the expected drop is
   exactly ``-s``; a positive stimulus changes nothing (rule 1 already accelerates as fast as
   the automaton allows, and going beyond ``gap`` would break rule 2's collision freedom);
4. randomise   with probability ``p_slow``: ``v <- max(v - 1, 0)``;
5. move        ``pos <- pos + v`` (mod n_cells on the ring; past the end a vehicle leaves an
   open road, and new ones arrive at its start).

With ``lambda2 = 0`` rule 3 is skipped (and draws nothing), so the automaton *is* plain NaSch
(two-lane: Rickert et al.) draw for draw.

Random numbers: one ``numpy.random.Generator``; per step, in this order and only when the rule
is active: ``rng.random(n)`` for lane changes, ``rng.random(n)`` for rule 3, ``rng.random(n)``
for rule 4 (vehicle i takes element i, vehicles in the order of the state arrays), then the
arrivals of an open road (``rng.random(n_lanes)``, then ``rng.choice(3, p=mix)`` for the type
of each lane's next waiting vehicle whose type is not yet drawn, in lane order). Vehicles keep
their order in the arrays (ascending id), so a run is fixed by its seed.

``numpy_step`` is the definition of a step. ``step`` and ``run`` (many steps) use the compiled
step of ``ca_kernel.c`` when it loads (``ca_kernel.py``; fmus/common/kernel.py says where the
library comes from) and ``numpy_step`` otherwise: the same states, bit for bit, and the same
draws from the same Generator, so a seed gives the same traffic either way. The compiled path
draws each step's doubles in one ``rng.random`` call (on a ring, those of many steps at once):
a Generator fills ``random(a + b)`` with the doubles of ``random(a)`` then ``random(b)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fmus.traffic import ca_kernel

COMPONENT = "Traffic"
#: gap used where there is no vehicle ahead (open road, empty lane): larger than any speed
NO_LEADER_GAP = 1 << 30
#: vehicle types, as in docs/conventions.md
HEAVY, LIGHT, CAR = 1, 2, 3
TYPE_NAMES = {HEAVY: "heavy", LIGHT: "light", CAR: "car"}
#: readings of an occupancy rho (CAParams.occupancy_definition)
OCCUPANCY_DEFINITIONS = ("cover", "vehicles")


@dataclass
class CAParams:
    """Parameters of the automaton. Cells and steps are its units; see docs/traffic.md.

    Attributes
    ----------
    n_cells : int
        Cells per lane (7.5 m each in the paper's setting: 315 for 1005 + 350 + 1005 m).
    n_lanes : int
        1 or 2. Both lanes run in the same direction.
    vmax : tuple of 3 int
        Maximum speed of heavy trucks, light trucks, cars, cells/step (5 = 135 km/h).
    lengths : tuple of 3 int
        Length of each type in cells (the cell length includes the gap to the vehicle ahead in
        a standing queue).
    mix : tuple of 3 float
        Shares of heavy trucks, light trucks, cars among vehicles; sum 1.
    p_slow : float
        NaSch randomisation probability (rule 4), 0..1.
    lambda1, lambda2 : float
        Sensitivities of eq. 21 to the nearest and the next-nearest vehicle ahead, 0..1 with
        lambda1 > 0; only kappa = lambda2 / lambda1 enters (``nnn_scale="ratio"``), or kappa =
        lambda2 per step (``nnn_scale="absolute"``).
    nnn_scale : str
        "ratio" (default) or "absolute", see above.
    lane_change : bool
        Allow lane changes (two lanes only).
    p_change : float
        Probability that a vehicle with incentive and safety changes lane, 0..1.
    back_gap : int or None
        Cells needed behind in the target lane; None: the largest vmax (Rickert et al.).
    boundary : str
        "ring" (periodic, as in the papers) or "open" (vehicles leave at the end, arrive at the
        start).
    arrival_prob : float
        Open road: probability per step and lane that a vehicle arrives (joins the lane's queue
        at the entrance), 0..1.
    occupancy_definition : str
        How ``init_ring`` reads an occupancy rho: "cover" (default), the share of the cells of
        all lanes covered by vehicles; "vehicles", vehicles per cell (rho · n_lanes · n_cells
        vehicles, whatever their lengths).
    """

    n_cells: int = 315
    n_lanes: int = 2
    vmax: tuple[int, int, int] = (5, 5, 5)
    lengths: tuple[int, int, int] = (3, 2, 1)
    mix: tuple[float, float, float] = (0.2, 0.3, 0.5)
    p_slow: float = 0.25
    lambda1: float = 0.2
    lambda2: float = 0.05
    nnn_scale: str = "ratio"
    lane_change: bool = True
    p_change: float = 0.8
    back_gap: int | None = None
    boundary: str = "ring"
    arrival_prob: float = 0.3
    occupancy_definition: str = "cover"

    def __post_init__(self) -> None:
        self.vmax = tuple(int(v) for v in self.vmax)
        self.lengths = tuple(int(v) for v in self.lengths)
        self.mix = tuple(float(v) for v in self.mix)
        self.validate()

    @property
    def kappa(self) -> float:
        """Weight of the next-nearest stimulus in rule 3 (cells/step per cells/step)."""
        if self.lambda2 == 0.0:
            return 0.0
        return self.lambda2 / self.lambda1 if self.nnn_scale == "ratio" else self.lambda2

    @property
    def safe_back_gap(self) -> int:
        """Cells a lane changer needs free behind it in the target lane."""
        return max(self.vmax) if self.back_gap is None else int(self.back_gap)

    def validate(self) -> None:
        """Raise ValueError naming the first bad parameter."""
        c = COMPONENT
        if self.n_cells < 2:
            raise ValueError(f"{c}: n_cells = {self.n_cells} must be >= 2")
        if self.n_lanes not in (1, 2):
            raise ValueError(f"{c}: n_lanes = {self.n_lanes} must be 1 or 2")
        names = ("heavy", "light", "car")
        for name, v in zip(names, self.vmax, strict=True):
            if not 1 <= v <= 20:
                raise ValueError(f"{c}: vmax_{name} = {v} cells/step must be in 1..20")
        for name, n in zip(names, self.lengths, strict=True):
            if not 1 <= n <= 10:
                raise ValueError(f"{c}: length_{name} = {n} cells must be in 1..10")
        if any(not (m >= 0.0) for m in self.mix) or abs(sum(self.mix) - 1.0) > 1e-9:
            raise ValueError(f"{c}: vehicle mix {self.mix} must be >= 0 and sum to 1")
        for name in ("p_slow", "p_change", "arrival_prob", "lambda2"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{c}: {name} = {v} must be in [0, 1]")
        if not 0.0 < self.lambda1 <= 1.0:
            raise ValueError(f"{c}: lambda1 = {self.lambda1} must be in (0, 1]")
        if self.nnn_scale not in ("ratio", "absolute"):
            raise ValueError(f"{c}: nnn_scale = {self.nnn_scale!r} must be 'ratio' or 'absolute'")
        if self.boundary not in ("ring", "open"):
            raise ValueError(f"{c}: boundary = {self.boundary!r} must be 'ring' or 'open'")
        if self.occupancy_definition not in OCCUPANCY_DEFINITIONS:
            raise ValueError(
                f"{c}: occupancy_definition = {self.occupancy_definition!r} must be one of "
                f"{', '.join(repr(d) for d in OCCUPANCY_DEFINITIONS)}"
            )
        if self.back_gap is not None and self.back_gap < 0:
            raise ValueError(f"{c}: back_gap = {self.back_gap} must be >= 0")


@dataclass
class CAState:
    """Vehicles on the road, one array element per vehicle, in ascending ``vid``.

    ``pos`` is the front cell (the vehicle covers ``pos - length + 1 .. pos``, mod n_cells on
    the ring), ``vel`` the speed of the last move (cells/step), ``odo`` the cells driven since
    the vehicle appeared (so ``start + odo`` is its unwrapped front cell), ``lane`` 0-based.
    """

    pos: np.ndarray
    vel: np.ndarray
    lane: np.ndarray
    vtype: np.ndarray
    length: np.ndarray
    vmax: np.ndarray
    vid: np.ndarray
    start: np.ndarray
    odo: np.ndarray
    step: int = 0
    next_vid: int = 0
    queue: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=np.int64))
    queue_type: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=np.int64))
    n_lane_changes: int = 0

    @property
    def n(self) -> int:
        return int(self.pos.size)

    def copy(self) -> CAState:
        return CAState(
            *(getattr(self, k).copy() for k in _ARRAYS),
            step=self.step,
            next_vid=self.next_vid,
            queue=self.queue.copy(),
            queue_type=self.queue_type.copy(),
            n_lane_changes=self.n_lane_changes,
        )


_ARRAYS = ("pos", "vel", "lane", "vtype", "length", "vmax", "vid", "start", "odo")


def empty_state() -> CAState:
    z = np.zeros(0, dtype=np.int64)
    return CAState(*(z.copy() for _ in _ARRAYS))


def make_state(
    params: CAParams,
    pos: np.ndarray,
    lane: np.ndarray,
    vtype: np.ndarray,
    vel: np.ndarray | None = None,
) -> CAState:
    """A state from given front cells, lanes (0-based) and types (1..3); checks no overlap."""
    pos = np.asarray(pos, dtype=np.int64)
    n = pos.size
    vtype = np.asarray(vtype, dtype=np.int64)
    lane = np.asarray(lane, dtype=np.int64)
    vel = np.zeros(n, dtype=np.int64) if vel is None else np.asarray(vel, dtype=np.int64)
    if np.any((vtype < 1) | (vtype > 3)):
        raise ValueError(f"{COMPONENT}: vehicle types {np.unique(vtype)} must be 1, 2 or 3")
    if np.any((lane < 0) | (lane >= params.n_lanes)):
        raise ValueError(f"{COMPONENT}: lanes {np.unique(lane)} outside 0..{params.n_lanes - 1}")
    length = np.asarray(params.lengths, dtype=np.int64)[vtype - 1]
    vmax = np.asarray(params.vmax, dtype=np.int64)[vtype - 1]
    if params.boundary == "ring":
        pos = pos % params.n_cells
    state = CAState(
        pos=pos.copy(),
        vel=vel.copy(),
        lane=lane.copy(),
        vtype=vtype.copy(),
        length=length,
        vmax=vmax,
        vid=np.arange(n, dtype=np.int64),
        start=pos.copy(),
        odo=np.zeros(n, dtype=np.int64),
        next_vid=n,
    )
    if overlaps(state, params):
        raise ValueError(f"{COMPONENT}: the given vehicles overlap")
    return state


def init_ring(params: CAParams, occupancy: float, rng: np.random.Generator) -> CAState:
    """Random start: types drawn from the mix until the road holds ``occupancy``.

    With ``occupancy_definition = "cover"`` (default) occupancy is the share of the cells of
    all lanes covered by vehicles (the paper's ρ; with all lengths 1 it is the vehicle density
    per cell): types are drawn until the cover is closest to it. With ``"vehicles"`` it is
    vehicles per cell: round(ρ · n_lanes · n_cells) vehicles of types drawn from the mix.
    Lanes are filled to equal cover; gaps are random; speeds start at 0 (the warm-up forgets
    the start).
    """
    if not 0.0 <= occupancy < 1.0:
        raise ValueError(f"{COMPONENT}: occupancy = {occupancy} must be in [0, 1)")
    total = params.n_lanes * params.n_cells
    target = occupancy * total
    lengths = np.asarray(params.lengths, dtype=np.int64)
    if params.occupancy_definition == "vehicles":
        n = int(round(target))
        types = rng.choice(3, size=n, p=np.asarray(params.mix)) + 1
    else:
        guess = int(target / max(1e-9, float(np.dot(params.mix, lengths)))) * 2 + 16
        types = rng.choice(3, size=guess, p=np.asarray(params.mix)) + 1
        cum = np.cumsum(lengths[types - 1])
        # the vehicle count whose cover is closest to the target
        k = int(np.searchsorted(cum, target))
        if k > 0 and (k >= cum.size or abs(cum[k - 1] - target) <= abs(cum[k] - target)):
            k -= 1
        n = k + 1 if target > 0 else 0
        types = types[:n]
    # greedy: each vehicle joins the lane with less cover (the first on a tie), so the lanes
    # hold equal cover; plain Python ints, as a loop over numpy scalars is slow
    cover_list = [0] * params.n_lanes
    lanes = []
    for ln in lengths[types - 1].tolist():
        j = min(range(params.n_lanes), key=cover_list.__getitem__)
        lanes.append(j)
        cover_list[j] += ln
    cover = np.array(cover_list, dtype=np.int64)
    lane = np.array(lanes, dtype=np.int64)
    if np.any(cover > params.n_cells):
        raise ValueError(f"{COMPONENT}: occupancy = {occupancy} does not fit on the road")
    pos = np.zeros(n, dtype=np.int64)
    for j in range(params.n_lanes):
        idx = np.flatnonzero(lane == j)
        if idx.size == 0:
            continue
        idx = idx[rng.permutation(idx.size)]
        free = params.n_cells - int(cover[j])
        gaps = rng.multinomial(free, np.full(idx.size, 1.0 / idx.size))
        ln = lengths[types[idx] - 1]
        # rear of vehicle m = offset + sum of (gap + length) of those before it + its gap
        rear = np.cumsum(gaps + ln) - ln
        # a ring starts anywhere; an open road starts at cell 0 so that nothing sticks out
        offset = int(rng.integers(params.n_cells)) if params.boundary == "ring" else 0
        pos[idx] = (offset + rear + ln - 1) % params.n_cells
    order = np.lexsort((pos, lane))  # array order: lane, then position (any order is valid)
    return make_state(params, pos[order], lane[order], types[order])


# -------------------------------------------------------------------------------- neighbours
def lane_order(state: CAState, params: CAParams) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the vehicle ahead and of the one two ahead in the same lane (-1: none)."""
    n = state.n
    order = np.lexsort((state.pos, state.lane))
    lanes_sorted = state.lane[order]
    starts = np.searchsorted(lanes_sorted, np.arange(params.n_lanes), side="left")
    ends = np.searchsorted(lanes_sorted, np.arange(params.n_lanes), side="right")
    k = np.arange(n)
    last = k + 1 == ends[lanes_sorted]
    if params.boundary == "ring":
        nxt_sorted = np.where(last, starts[lanes_sorted], k + 1)
    else:
        nxt_sorted = np.where(last, -1, k + 1)
    leader = np.full(n, -1, dtype=np.int64)
    ok = nxt_sorted >= 0
    leader[order[ok]] = order[nxt_sorted[ok]]
    second = np.full(n, -1, dtype=np.int64)
    has = leader >= 0
    second[has] = leader[leader[has]]
    return leader, second


def gaps_ahead(state: CAState, params: CAParams, leader: np.ndarray) -> np.ndarray:
    """Empty cells between each vehicle's front and the rear of its leader."""
    gap = np.full(state.n, NO_LEADER_GAP, dtype=np.int64)
    has = leader >= 0
    li = leader[has]
    raw = state.pos[li] - state.length[li] - state.pos[has]
    gap[has] = raw % params.n_cells if params.boundary == "ring" else raw
    return gap


def _other_lane_view(
    state: CAState, params: CAParams, lane: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sorted fronts, lengths and indices of lane ``lane``, unrolled over the ring, sentinels."""
    idx = np.flatnonzero(state.lane == lane)
    idx = idx[np.argsort(state.pos[idx], kind="stable")]
    f = state.pos[idx]
    ln = state.length[idx]
    if params.boundary == "ring" and idx.size:
        L = params.n_cells
        f = np.concatenate((f - L, f, f + L))
        ln = np.concatenate((ln, ln, ln))
        idx = np.concatenate((idx, idx, idx))
    big = NO_LEADER_GAP
    f = np.concatenate(([-big], f, [big]))
    ln = np.concatenate(([0], ln, [0]))
    idx = np.concatenate(([-1], idx, [-1]))
    return f, ln, idx


def side_gaps(state: CAState, params: CAParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each vehicle, the other lane: (cells beside free, gap ahead there, gap back there)."""
    n = state.n
    free = np.zeros(n, dtype=bool)
    ahead = np.zeros(n, dtype=np.int64)
    back = np.zeros(n, dtype=np.int64)
    for lane in range(params.n_lanes):
        me = np.flatnonzero(state.lane == lane)
        if me.size == 0:
            continue
        f, ln, _ = _other_lane_view(state, params, 1 - lane)
        p = state.pos[me]
        rear = p - state.length[me] + 1
        # first vehicle there whose front is at or beyond my rear: the only one that can
        # overlap my cells (vehicles in a lane do not overlap each other)
        j = np.searchsorted(f, rear, side="left")
        cand_rear = f[j] - ln[j] + 1
        free[me] = cand_rear > p
        ahead[me] = np.minimum(f[j] - ln[j] - p, NO_LEADER_GAP)
        back[me] = np.minimum(rear - 1 - f[j - 1], NO_LEADER_GAP)
    return free, ahead, back


def overlaps(state: CAState, params: CAParams) -> bool:
    """True if two vehicles share a cell (in any lane) or a vehicle leaves the road."""
    if state.n == 0:
        return False
    L = params.n_cells
    cells = state.pos[:, None] - np.arange(int(state.length.max()))[None, :]
    used = np.arange(int(state.length.max()))[None, :] < state.length[:, None]
    if params.boundary == "ring":
        cells = cells % L
    elif np.any(state.pos >= L) or np.any(state.pos - state.length + 1 < 0):
        return True
    key = (state.lane[:, None] * L + cells)[used]
    return bool(np.unique(key).size != key.size)


# -------------------------------------------------------------------------------- one step
#: doubles drawn per call of rng.random on a ring (the draws of many steps at once), 512 kB
_DRAW_BLOCK = 1 << 16


def step(
    state: CAState, params: CAParams, rng: np.random.Generator, compiled: bool = True
) -> CAState:
    """Advance the automaton by one step (in place); return the state.

    ``compiled`` False, or without the compiled kernel: ``numpy_step``; else the same step
    compiled (the same state and the same draws from ``rng``).
    """
    return run(state, params, rng, 1, compiled)


def run(
    state: CAState, params: CAParams, rng: np.random.Generator, steps: int, compiled: bool = True
) -> CAState:
    """Advance the automaton by ``steps`` steps (in place); return the state.

    The same as ``steps`` calls of ``step``: the same states and the same draws from ``rng``,
    also when the compiled kernel runs them (``compiled`` False or without it, ``numpy_step``
    runs). Many steps in one call spare the per-call cost of a warm-up.
    """
    if steps < 0:
        raise ValueError(f"{COMPONENT}: steps = {steps} must be >= 0")
    kernel = ca_kernel.load() if compiled else None
    if kernel is None or not kernel.available:
        for _ in range(steps):
            numpy_step(state, params, rng)
        return state
    if steps == 0:
        return state
    automaton = ca_kernel.Automaton(kernel, state, params)
    # the rules that draw n doubles each, as numpy_step decides it
    rules = int(params.n_lanes == 2 and params.lane_change)
    rules += int(params.kappa > 0.0) + int(params.p_slow > 0.0)
    if params.boundary == "ring":
        per_step = rules * state.n  # a ring keeps its vehicles
        block = max(1, _DRAW_BLOCK // max(per_step, 1))
        done = 0
        while done < steps:
            k = min(block, steps - done)
            automaton.run(rng.random(k * per_step), k)
            done += k
    else:
        mix = np.asarray(params.mix)
        for _ in range(steps):
            automaton.reserve(params.n_lanes)
            first = rules * automaton.n  # the arrivals' draws follow the rules'
            u = rng.random(first + params.n_lanes)
            # _exit_and_arrive draws the type of a lane's next vehicle when one waits there
            # after this step's arrivals and its type is not drawn yet, lane by lane
            for lane in range(params.n_lanes):
                waiting, vtype = automaton.queue(lane)
                if vtype == 0 and (waiting > 0 or u[first + lane] < params.arrival_prob):
                    automaton.set_queue_type(lane, int(rng.choice(3, p=mix)) + 1)
            automaton.run(u, 1)
    automaton.store(state)
    return state


def kernel_reason() -> str:
    """Why the compiled step does not run ("" when it does)."""
    return ca_kernel.load().reason


def numpy_step(state: CAState, params: CAParams, rng: np.random.Generator) -> CAState:
    """Advance the automaton by one step (in place), in numpy: the definition; return it."""
    n = state.n
    if n:
        if params.n_lanes == 2 and params.lane_change:
            _change_lanes(state, params, rng)
        _update_speeds(state, params, rng)
        state.pos += state.vel
        state.odo += state.vel
        if params.boundary == "ring":
            state.pos %= params.n_cells
    if params.boundary == "open":
        _exit_and_arrive(state, params, rng)
    state.step += 1
    return state


def _change_lanes(state: CAState, params: CAParams, rng: np.random.Generator) -> None:
    leader, _ = lane_order(state, params)
    gap = gaps_ahead(state, params, leader)
    free, ahead, back = side_gaps(state, params)
    look = state.vel + 1
    want = (gap < look) & (ahead > look)
    safe = free & (back >= params.safe_back_gap)
    u = rng.random(state.n)
    move = want & safe & (u < params.p_change)
    state.lane[move] = 1 - state.lane[move]
    state.n_lane_changes += int(move.sum())


def _update_speeds(state: CAState, params: CAParams, rng: np.random.Generator) -> None:
    leader, second = lane_order(state, params)
    gap = gaps_ahead(state, params, leader)
    v_old = state.vel
    v = np.minimum(np.minimum(v_old + 1, state.vmax), gap)
    kappa = params.kappa
    if kappa > 0.0:
        # eq. 21, next-nearest term: stimulus from the speed of the vehicle two ahead, at the
        # start of the step; without one (open road) there is no stimulus
        has = second >= 0
        v2 = np.where(has, v_old[np.maximum(second, 0)], v_old)
        drop = np.maximum(kappa * (v_old - v2), 0.0)
        whole = np.floor(drop)
        u = rng.random(state.n)
        dec = whole.astype(np.int64) + (u < drop - whole)
        v = np.maximum(v - dec, 0)
    if params.p_slow > 0.0:
        u = rng.random(state.n)
        v = np.where(u < params.p_slow, np.maximum(v - 1, 0), v)
    state.vel = v.astype(np.int64)


def _exit_and_arrive(state: CAState, params: CAParams, rng: np.random.Generator) -> None:
    keep = state.pos < params.n_cells
    if not np.all(keep):
        for k in _ARRAYS:
            setattr(state, k, getattr(state, k)[keep])
    state.queue[: params.n_lanes] += rng.random(params.n_lanes) < params.arrival_prob
    lengths = np.asarray(params.lengths, dtype=np.int64)
    vmaxes = np.asarray(params.vmax, dtype=np.int64)
    for lane in range(params.n_lanes):
        if state.queue[lane] == 0:
            continue
        if state.queue_type[lane] == 0:  # the type of the next waiting vehicle, drawn once
            state.queue_type[lane] = int(rng.choice(3, p=np.asarray(params.mix))) + 1
        t = int(state.queue_type[lane])
        ln = int(lengths[t - 1])
        in_lane = state.lane == lane
        rears = state.pos[in_lane] - state.length[in_lane] + 1
        first_rear = int(rears.min()) if rears.size else NO_LEADER_GAP
        if first_rear <= ln - 1:
            continue  # entrance blocked: the arrival waits in the queue
        front = ln - 1
        v0 = min(int(vmaxes[t - 1]), first_rear - front - 1)
        _append(state, front, v0, lane, t, ln, int(vmaxes[t - 1]))
        state.queue[lane] -= 1
        state.queue_type[lane] = 0


def _append(state: CAState, front: int, v: int, lane: int, t: int, ln: int, vmax: int) -> None:
    new = {
        "pos": front,
        "vel": v,
        "lane": lane,
        "vtype": t,
        "length": ln,
        "vmax": vmax,
        "vid": state.next_vid,
        "start": front,
        "odo": 0,
    }
    for k in _ARRAYS:
        setattr(state, k, np.append(getattr(state, k), np.int64(new[k])))
    state.next_vid += 1


def occupied_cells(state: CAState, params: CAParams) -> np.ndarray:
    """Boolean (n_lanes, n_cells): which cells hold a vehicle (for diagrams and checks)."""
    grid = np.zeros((params.n_lanes, params.n_cells), dtype=bool)
    for i in range(state.n):
        cells = state.pos[i] - np.arange(state.length[i])
        if params.boundary == "ring":
            cells %= params.n_cells
        cells = cells[(cells >= 0) & (cells < params.n_cells)]
        grid[state.lane[i], cells] = True
    return grid
