"""The compiled automaton (ca_kernel.c) against ``ca.numpy_step``, bit for bit.

Two copies of one start state, each with its own Generator of one seed, are stepped side by
side: one by ``ca.numpy_step`` (the definition), one by ``ca.step`` or ``ca.run`` with the
kernel. After every step (or block of steps) every array of the states, their counters and
queues, and the Generators' states must be identical: the same traffic and the same stream of
random numbers, so that a seed reproduces a run on either path. Parameter sets: the shipped
ssp/params/traffic_paper.ssv and traffic_uncalibrated.ssv, open roads (two lanes and one),
lane changes off, plain NaSch (lambda2 = 0, rule 3 draws nothing), no random slowing, the
absolute next-nearest scale, a set back gap, the "vehicles" occupancy reading, mixed speed
limits, and an absurd kappa whose rule-3 drops exceed any speed.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fmus.common import kernel as compiled
from fmus.traffic import ca, ca_kernel
from fmus.traffic.model import CASource, TrafficConfig
from orchestrator.ssp import read_ssv

SSV_DIR = Path(__file__).resolve().parents[2] / "ssp" / "params"


def shipped(name: str, rho: float) -> ca.CAParams:
    return TrafficConfig.from_parameters(read_ssv(SSV_DIR / f"{name}.ssv")).ca_params()


PAPER = shipped("traffic_paper", 0.15)
UNCALIBRATED = shipped("traffic_uncalibrated", 0.15)
CASES = {
    "paper rho 0.15": (PAPER, 0.15),
    "paper rho 0.30": (PAPER, 0.30),
    "uncalibrated rho 0.30": (UNCALIBRATED, 0.30),
    "open road": (replace(PAPER, boundary="open", arrival_prob=0.35), 0.10),
    "open road, dense arrivals": (ca.CAParams(boundary="open", arrival_prob=0.9), 0.30),
    "open road, one lane": (ca.CAParams(n_lanes=1, boundary="open", arrival_prob=0.5), 0.20),
    "lane changes off": (replace(PAPER, lane_change=False), 0.30),
    "one lane": (ca.CAParams(n_lanes=1), 0.25),
    "plain NaSch": (ca.CAParams(lambda2=0.0), 0.30),
    "no random slowing": (ca.CAParams(p_slow=0.0, p_change=1.0, vmax=(3, 4, 5)), 0.10),
    "absolute scale, back gap": (ca.CAParams(nnn_scale="absolute", lambda2=0.6, back_gap=2), 0.3),
    "vehicles per cell, mixed vmax": (
        ca.CAParams(occupancy_definition="vehicles", vmax=(3, 4, 6), lengths=(4, 2, 1)),
        0.12,
    ),
    # few vehicles on a long road: the kernel's other sort
    "long sparse ring": (ca.CAParams(n_cells=3000, vmax=(3, 4, 5)), 0.03),
    "absurd kappa": (ca.CAParams(lambda1=1e-300), 0.30),
}


def assert_same(a: ca.CAState, b: ca.CAState, ra: np.random.Generator, rb: np.random.Generator):
    for name in ca_kernel.FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype == np.int64, name
        np.testing.assert_array_equal(x, y, err_msg=f"{name} at step {a.step}")
    assert (a.step, a.next_vid, a.n_lane_changes) == (b.step, b.next_vid, b.n_lane_changes)
    np.testing.assert_array_equal(a.queue, b.queue)
    np.testing.assert_array_equal(a.queue_type, b.queue_type)
    assert ra.bit_generator.state == rb.bit_generator.state, f"stream at step {a.step}"


def start(params: ca.CAParams, rho: float, seed: int = 7):
    ra, rb = np.random.default_rng(seed), np.random.default_rng(seed)
    return ca.init_ring(params, rho, ra), ca.init_ring(params, rho, rb), ra, rb


def step_both(
    params: ca.CAParams,
    ref: ca.CAState,
    fast: ca.CAState,
    r_ref: np.random.Generator,
    r_fast: np.random.Generator,
    steps: int,
) -> None:
    """``steps`` steps of ``ref`` by ``ca.numpy_step`` and of ``fast`` by ``ca.step``, side by
    side: the two must be the same after every one."""
    for _ in range(steps):
        ca.numpy_step(ref, params, r_ref)
        ca.step(fast, params, r_fast)
        assert_same(ref, fast, r_ref, r_fast)


def test_the_kernel_loads():
    kernel = ca_kernel.load()
    assert kernel.available, kernel.reason
    assert ca.kernel_reason() == ""
    assert ca_kernel.FIELDS == ca._ARRAYS


@pytest.mark.filterwarnings("ignore:invalid value encountered in cast")  # the absurd kappa
@pytest.mark.parametrize("case", CASES)
def test_compiled_step_is_the_numpy_step_bit_for_bit(case):
    params, rho = CASES[case]
    ref, fast, r_ref, r_fast = start(params, rho)
    seen = {"changes": 0, "arrivals": 0, "moving": 0}
    for _ in range(2000):
        ca.numpy_step(ref, params, r_ref)
        ca.step(fast, params, r_fast)
        assert_same(ref, fast, r_ref, r_fast)
        seen["moving"] += int(np.sum(ref.vel > 0))
    seen["changes"] = ref.n_lane_changes
    seen["arrivals"] = ref.next_vid - ref.vid.size if params.boundary == "open" else 0
    # the comparison saw the rules at work
    assert seen["moving"] > 1000
    if params.n_lanes == 2 and params.lane_change:
        assert seen["changes"] > 50
    if params.boundary == "open":
        assert ref.next_vid > 500  # vehicles arrived (and, with the road full, left)


@pytest.mark.parametrize("case", ["paper rho 0.15", "uncalibrated rho 0.30", "open road",
                                  "plain NaSch"])  # fmt: skip
def test_run_is_the_numpy_steps_over_blocks_of_draws(case):
    # a ring draws many steps' doubles at once; the block ends mid-run several times here
    params, rho = CASES[case]
    ref, fast, r_ref, r_fast = start(params, rho, seed=3)
    for steps in (1, 0, 999, 2000):
        for _ in range(steps):
            ca.numpy_step(ref, params, r_ref)
        ca.run(fast, params, r_fast, steps)
        assert_same(ref, fast, r_ref, r_fast)
    # and the stream goes on the same after the run
    assert r_ref.random() == r_fast.random()


def test_an_empty_road_draws_only_the_arrivals():
    for params in (ca.CAParams(), ca.CAParams(boundary="open", arrival_prob=0.2)):
        ref, fast = ca.empty_state(), ca.empty_state()
        r_ref, r_fast = np.random.default_rng(2), np.random.default_rng(2)
        step_both(params, ref, fast, r_ref, r_fast, 300)
        ca.run(fast, params, r_fast, 50)
        ca.run(ref, params, r_ref, 50, compiled=False)
        assert_same(ref, fast, r_ref, r_fast)


def test_a_given_state_steps_as_numpy_steps_it():
    # a state made by hand (make_state): a queue, vehicles side by side, one across the seam
    params = ca.CAParams(n_cells=40, lengths=(3, 2, 1))
    pos = [2, 5, 9, 10, 11, 39, 0, 3, 6, 10, 20]
    lane = [0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1]
    vtype = [1, 2, 3, 3, 3, 1, 2, 2, 3, 1, 3]
    vel = [3, 1, 0, 0, 1, 5, 2, 2, 0, 1, 4]
    ref = ca.make_state(params, pos, lane, vtype, vel)
    fast = ref.copy()
    r_ref, r_fast = np.random.default_rng(9), np.random.default_rng(9)
    step_both(params, ref, fast, r_ref, r_fast, 500)


def test_overlapping_vehicles_step_as_numpy_steps_them():
    # not a state the automaton makes (make_state refuses it): the kernel still repeats numpy
    params = ca.CAParams(n_cells=30, lengths=(3, 2, 1))
    good = ca.make_state(params, [4, 12, 20, 2, 9], [0, 0, 0, 1, 1], [3, 1, 2, 1, 3])
    good.pos[:] = [4, 5, 20, 2, 3]  # lane 0: a heavy truck over a car's cell
    ref, fast = good.copy(), good.copy()
    r_ref, r_fast = np.random.default_rng(4), np.random.default_rng(4)
    step_both(params, ref, fast, r_ref, r_fast, 40)


def test_a_ring_step_updates_the_arrays_as_numpy_does():
    # positions, lanes and odometers in place, a new speed array (for code holding them)
    params = CASES["paper rho 0.30"][0]
    for step in (ca.numpy_step, ca.step):
        state = ca.init_ring(params, 0.3, np.random.default_rng(1))
        arrays = {name: getattr(state, name) for name in ca_kernel.FIELDS}
        step(state, params, np.random.default_rng(1))
        for name, before in arrays.items():
            assert (getattr(state, name) is before) == (name != "vel"), (step, name)


def test_a_warm_up_in_the_model_is_the_numpy_warm_up(monkeypatch):
    from fmus.traffic import model as traffic_model

    cfg = TrafficConfig.from_parameters(read_ssv(SSV_DIR / "traffic_paper.ssv"))
    cfg = replace(cfg, occupancy=0.15, seed=5, warmup_factor=2.0)
    sources = []
    for use_kernel in (True, False):
        monkeypatch.setattr(traffic_model, "_WARM", {})
        sources.append(CASource(cfg, compiled=use_kernel))
    fast, ref = sources
    assert_same(ref.state, fast.state, ref.rng, fast.rng)
    for _ in range(20):
        a, b = fast.next(), ref.next()
        np.testing.assert_array_equal(a.X, b.X)
        np.testing.assert_array_equal(a.lane, b.lane)


def test_the_kernel_refuses_a_state_off_its_lanes():
    params = ca.CAParams(n_cells=50)
    state = ca.make_state(params, [3, 9], [0, 1], [3, 3])
    state.lane[1] = 2
    with pytest.raises(RuntimeError, match="lane is not one of the road's lanes"):
        ca.step(state, params, np.random.default_rng(0))
    state.lane[1], state.pos[0] = 1, 50
    with pytest.raises(RuntimeError, match="off the road"):
        ca.step(state, params, np.random.default_rng(0))


def test_without_the_kernel_numpy_steps_and_says_why(monkeypatch):
    monkeypatch.setattr(compiled, "_LOADED", {})
    monkeypatch.setattr(ca_kernel, "_KERNEL", None)
    monkeypatch.setenv("VBI_KERNELS", "0")
    assert "VBI_KERNELS=0" in ca.kernel_reason()
    params, rho = CASES["open road"]
    ref, other, r_ref, r_other = start(params, rho)
    for _ in range(200):
        ca.numpy_step(ref, params, r_ref)
        ca.step(other, params, r_other)
    ca.run(ref, params, r_ref, 100, compiled=False)
    ca.run(other, params, r_other, 100)
    assert_same(ref, other, r_ref, r_other)


def test_compiled_false_never_loads_the_kernel(monkeypatch):
    def no_load():
        raise AssertionError("the kernel was loaded")

    monkeypatch.setattr(ca_kernel, "load", no_load)
    params = ca.CAParams()
    state = ca.init_ring(params, 0.2, np.random.default_rng(0))
    ca.run(state, params, np.random.default_rng(0), 5, compiled=False)
    ca.step(state, params, np.random.default_rng(0), compiled=False)
    assert state.step == 6


def test_negative_steps_are_refused():
    params = ca.CAParams()
    with pytest.raises(ValueError, match="steps = -1"):
        ca.run(ca.empty_state(), params, np.random.default_rng(0), -1)
