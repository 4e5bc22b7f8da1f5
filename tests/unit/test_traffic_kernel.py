"""The compiled traffic step (traffic_kernel.c) against TrafficModel.advance's numpy code.

Two models of one configuration, one with the kernel and one with ``compiled=False``, are
stepped side by side and compared at every communication point: active, lane and n_in_zone
identical, x, v and y to round-off (the kernel repeats numpy's arithmetic operation for
operation, so they agree exactly here; the tolerance allowed is 4 eps times the size of the
quantity: the ring length for x, the top speed for v, the outermost lane centre for y).
"""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import pytest

from fmus.common import kernel as compiled
from fmus.traffic.model import TrafficConfig, TrafficModel

EPS = np.finfo(float).eps
FAST = TrafficConfig(warmup_factor=1.0)


def _pair(cfg: TrafficConfig, slots: tuple[int, int, int]) -> tuple[TrafficModel, TrafficModel]:
    fast, ref = TrafficModel(cfg, slots), TrafficModel(cfg, slots, compiled=False)
    assert fast.kernel is not None, fast.kernel_reason
    assert ref.kernel is None and ref.kernel_reason == "compiled=False"
    return fast, ref


def _assert_same(fast: TrafficModel, ref: TrafficModel, at: float) -> None:
    cfg = ref.cfg
    np.testing.assert_array_equal(fast.active, ref.active, err_msg=f"t = {at}")
    np.testing.assert_array_equal(fast.lane, ref.lane, err_msg=f"t = {at}")
    assert fast.n_in_zone == ref.n_in_zone, at
    size = {"x": cfg.n_cells * cfg.cell_length + abs(cfg.road_start), "v": 5 * cfg.cell_length,
            "y": max(abs(y) for y in cfg.lane_y)}  # fmt: skip
    for name, scale in size.items():
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0,
                                   atol=4 * EPS * scale, err_msg=f"{name} at t = {at}")  # fmt: skip


def _run_both(cfg: TrafficConfig, slots: tuple[int, int, int], t_end: float, dt: float) -> dict:
    fast, ref = _pair(cfg, slots)
    _assert_same(fast, ref, 0.0)
    seen = {"active": 0, "lane 2": 0, "moving y": 0, "let go": 0, "max |dx|": 0.0}
    y_before, active_before = ref.y.copy(), ref.active.copy()
    for k in range(1, int(round(t_end / dt)) + 1):
        fast.advance(k * dt)
        ref.advance(k * dt)
        _assert_same(fast, ref, k * dt)
        seen["max |dx|"] = max(seen["max |dx|"], float(np.abs(fast.x - ref.x).max(initial=0)))
        seen["active"] += int(ref.active.sum())
        seen["lane 2"] += int(np.sum(ref.active & (ref.lane == 2)))
        seen["moving y"] += int(np.sum(ref.active & (ref.y != y_before)))
        seen["let go"] += int(np.sum(active_before & ~ref.active))
        y_before, active_before = ref.y.copy(), ref.active.copy()
    return seen


def test_busy_ring_with_lane_changes_is_the_numpy_step():
    seen = _run_both(replace(FAST, occupancy=0.3, seed=3), (10, 14, 22), 25.0, 0.01)
    # the comparison covered many slots, both lanes and lateral moves (lane changes)
    assert seen["active"] > 10000 and seen["lane 2"] > 1000 and seen["moving y"] > 100
    assert seen["max |dx|"] == 0.0  # operation for operation: the same numbers here


@pytest.mark.parametrize("dt", [1e-3, 0.37, 2.5])  # steps within a node and over several nodes
def test_shipped_zone_at_several_step_sizes_is_the_numpy_step(dt):
    cfg = replace(FAST, occupancy=0.15, seed=1, zone_start=-150.0, zone_end=360.0)
    t_end = 3.0 if dt < 0.01 else 60.0
    assert _run_both(cfg, (8, 10, 14), t_end, dt)["active"] > 0


def test_open_road_arrivals_and_departures_are_the_numpy_step():
    cfg = replace(FAST, boundary="open", arrival_rate=0.25, occupancy=0.05, zone_start=-1005.0,
                  zone_end=1300.0)  # fmt: skip
    seen = _run_both(cfg, (30, 30, 40), 200.0, 0.1)
    assert seen["active"] > 1000 and seen["let go"] > 10


