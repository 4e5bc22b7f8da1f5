"""FMUs written in C (no Python inside) run in our master: a vehicle, a road, a driver, a mass.

The C sources are in c_fmus/ and are compiled with gcc at test time against the FMI 2.0 headers
fmpy ships. Each result is checked against something independent: a closed-form value, a
monolithic ODE solve of the same equations (scipy), or our own pythonfmu FMU in the same SSP.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from c_tools import build_c_fmu, gcc
from fmpy.validation import validate_fmu
from fmu_checks import assert_initialization_fails
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from orchestrator.errors import VbiError
from orchestrator.master import CoSimulation, MasterOptions
from orchestrator.record import MemoryRecorder
from orchestrator.ssp import read_system

REPO_ROOT = Path(__file__).resolve().parents[2]

try:
    gcc()
except FileNotFoundError:  # pragma: no cover - the project's machines have gcc
    pytest.skip("gcc is needed to compile the C FMUs", allow_module_level=True)

HERE = REPO_ROOT / "tests" / "exchange"
BUMP_SSD = HERE / "ssp" / "quarter_car_bump.ssd"
TWO_MASS_SSD = REPO_ROOT / "ssp" / "examples" / "two_mass.ssd"
PY_QUARTER_CAR = REPO_ROOT / "fmus" / "vehicles" / "QuarterCar.py"
C_FMUS = ("QuarterCarC", "BumpRoadC", "DriverC", "OscillatorC")
SEDAN = {"ms": 1460.0, "mu": 151.0, "ks": 434920.0, "cs": 5820.0, "kt": 702000.0, "g": 9.81}


@pytest.fixture(scope="module")
def c_fmu():
    built = {name: build_c_fmu(name) for name in C_FMUS}
    return built.__getitem__


def bump_system(c_fmu, car=None):
    system = read_system(BUMP_SSD)
    system.components["driver"].source_path = c_fmu("DriverC")
    system.components["road"].source_path = c_fmu("BumpRoadC")
    system.components["car"].source_path = car or c_fmu("QuarterCarC")
    return system


def run(system, record, stop=1.0, overrides=None, step=1e-3, **options):
    """Run with the master and record the variables named in ``record``."""
    rec = MemoryRecorder()
    sim = CoSimulation(system, MasterOptions(step=step, stop=stop, **options), overrides)
    sim.run(list(record), rec)
    return np.array(rec.times), {k: np.asarray(v) for k, v in rec.data.items()}, sim


def bump(x, x0=3.0, length=2.0, height=0.01):
    """Elevation and slope of BumpRoadC's cosine bump (its defining formula, written again)."""
    s = np.asarray(x, dtype=float) - x0
    inside = (s >= 0) & (s <= length)
    r = np.where(inside, 0.5 * height * (1 - np.cos(2 * np.pi * s / length)), 0.0)
    drdx = np.where(inside, height * np.pi / length * np.sin(2 * np.pi * s / length), 0.0)
    return r, drdx


def monolithic_quarter_car(times, speed=10.0, p=SEDAN):
    """The quarter car on the bump with the exact road under the wheel (no co-simulation)."""
    t0 = (p["ms"] + p["mu"]) * p["g"]

    def rhs(t, y):
        u, _ = bump(speed * t)
        zs, zu, vs, vu = y
        tyre = max(0.0, t0 + p["kt"] * (float(u) - zu))
        susp = p["ks"] * (zs - zu) + p["cs"] * (vs - vu)
        return [vs, vu, -susp / p["ms"], (susp + tyre - t0) / p["mu"]]

    sol = solve_ivp(
        rhs, (0, times[-1]), [0, 0, 0, 0], t_eval=times, rtol=1e-10, atol=1e-13, max_step=2e-4
    )
    u, _ = bump(speed * times)
    return sol.y, t0 + p["kt"] * (u - sol.y[1])


# ---------------------------------------------------------------------------- the artefacts
@pytest.mark.parametrize("name", C_FMUS)
def test_c_fmus_pass_fmpy_validation(c_fmu, name):
    assert validate_fmu(str(c_fmu(name))) == []


# ---------------------------------------------------------------------------- quarter car
def test_c_quarter_car_on_a_level_road_carries_its_weight(c_fmu):
    times, data, _ = run(
        bump_system(c_fmu), ["car.wheel[1].Fz"], stop=0.2, overrides={("road", "bump_height"): 0.0}
    )
    weight = (SEDAN["ms"] + SEDAN["mu"]) * SEDAN["g"]
    np.testing.assert_allclose(data["car.wheel[1].Fz"], weight, rtol=1e-12)


