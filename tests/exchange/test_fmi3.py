"""FMI 3.0 co-simulation FMUs in our master, next to FMI 2.0 ones.

The FMI 3.0 vehicle is fmus/vehicles_fmi3/quarter_car_fmi3.py built with pythonfmu3; the driver
and the road are the C FMI 2.0 FMUs of c_fmus/. The reference is the same SSP with the C
quarter car (FMI 2.0, RK4), which test_foreign_fmus.py checks against a monolithic solve and
against our pythonfmu QuarterCar.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from c_tools import build_c_fmu, gcc
from fmpy.validation import validate_fmu
from fmu_checks import assert_initialization_fails

from orchestrator.fmu import FmuDescription, FmuInstance
from orchestrator.master import CoSimulation, MasterOptions
from orchestrator.record import MemoryRecorder
from orchestrator.ssp import read_system

REPO_ROOT = Path(__file__).resolve().parents[2]

pytest.importorskip("pythonfmu3")
try:
    gcc()
except FileNotFoundError:  # pragma: no cover - the project's machines have gcc
    pytest.skip("gcc is needed to compile the C FMUs", allow_module_level=True)

BUMP_SSD = REPO_ROOT / "tests" / "exchange" / "ssp" / "quarter_car_bump.ssd"
FZ = "car.wheel[1].Fz"


@pytest.fixture(scope="module")
def fmi3_car(tmp_path_factory):
    from fmus.vehicles_fmi3.quarter_car_fmi3 import build_quarter_car_fmi3

    return build_quarter_car_fmi3(tmp_path_factory.mktemp("fmi3"))


def run(car, stop=1.0, **options):
    system = read_system(BUMP_SSD)
    system.components["driver"].source_path = build_c_fmu("DriverC")
    system.components["road"].source_path = build_c_fmu("BumpRoadC")
    system.components["car"].source_path = car
    rec = MemoryRecorder()
    sim = CoSimulation(system, MasterOptions(step=1e-3, stop=stop, **options))
    sim.run([FZ, "car.active", "road.point[1].r"], rec)
    return np.array(rec.times), {k: np.asarray(v) for k, v in rec.data.items()}, sim


def test_fmi3_vehicle_is_a_valid_fmi3_fmu(fmi3_car):
    desc = FmuDescription(fmi3_car)
    assert desc.fmi_version == "3.0"
    assert desc.can_get_set_state
    assert validate_fmu(str(fmi3_car)) == []


@pytest.mark.parametrize(
    "options",
    [{}, {"algorithm": "jacobi"}, {"algorithm": "jacobi", "iterations": 3, "tolerance": 1e-12}],
    ids=["gauss-seidel", "jacobi", "jacobi-iterated"],
)
def test_fmi3_vehicle_runs_with_fmi2_fmus_and_agrees(fmi3_car, options):
    times, fmi3, sim = run(fmi3_car, **options)
    _, fmi2, _ = run(build_c_fmu("QuarterCarC"), **options)
    versions = {name: d.fmi_version for name, d in sim.descriptions.items()}
    assert versions == {"driver": "2.0", "car": "3.0", "road": "2.0"}
    assert np.all(fmi3["car.active"] == 1)  # an FMI 2.0 Boolean output into an FMI 3.0 input
    np.testing.assert_array_equal(fmi3["road.point[1].r"], fmi2["road.point[1].r"])
    diff = np.max(np.abs(fmi3[FZ] - fmi2[FZ]))
    print(
        options,
        f"FMI 3.0 pythonfmu3 car vs FMI 2.0 C car: max |dFz| = {diff:.2e} N "
        f"of a {np.ptp(fmi2[FZ]):.0f} N range",
    )
    assert np.ptp(fmi2[FZ]) > 1000.0  # the bump does excite the car
    assert diff < 1e-6 * np.ptp(fmi2[FZ])


def test_fmi3_instance_values_state_and_errors(fmi3_car):
    instance = FmuInstance("car", FmuDescription(fmi3_car))
    try:
        instance.set_start_value("ms", 1000.0)
        instance.set_start_value("active", "true")
        instance.setup(0.0, 1.0)
        instance.exit_initialization()
        assert instance.get_value("ms") == 1000.0
        assert instance.get_value("active") is True
        weight = (1000.0 + 151.0) * 9.81  # activation: static equilibrium on a level road
        assert instance.get_value("wheel[1].Fz") == pytest.approx(weight, rel=1e-12)
        real = instance.batch(["wheel[1].road_r", "v"])["Real"][0]
        instance.set(real, np.array([0.01, 0.0]))  # the road rises by 1 cm under the wheel
        state = instance.get_state()
        instance.do_step(0.0, 1e-3)
        after = instance.get_value("wheel[1].Fz")
        for k in range(1, 5):
            instance.do_step(k * 1e-3, 1e-3)
        instance.set_state(state)
        instance.do_step(0.0, 1e-3)
        assert instance.get_value("wheel[1].Fz") == after
        instance.free_state(state)
    finally:
        instance.terminate_and_free()
    assert_initialization_fails(fmi3_car, "ms", -5.0, r"instance 'car'.*ms = -5")


def test_fmi3_vehicle_activated_during_the_run_starts_on_the_road_of_its_new_place(fmi3_car):
    """As the FMI 2.0 vehicles (tests/component/test_vehicle_fmus.py): parked on one surface
    and activated elsewhere, the first step only places the car and the next one starts in
    equilibrium on the road of its new place (the road can only answer a step later)."""
    instance = FmuInstance("car", FmuDescription(fmi3_car))
    try:
        instance.setup(0.0, 1.0)
        instance.exit_initialization()
        real = instance.batch(["x", "v", "wheel[1].road_r"])["Real"][0]
        active = instance.batch(["active"])["Boolean"][0]
        h, t = 1e-3, 0.0
        instance.set(real, np.array([0.0, 25.0, 0.03]))  # the surface where it is parked
        for _ in range(5):
            instance.do_step(t, h)
            t += h
        static = None
        for i in range(300):
            road = 0.03 if i == 0 else -0.01  # the road of its new place, a step late
            instance.set(real, np.array([10.0 + 25.0 * i * h, 25.0, road]))
            if i == 0:
                instance.set(active, np.array([True]))
            fz = instance.get_value("wheel[1].Fz")
            if i == 1:
                static = fz  # placed again, in equilibrium on the new road
            if i >= 1:
                assert abs(fz - static) < 1e-6 * static, (i, fz, static)
            instance.do_step(t, h)
            t += h
    finally:
        instance.terminate_and_free()
