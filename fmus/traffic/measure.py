"""Measurements on the automaton: fundamental diagram, bridge speed statistics, space-time data.

This file owns the post-processing used by the validation tests, the figures and docs/traffic.md
(Table 1 side by side). It runs the automaton of ``ca.py`` directly, without the smoothing and
slots of ``model.py``: the paper's statistics are those of the CA speeds.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fmus.traffic import ca
from fmus.traffic.model import TrafficConfig


def fundamental_diagram(
    p_slow: float,
    densities: np.ndarray | list[float],
    n_cells: int = 1000,
    warmup: int = 1000,
    steps: int = 1000,
    seed: int = 1,
    lambda2: float = 0.0,
    vmax: int = 5,
) -> np.ndarray:
    """Flow (vehicles per cell per step) of a single-lane ring for each density (veh/cell).

    Unit-length vehicles, all of the same vmax: the classic NaSch setting. The flow is the
    time mean of ``density · mean speed`` over ``steps`` after ``warmup`` steps.
    """
    flows = []
    for rho in densities:
        params = ca.CAParams(
            n_cells=n_cells,
            n_lanes=1,
            vmax=(vmax,) * 3,
            lengths=(1, 1, 1),
            p_slow=p_slow,
            lambda2=lambda2,
            lane_change=False,
        )
        rng = np.random.default_rng(seed)
        state = ca.init_ring(params, float(rho), rng)
        ca.run(state, params, rng, warmup)
        moved = 0
        for _ in range(steps):
            ca.step(state, params, rng)
            moved += int(state.vel.sum())
        flows.append(moved / (n_cells * steps))
    return np.array(flows)


def on_bridge(state: ca.CAState, cfg: TrafficConfig) -> np.ndarray:
    """Mask of the vehicles whose front (edge of the front cell) is within [0, bridge_length]."""
    x = cfg.road_start + (state.pos + 1) * cfg.cell_length
    return (x >= 0.0) & (x <= cfg.bridge_length)


def bridge_speed_statistics(
    cfg: TrafficConfig, steps: int = 3600, seed: int | None = None
) -> dict[str, float]:
    """Mean and standard deviation of the CA speeds on the bridge, over ``steps`` after warm-up.

    Every vehicle on the bridge at every step is one sample (vehicle-seconds), as a detector
    over the whole bridge would see them. Returns m/s and the sample count.
    """
    if seed is not None:
        cfg = replace(cfg, seed=seed)
    cfg.validate()
    params = cfg.ca_params()
    rng = np.random.default_rng(cfg.seed)
    state = ca.init_ring(params, cfg.occupancy, rng)
    ca.run(state, params, rng, cfg.warmup_steps)
    total = total2 = 0.0
    count = 0
    for _ in range(steps):
        ca.step(state, params, rng)
        v = state.vel[on_bridge(state, cfg)].astype(float) * cfg.cell_length / cfg.ca_dt
        total += float(v.sum())
        total2 += float(np.dot(v, v))
        count += int(v.size)
    mean = total / count if count else 0.0
    std = float(np.sqrt(max(total2 / count - mean * mean, 0.0))) if count else 0.0
    return {"mean": mean, "std": std, "samples": float(count), "vehicles": float(state.n)}


def space_time(cfg: TrafficConfig, steps: int) -> list[dict[str, np.ndarray]]:
    """Per step after the warm-up: global front position x (m), lane (1-based), speed (m/s)."""
    cfg.validate()
    params = cfg.ca_params()
    rng = np.random.default_rng(cfg.seed)
    state = ca.init_ring(params, cfg.occupancy, rng)
    ca.run(state, params, rng, cfg.warmup_steps)
    frames = []
    for _ in range(steps):
        ca.step(state, params, rng)
        frames.append(
            {
                "x": cfg.road_start + (state.pos + 1) * cfg.cell_length,
                "lane": state.lane + 1,
                "v": state.vel * cfg.cell_length / cfg.ca_dt,
                "type": state.vtype.copy(),
            }
        )
    return frames