def test_master_evaluates_feedthrough_road_after_the_vehicle(c_fmu):
    system = bump_system(c_fmu)
    times, data, sim = run(system, ["road.point[1].r", "driver.slot[1].x"])
    # the road answers for the position the car reached in this step, not the previous one
    assert sim.order.index("road") > sim.order.index("car") > sim.order.index("driver")
    np.testing.assert_allclose(data["driver.slot[1].x"], 10.0 * times, atol=1e-12)
    np.testing.assert_allclose(data["road.point[1].r"], bump(10.0 * times)[0], atol=1e-15)


def test_c_quarter_car_matches_a_monolithic_solve(c_fmu):
    times, data, _ = run(bump_system(c_fmu), ["car.zs", "car.zu", "car.wheel[1].Fz"])
    y, fz = monolithic_quarter_car(times)
    err_z = max(np.max(np.abs(data["car.zs"] - y[0])), np.max(np.abs(data["car.zu"] - y[1])))
    # Gauss-Seidel steps the road after the car, so the Fz recorded at t is the tyre force of
    # the state at t on the road height at the position of t - h: rebuild that from the solve
    weight = (SEDAN["ms"] + SEDAN["mu"]) * SEDAN["g"]
    u_lagged = bump(10.0 * np.maximum(times - 1e-3, 0.0))[0]
    fz_lagged = weight + SEDAN["kt"] * (u_lagged - y[1])
    err_f = np.max(np.abs(data["car.wheel[1].Fz"] - fz_lagged))
    lag = np.max(np.abs(data["car.wheel[1].Fz"] - fz))
    print(
        f"C quarter car vs monolithic: |dz| <= {err_z:.2e} m (bump 10 mm); |dFz| <= "
        f"{err_f:.2f} N with the one-step road lag, {lag:.0f} N without, "
        f"of a {np.ptp(fz):.0f} N range"
    )
    assert err_z < 2e-5  # 0.2 % of the bump height: the coupling's first-order hold
    assert err_f < 1e-3 * np.ptp(fz)


def test_c_fmu_error_message_reaches_the_user(c_fmu):
    match = r"car.*QuarterCarC: parameter ms = -1 must be"
    assert_initialization_fails(c_fmu("QuarterCarC"), "ms", -1.0, match)
    with pytest.raises(VbiError, match=r"instance 'car': initialization failed"):
        run(bump_system(c_fmu), ["car.wheel[1].Fz"], stop=0.01, overrides={("car", "ms"): -1.0})


def test_c_quarter_car_replaces_our_pythonfmu_quarter_car(c_fmu, fmu_builder):
    if not PY_QUARTER_CAR.is_file():
        pytest.skip("fmus/vehicles/QuarterCar.py is not written yet")
    ours = fmu_builder("fmus/vehicles/QuarterCar.py")
    record = ["car.wheel[1].Fz", "car.wheel[1].x"]
    times, c_data, _ = run(bump_system(c_fmu), record)
    _, py_data, _ = run(bump_system(c_fmu, car=ours), record)
    fz_c, fz_py = c_data["car.wheel[1].Fz"], py_data["car.wheel[1].Fz"]
    # Both against the monolithic solve: the C car holds the road height of t over the step
    # (zero-order hold, its Fz lags by about kt*v*dr/dx*h); ours carries it forward with its
    # slope (first-order hold), so it must be at least as close to the truth.
    _, fz_true = monolithic_quarter_car(times)
    err_c, err_py = np.max(np.abs(fz_c - fz_true)), np.max(np.abs(fz_py - fz_true))
    diff = np.max(np.abs(fz_c - fz_py))
    print(
        f"C vs pythonfmu QuarterCar in one SSP: max |dFz| = {diff:.3g} N "
        f"({diff / np.ptp(fz_py):.2e} of the range); against the monolithic solve "
        f"C {err_c:.3g} N, ours {err_py:.3g} N"
    )
    np.testing.assert_allclose(c_data["car.wheel[1].x"], py_data["car.wheel[1].x"], atol=1e-12)
    assert err_py <= err_c
    assert diff <= 1.05 * err_c  # they differ by no more than the C car's own hold error


# ---------------------------------------------------------------------------- two masses
def two_mass(fmu):
    system = read_system(TWO_MASS_SSD)
    for comp in system.components.values():
        comp.source_path = fmu
    return system


