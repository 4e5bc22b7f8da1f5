"""Many independent ring automata stepped together, each exactly as ``ca.step`` steps it.

This file owns the ensemble engine of the traffic calibration (``calibrate.py``): R replicas
(parameter set, occupancy, seed), all rings of the same size and lane count, held in one set of
concatenated arrays and advanced by one vectorised update per step. A single ring of the
paper's road has about 100 vehicles, so ``ca.step`` spends its time in numpy's per-call
overhead; the ensemble pays that overhead once for all replicas.

Each replica has its own ``numpy.random.Generator`` seeded as ``measure.bridge_speed_statistics``
seeds it, its start state is ``ca.init_ring``'s, and its draws are taken in ``ca.step``'s order
(lane changes, rule 3, rule 4, ``n`` doubles each, per step). A ``Generator`` fills
``random(a + b)`` with the same doubles as ``random(a)`` then ``random(b)``, so the engine draws
a block of steps at once. The result: every replica's trajectory is ``ca.step``'s, draw for draw
(test ``test_ensemble_is_ca_step_draw_for_draw``), and the speed statistics on the bridge are
``measure.bridge_speed_statistics``'s.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fmus.traffic import ca
from fmus.traffic.model import TrafficConfig

#: spacing of the replica-lane groups in the combined sort keys (values lie within +-2^30)
_GROUP = np.int64(1) << 33
_BIG = np.int64(ca.NO_LEADER_GAP)
#: steps of random numbers drawn per replica at once
_BLOCK = 64


class Ensemble:
    """Independent ring automata (``ca.CAParams`` with ``boundary = "ring"``) stepped together.

    Parameters
    ----------
    configs : sequence of TrafficConfig
        One per replica; all with the same ``n_cells`` and ``n_lanes`` and a ring boundary.
        Each starts as ``measure.bridge_speed_statistics`` starts it: ``default_rng(cfg.seed)``,
        ``ca.init_ring(cfg.ca_params(), cfg.occupancy, rng)``.
    """

    def __init__(self, configs: Sequence[TrafficConfig]) -> None:
        if not configs:
            raise ValueError("Traffic: an ensemble needs at least one configuration")
        self.configs = list(configs)
        self.params = [c.ca_params() for c in self.configs]
        p0 = self.params[0]
        for c, p in zip(self.configs, self.params, strict=True):
            c.validate()
            if p.boundary != "ring":
                raise ValueError(f"Traffic: ensemble boundary = {p.boundary!r} must be 'ring'")
            if (p.n_cells, p.n_lanes) != (p0.n_cells, p0.n_lanes):
                raise ValueError(
                    f"Traffic: ensemble rings differ ({p.n_cells} cells x {p.n_lanes} lanes "
                    f"vs {p0.n_cells} x {p0.n_lanes})"
                )
        self.L = p0.n_cells
        self.n_lanes = p0.n_lanes
        self.rngs = [np.random.default_rng(c.seed) for c in self.configs]
        states = [
            ca.init_ring(p, c.occupancy, rng)
            for c, p, rng in zip(self.configs, self.params, self.rngs, strict=True)
        ]
        self.counts = np.array([s.n for s in states], dtype=np.int64)
        self.offsets = np.concatenate(([0], np.cumsum(self.counts)))
        R = len(states)
        self.R = R
        self.rep = np.repeat(np.arange(R, dtype=np.int64), self.counts)
        self.pos = np.concatenate([s.pos for s in states])
        self.vel = np.concatenate([s.vel for s in states])
        self.lane = np.concatenate([s.lane for s in states])
        self.length = np.concatenate([s.length for s in states])
        self.vmax = np.concatenate([s.vmax for s in states])
        self.steps = 0

        def per_vehicle(values: list[float]) -> np.ndarray:
            return np.repeat(np.asarray(values, dtype=float), self.counts)

        # which rules draw random numbers, per replica, as ca.step decides it
        self.draws_lc = [p.n_lanes == 2 and p.lane_change for p in self.params]
        self.draws_nnn = [p.kappa > 0.0 for p in self.params]
        self.draws_slow = [p.p_slow > 0.0 for p in self.params]
        self.any_lc = any(self.draws_lc)
        self.any_nnn = any(self.draws_nnn)
        self.p_change = per_vehicle([p.p_change for p in self.params])
        self.kappa = per_vehicle([p.kappa for p in self.params])
        self.p_slow = per_vehicle([p.p_slow for p in self.params])
        self.back_gap = np.repeat(
            np.array([p.safe_back_gap for p in self.params], dtype=np.int64), self.counts
        )
        self.n_groups = R * self.n_lanes
        self._perm = np.arange(self.pos.size)
        # (step, rule, vehicle); 1.0 where a rule draws nothing: it never fires. A replica's
        # rules do not change, so the drawn parts are overwritten block after block.
        self._u = np.ones((_BLOCK, 3, self.pos.size))
        self._k = _BLOCK

    # ------------------------------------------------------------------ random numbers
    def _draw_block(self) -> None:
        """``_BLOCK`` steps of uniforms per replica, laid out (step, rule, vehicle)."""
        u = self._u
        for r, rng in enumerate(self.rngs):
            n = int(self.counts[r])
            if n == 0:
                continue  # ca.step does nothing on an empty road
            rules = [
                k
                for k, on in enumerate((self.draws_lc[r], self.draws_nnn[r], self.draws_slow[r]))
                if on
            ]
            if not rules:
                continue
            a, b = self.offsets[r], self.offsets[r + 1]
            block = rng.random(_BLOCK * len(rules) * n).reshape(_BLOCK, len(rules), n)
            if len(rules) == 3:
                u[:, :, a:b] = block
            else:
                u[:, rules, a:b] = block
        self._k = 0

    # ------------------------------------------------------------------ neighbours
    def _sorted(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vehicles in (replica, lane, front cell) order; each one's group; group starts.

        The previous step's order is the starting guess: vehicles keep their order in a lane
        but for wraps and lane changes, so the stable sort sees few, long runs.
        """
        group = self.rep * self.n_lanes + self.lane
        key = group * self.L + self.pos
        order = self._perm[np.argsort(key[self._perm], kind="stable")]
        self._perm = order
        starts = np.concatenate(([0], np.cumsum(np.bincount(group, minlength=self.n_groups))))
        return order, group, starts

    def _leaders(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Vehicle ahead and two ahead in the same replica and lane (rings: always one)."""
        order, group, starts = self._sorted()
        N = order.size
        gs = group[order]
        k = np.arange(N)
        last = k + 1 == starts[gs + 1]
        nxt_sorted = np.where(last, starts[gs], k + 1)
        leader = np.empty(N, dtype=np.int64)
        leader[order] = order[nxt_sorted]
        return leader, leader[leader], order, group, starts

    def _gaps(self, leader: np.ndarray) -> np.ndarray:
        return ((self.pos - self.length)[leader] - self.pos) % self.L

    def _side_gaps(
        self, order: np.ndarray, group: np.ndarray, starts: np.ndarray, idx: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``ca.side_gaps`` for the vehicles ``idx``: the other lane of their own replica.

        ``ca`` searches the other lane's fronts unrolled over the ring (f - L, f, f + L)
        for the first front at or beyond the vehicle's rear r, and takes the one before it.
        Here the search runs on the fronts of all groups in ``order`` for q = r mod L (keys
        offset by group, so no search leaves its group); a search past the group's last
        front wraps to its first one plus L, the one before its first is its last minus L,
        and r - q (0 or -L) shifts both back. An empty lane gives ``ca``'s sentinels.
        """
        L = self.L
        fronts = self.pos[order]
        keys = group[order] * _GROUP + fronts
        h = group[idx] ^ 1
        lo, hi = starts[h], starts[h + 1]
        empty = lo == hi
        p = self.pos[idx]
        rear = p - self.length[idx] + 1
        q = rear % L
        shift = rear - q
        j = np.searchsorted(keys, h * _GROUP + q, side="left")
        wrap = j >= hi
        jj = np.minimum(np.where(wrap, lo, j), order.size - 1)  # clipped: empty lanes only
        cand = fronts[jj] + np.where(wrap, L, 0) + shift
        cand_len = self.length[order[jj]]
        first = ~wrap & (j == lo)
        jp = np.clip(np.where(first, hi - 1, j - 1), 0, order.size - 1)
        prev = fronts[jp] - np.where(first, L, 0) + shift
        cand = np.where(empty, _BIG, cand)
        cand_len = np.where(empty, 0, cand_len)
        prev = np.where(empty, -_BIG, prev)
        free = cand - cand_len + 1 > p
        ahead = np.minimum(cand - cand_len - p, _BIG)
        back = np.minimum(rear - 1 - prev, _BIG)
        return free, ahead, back

    # ------------------------------------------------------------------ one step
    def step(self) -> None:
        """Advance every replica by one ``ca.step``."""
        if self._k == _BLOCK:
            self._draw_block()
        u = self._u[self._k]
        self._k += 1
        if self.any_lc:
            leader, _, order, group, starts = self._leaders()
            gap = self._gaps(leader)
            look = self.vel + 1
            # ca's decision is an AND of per-vehicle terms: the other lane is looked at only
            # for the hindered vehicles whose draw allows a change
            idx = np.flatnonzero((gap < look) & (u[0] < self.p_change))
            if idx.size:
                free, ahead, back = self._side_gaps(order, group, starts, idx)
                ok = free & (ahead > look[idx]) & (back >= self.back_gap[idx])
                moved = idx[ok]
                self.lane[moved] = 1 - self.lane[moved]
        leader, second, *_ = self._leaders()
        gap = self._gaps(leader)
        v_old = self.vel
        v = np.minimum(np.minimum(v_old + 1, self.vmax), gap)
        if self.any_nnn:
            drop = np.maximum(self.kappa * (v_old - v_old[second]), 0.0)
            whole = np.floor(drop)
            dec = whole.astype(np.int64) + (u[1] < drop - whole)
            v = np.maximum(v - dec, 0)
        v = np.where(u[2] < self.p_slow, np.maximum(v - 1, 0), v)
        self.vel = v.astype(np.int64)
        self.pos = (self.pos + self.vel) % self.L
        self.steps += 1

    def run(self, steps: int) -> None:
        for _ in range(int(steps)):
            self.step()

    def replica_state(self, r: int) -> dict[str, np.ndarray]:
        """Front cells, speeds and lanes of replica r (its ``ca.CAState`` array order)."""
        a, b = self.offsets[r], self.offsets[r + 1]
        return {"pos": self.pos[a:b], "vel": self.vel[a:b], "lane": self.lane[a:b]}


def bridge_speed_statistics(
    configs: Sequence[TrafficConfig], steps: int = 3600
) -> list[dict[str, float]]:
    """``measure.bridge_speed_statistics`` of every configuration, run as one ensemble.

    Each replica warms up for its ``warmup_steps`` (they may differ: a replica that is done
    waits, which does not change it, since replicas are independent) and is then measured
    over ``steps`` steps: every vehicle on the bridge at every step is one sample. Returns,
    per configuration, mean and standard deviation (m/s), the sample count and the vehicles.
    """
    ens = Ensemble(configs)
    warm = np.array([c.warmup_steps for c in ens.configs], dtype=np.int64)
    if np.any(warm != warm[0]):
        raise ValueError("Traffic: ensemble replicas must share warmup_steps")
    ens.run(int(warm[0]))
    # per replica and front cell: on the bridge as measure.on_bridge has it (front edge in
    # [0, bridge_length], the same floating-point test), looked up by rep * L + pos
    cells = np.arange(ens.L)
    on_bridge = np.concatenate(
        [
            ((x := c.road_start + (cells + 1) * c.cell_length) >= 0.0) & (x <= c.bridge_length)
            for c in ens.configs
        ]
    )
    vtop = int(ens.vmax.max()) + 1 if ens.vmax.size else 1
    hist = np.zeros(ens.R * vtop, dtype=np.int64)
    where = ens.rep * ens.L
    key = ens.rep * vtop
    for _ in range(int(steps)):
        ens.step()
        on = on_bridge[where + ens.pos]
        hist += np.bincount((key + ens.vel)[on], minlength=ens.R * vtop)
    hist = hist.reshape(ens.R, vtop)
    out = []
    k = np.arange(vtop, dtype=float)
    for r, c in enumerate(ens.configs):
        count = int(hist[r].sum())
        scale = c.cell_length / c.ca_dt
        if count:
            mean = float(np.dot(hist[r], k)) / count
            var = max(float(np.dot(hist[r], k * k)) / count - mean * mean, 0.0)
            out.append(
                {
                    "mean": mean * scale,
                    "std": float(np.sqrt(var)) * scale,
                    "samples": float(count),
                    "vehicles": float(ens.counts[r]),
                }
            )
        else:
            out.append({"mean": 0.0, "std": 0.0, "samples": 0.0, "vehicles": float(ens.counts[r])})
    return out
