"""Impact factors from real co-simulations behave as they must (the study's physical checks).

A quarter car (the sedan of table 4) crosses the 25 m beam through the Traffic, QuarterCar,
Road and Bridge FMUs; IM = (Rd - Rs)/Rs with Rs the static deflection under the car's weight,
PL³/48EI (closed form).
"""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.simulate import simulate
from orchestrator.studies.catalogue import ssv
from orchestrator.studies.impact import impact_factor
from orchestrator.studies.systems import Vehicle, convoy_system

LENGTH = 25.0


def sedan_im(speed: float, road: dict | None, step: float = 1e-3) -> float:
    car = ssv("sedan")
    beam = ssv("bridge_single_25m")
    x0 = -20.0 if road is not None else 0.0  # on a rough road the car arrives vibrating
    vehicle = Vehicle("quarter_car", car, speed=speed, x0=x0)
    stop = (LENGTH - x0) / speed
    builder = convoy_system(
        "sedan_im", [vehicle], stop=stop, step=step, spans=[LENGTH], bridge_parameters=beam,
        road_parameters=road, zone=(x0, LENGTH + 1.0),
    )  # fmt: skip
    w_mid = simulate(builder, ["bridge.span[1].w_mid"])["bridge.span[1].w_mid"]
    weight = (car["ms"] + car["mu"]) * 9.81
    rs = weight * LENGTH**3 / (48 * beam["E"] * beam["Iy"])
    return impact_factor(float(np.max(np.abs(w_mid))), rs)


def test_impact_factor_tends_to_zero_for_a_slow_vehicle_on_a_smooth_road():
    slow = sedan_im(1.0, None, step=5e-3)
    fast = sedan_im(30.0, None)
    print(f"IM smooth road: {slow:.4f} at 1 m/s, {fast:.4f} at 30 m/s")
    assert abs(slow) < 0.01
    assert fast > 5 * abs(slow)  # the check can tell a slow crossing from a fast one


def test_impact_factor_grows_with_the_road_class_on_average():
    means = []
    for road_class in (1, 3, 5):  # A, C, E in the paper's convention
        ims = [
            sedan_im(20.0, {"roughness_mode": 3, "class_given": road_class, "seed": seed})
            for seed in (1, 2, 3)
        ]
        means.append(float(np.mean(ims)))
    print("mean IM for classes A, C, E:", [f"{m:.3f}" for m in means])
    assert means[0] < means[1] < means[2]


@pytest.mark.parametrize("speed", [10.0, 25.0])
def test_impact_factor_is_finite_and_positive_on_a_rough_road(speed):
    assert 0 < sedan_im(speed, {"roughness_mode": 3, "class_given": 3, "seed": 4}) < 2