def exact_x2(times, system):
    p1 = {k: float(v) for k, v in system.components["mass1"].parameters.items()}
    p2 = {k: float(v) for k, v in system.components["mass2"].parameters.items()}
    kc = p1["kc"]
    m = np.diag([p1["m"], p2["m"]])
    k = np.array([[p1["k"] + kc, -kc], [-kc, p2["k"] + kc]])
    c = np.diag([p1["c"], p2["c"]])
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(m, k), -np.linalg.solve(m, c)]])
    z0 = np.array([p1["x0"], p2["x0"], p1["v0"], p2["v0"]])
    return np.array([(expm(a * t) @ z0)[1] for t in times])


OPTIONS = [
    {"algorithm": "gauss-seidel"},
    {"algorithm": "jacobi"},
    {"algorithm": "jacobi", "extrapolation": "linear", "iterations": 4, "tolerance": 1e-12},
]


@pytest.mark.parametrize("options", OPTIONS, ids=["gauss-seidel", "jacobi", "jacobi-iterated"])
def test_c_oscillator_is_a_drop_in_for_ours(c_fmu, fmu_builder, options):
    ours = fmu_builder("fmus/examples/Oscillator.py")
    times, c_data, sim = run(two_mass(c_fmu("OscillatorC")), ["mass2.x"], stop=2.0, **options)
    _, py_data, _ = run(two_mass(ours), ["mass2.x"], stop=2.0, **options)
    # F_out of mass1 depends on x_in now: the master steps mass2 first
    assert sim.order == ["mass2", "mass1"]
    diff = np.max(np.abs(c_data["mass2.x"] - py_data["mass2.x"]))
    print(options, f"C vs pythonfmu Oscillator: max |dx2| = {diff:.2e} m")
    assert diff < 1e-10  # RK4 against exact integration: the same co-simulation to 1e-9 of 0.1 m


def test_c_fmu_state_rolls_back_and_serialises(c_fmu):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    path = c_fmu("OscillatorC")
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(path)),
        modelIdentifier="OscillatorC",
        instanceName="m",
    )
    fmu.instantiate()
    fmu.setReal([vr["x0"], vr["k"]], [0.1, 10.0])
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.01)
    state = fmu.getFMUstate()
    blob = fmu.serializeFMUstate(state)
    fmu.doStep(0.01, 0.01)
    after_one = fmu.getReal([vr["x"], vr["v"]])
    for k in range(2, 12):
        fmu.doStep(0.01 * k, 0.01)
    assert fmu.getReal([vr["x"]]) != after_one[:1]
    fmu.setFMUstate(state)
    fmu.doStep(0.01, 0.01)
    assert fmu.getReal([vr["x"], vr["v"]]) == after_one  # bit for bit: a copy of the state
    fmu.setFMUstate(fmu.deSerializeFMUstate(blob))
    fmu.doStep(0.01, 0.01)
    assert fmu.getReal([vr["x"], vr["v"]]) == after_one
    # against the closed form of the free oscillator x'' = -10 x (k = 10 N/m, m = 1 kg)
    w = np.sqrt(10.0)
    np.testing.assert_allclose(
        after_one, [0.1 * np.cos(w * 0.02), -0.1 * w * np.sin(w * 0.02)], rtol=1e-10
    )
    fmu.freeFMUstate(state)
    fmu.terminate()
    fmu.freeInstance()


def test_master_iterates_with_rollback_of_c_fmus(c_fmu):
    system = two_mass(c_fmu("OscillatorC"))
    options = {"stop": 2.0, "step": 2e-3, "algorithm": "jacobi", "extrapolation": "linear"}
    times, plain, _ = run(system, ["mass2.x"], **options)
    _, iterated, _ = run(system, ["mass2.x"], iterations=10, tolerance=1e-12, **options)
    exact = exact_x2(times, system)
    e_plain = np.max(np.abs(plain["mass2.x"] - exact))
    e_iter = np.max(np.abs(iterated["mass2.x"] - exact))
    print(
        f"Jacobi + linear extrapolation, h = 2 ms: error {e_plain:.2e} m plain, "
        f"{e_iter:.2e} m iterated with rollback"
    )
    # A state that did not roll back would advance each FMU up to 11 times per step: far off.
    assert np.max(np.abs(iterated["mass2.x"] - plain["mass2.x"])) > 1e-7  # it did iterate
    assert e_iter < min(e_plain, 1e-6)  # the converged step is the better one here
