"""The study's fleet path against the fully coupled co-simulation, through the real FMUs.

The fleet path (the WheelLoads FMU drives every vehicle on the road of the case and rides the
deck the Bridge FMU feeds back under its wheels, at a 5 ms communication step) claims to be
the fully coupled system, every vehicle in one FMU. The reference is the coupled path: one
Truck18 or QuarterCar FMU per vehicle, the Road FMU, the Bridge FMU, at 1 ms. Both are given
the same road (seed and class), the same trucks (tyre seed) and the same traffic, and Rd, Rs
and IM per span come from ``orchestrator.studies.impact`` as the study computes them.
Criteria (the study's): every span's max mid-span deflection within 1 % and IM within 0.01.

- A truck alone on a class-E road at 33 m/s (off the CA's node speeds), at the study's step
  (``cases.STEP_FLEET``). The one-way edwl path misses there by several %: the check sees the
  deck's feedback, so a fleet that lost it would fail.
- The light truck (class E, 33 m/s) and the sedan (class E, 15 m/s) alone at the study's
  step: their wheel hop excites bridge modes that a bridge step with a period error (as
  Newmark's rule has: 7 % at 30 Hz and 5 ms) would put off by more than IM 0.01
  (scripts/compare_paths.py measures every vehicle, class and speed;
  docs/traffic_on_bridge.md).
- CA traffic on a class-D road (ρ = 0.15, the study's replicate 0), the same realisation on
  both paths at the study's step.

The whole matrix, the traffic over three replicates and the cost of each step are
``python scripts/compare_paths.py`` (benchmarks/results/compare_paths/).
"""

from __future__ import annotations

import functools

import pytest

from orchestrator.simulate import simulate
from orchestrator.studies import cases
from orchestrator.studies.grid import CaseSpec
from orchestrator.studies.impact import SpanImpact, response_summary, span_impacts
from orchestrator.studies.systems import (
    TRAFFIC_ZONE,
    convoy_traffic_system,
    traffic_record_patterns,
    traffic_system,
)

pytestmark = pytest.mark.slow

RD_TOLERANCE, IM_TOLERANCE = 0.01, 0.01  # the study's criteria
ROAD_SEED, TYRE_SEED, LANE = 7, 3, 1  # as scripts/compare_paths.py
APPROACH = -TRAFFIC_ZONE[0]  # m: a vehicle enters the traffic zone 150 m before the deck
PAST_END = 370.0  # m: the front axle this far from the deck's start, every wheel has left
TRAFFIC_DURATION = 10.0  # s of CA traffic (the study's cases have 40)


def road(road_class: int, seed: int) -> dict:
    """The study's road (``cases.road_parameters``) at a given class, 1..5 = A..E."""
    return {**cases.road_parameters(seed), "roughness_mode": 3, "class_given": road_class}


def spans_of(builder, step: float) -> list[SpanImpact]:
    """Rd, Rs, IM of every span of one run, as the study has them."""
    run = simulate(builder, traffic_record_patterns(), step=step)
    w = run.stack("bridge.span[{}].w_mid")
    ws = run.stack("bridge_static.span[{}].w_mid_static")
    return span_impacts(response_summary(w, ws, run.times))[0]


@functools.cache
def alone(vtype: int, speed: float, road_class: int, path: str, step: float) -> list[SpanImpact]:
    """One vehicle in lane 1 from the traffic zone's start until it has left the deck."""
    builder = convoy_traffic_system(
        f"alone_{vtype}_{path}", [(vtype, LANE, speed, -APPROACH)], path=path,
        road=road(road_class, ROAD_SEED), stop=(APPROACH + PAST_END) / speed, step=step,
        tyre_seed=TYRE_SEED,
    )  # fmt: skip
    return spans_of(builder, step)


def errors(ours: list[SpanImpact], reference: list[SpanImpact]) -> tuple[list, list, str]:
    """Per span: Rd / Rd_ref − 1 and IM − IM_ref, and a line that shows them."""
    rd = [a.rd / b.rd - 1.0 for a, b in zip(ours, reference, strict=True)]
    im = [a.im - b.im for a, b in zip(ours, reference, strict=True)]
    shown = "; ".join(f"span {b.span}: Rd {e:+.2%}, IM {a.im:.4f} vs {b.im:.4f}"
                      for a, b, e in zip(ours, reference, rd, strict=True))  # fmt: skip
    return rd, im, shown


def assert_meets_the_criteria(ours: list[SpanImpact], reference: list[SpanImpact]) -> None:
    rd, im, shown = errors(ours, reference)
    print(shown)
    assert max(abs(e) for e in rd) <= RD_TOLERANCE, shown
    assert max(abs(e) for e in im) <= IM_TOLERANCE, shown


def test_a_truck_alone_on_the_fleet_path_is_its_coupled_run():
    case = dict(vtype=1, speed=33.0, road_class=5)
    coupled = alone(**case, path="coupled", step=cases.STEP_COUPLED)
    assert all(s.rs > 1e-4 for s in coupled)  # it crossed every span
    assert_meets_the_criteria(alone(**case, path="fleet", step=cases.STEP_FLEET), coupled)
    # without the deck's feedback (the one-way loads) the same truck misses by far more
    one_way, _, shown = errors(alone(**case, path="edwl", step=cases.STEP_FLEET), coupled)
    print(f"edwl: {shown}")
    assert max(abs(e) for e in one_way) > 3 * RD_TOLERANCE, shown


@pytest.mark.parametrize(
    "vtype, speed, road_class", [(2, 33.0, 5), (3, 15.0, 5)], ids=["light-truck", "sedan"]
)
def test_a_quarter_car_alone_on_the_fleet_path_is_its_coupled_run(vtype, speed, road_class):
    case = dict(vtype=vtype, speed=speed, road_class=road_class)
    coupled = alone(**case, path="coupled", step=cases.STEP_COUPLED)
    assert_meets_the_criteria(alone(**case, path="fleet", step=cases.STEP_FLEET), coupled)


def test_ca_traffic_on_the_fleet_path_is_its_coupled_run():
    seeds = CaseSpec(1, 0.0, 0.15, 0).seeds()  # the study's replicate 0
    runs = {}
    for path, step in (("coupled", cases.STEP_COUPLED), ("fleet", cases.STEP_FLEET)):
        builder = traffic_system(
            f"ca_{path}", rho=0.15, seed=seeds["traffic"], path=path,
            road=road(4, seeds["road"]), stop=TRAFFIC_DURATION, step=step,
            tyre_seed=seeds["tyre"],
        )  # fmt: skip
        if path == "coupled":
            assert sum(name.startswith("vehicle") for name in builder.components) >= 15
        runs[path] = spans_of(builder, step)
    assert all(s.rd > 5e-4 for s in runs["coupled"])  # traffic on every span
    assert_meets_the_criteria(runs["fleet"], runs["coupled"])