def test_whole_ring_zone_lets_slots_go_on_each_lap_as_numpy_does():
    cfg = replace(FAST, occupancy=0.05, seed=2)
    cfg = replace(cfg, zone_start=cfg.road_start, zone_end=cfg.road_end)
    seen = _run_both(cfg, (12, 12, 16), 120.0, 0.05)
    assert seen["active"] > 1000 and seen["let go"] > 5  # the zone is left only by a new lap


def test_convoy_is_the_numpy_step_and_exact():
    cfg = TrafficConfig(scenario="convoy", convoy="1:1:16.67:-150;3:2:30:-400;2:2:22:-200",
                        zone_start=-100.0)  # fmt: skip
    fast, ref = _pair(cfg, (1, 1, 1))
    for k in range(1, 3001):
        t = k * 0.01
        fast.advance(t)
        ref.advance(t)
        _assert_same(fast, ref, t)
        if fast.active[0]:  # independent: constant speed from x0
            assert fast.x[0] == pytest.approx(-150.0 + 16.67 * t, abs=1e-9)


@pytest.mark.parametrize("use_kernel", [True, False])
def test_running_out_of_slots_raises_the_same_error_either_way(use_kernel):
    # 14 trucks 10 m apart at 20 m/s; 12 heavy slots: the 13th enters at t = 16 s
    convoy = ";".join(f"1:{1 + k % 2}:20:{-300 - 10 * k}" for k in range(14))
    cfg = TrafficConfig(scenario="convoy", convoy=convoy)
    model = TrafficModel(cfg, (12, 0, 0), compiled=use_kernel)
    assert (model.kernel is not None) == use_kernel
    t = 0.0
    with pytest.raises(ValueError) as err:
        while t < 40.0:
            t += 0.5
            model.advance(t)
    assert t == 16.0 and model.n_in_zone == 13
    assert str(err.value) == (
        "Traffic: needs 13 heavy-truck slots at t = 16.000 s (13 such vehicles in the "
        "modelled zone) but n_slots_heavy = 12; build the FMU with n_slots_heavy >= 13 (or "
        "shorten the zone)"
    )


def test_a_copy_steps_on_its_own_arrays_and_continues_as_the_original():
    cfg = replace(FAST, occupancy=0.3, seed=7)
    model = TrafficModel(cfg, (10, 14, 22))
    ref = TrafficModel(cfg, (10, 14, 22), compiled=False)
    for t in np.arange(1, 801) * 0.01:
        model.advance(t)
        ref.advance(t)
    saved = copy.deepcopy(model)  # what the FMU's get state keeps
    assert saved.kernel is not None and saved.x is not model.x
    for t in np.arange(801, 1501) * 0.01:
        model.advance(t)
    x_later = model.x.copy()
    for t in np.arange(801, 1501) * 0.01:  # the copy from t = 8 s gives the same traffic
        saved.advance(t)
        ref.advance(t)
        _assert_same(saved, ref, t)
    np.testing.assert_array_equal(saved.x, x_later)
    np.testing.assert_array_equal(model.x, x_later)  # stepping the copy left the original


def test_use_outputs_writes_into_the_given_arrays():
    model = TrafficModel(replace(FAST, occupancy=0.3, seed=4), (10, 14, 22))
    n = model.slots.n
    arrays = (np.zeros(n, bool), np.zeros(n, np.int64), np.zeros(n), np.zeros(n), np.zeros(n))
    model.use_outputs(*arrays)
    ref = TrafficModel(replace(FAST, occupancy=0.3, seed=4), (10, 14, 22), compiled=False)
    for t in (0.5, 1.5, 2.75):
        model.advance(t)
        ref.advance(t)
        for given, name in zip(arrays, ("active", "lane", "y", "x", "v"), strict=True):
            np.testing.assert_array_equal(given, getattr(ref, name))
    assert arrays[0].any()
    with pytest.raises(ValueError, match=r"output lane must be \(46,\) int64"):
        model.use_outputs(arrays[0], np.zeros(n), *arrays[2:])


def test_without_a_kernel_the_numpy_step_runs_and_says_why(monkeypatch):
    monkeypatch.setattr(compiled, "_LOADED", {})
    monkeypatch.setenv("VBI_KERNELS", "0")
    model = TrafficModel(replace(FAST, seed=4), (20, 20, 20))
    assert model.kernel is None and "VBI_KERNELS=0" in model.kernel_reason
    model.advance(2.5)
    assert model.active.any()
