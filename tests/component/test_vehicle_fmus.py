"""The built vehicle FMUs (QuarterCar, Truck18, MovingLoad) run through fmpy.

Checks what only the real FMU can show: the interface of docs/conventions.md with units,
static equilibrium on activation (Fz = weight share, no transient), zero loads while inactive,
FMU state rollback, feed-through timing, and bad parameters refused with an FMI error log.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from orchestrator.errors import VbiError
from orchestrator.fmu import FmuDescription, FmuInstance
from orchestrator.ssp import read_ssv

G = 9.81
PARAMS = Path(__file__).resolve().parents[2] / "ssp" / "params"
SURFACE = ("road_r", "road_drdx", "deck_w", "deck_dwdt", "deck_dwdx", "deck_v")


@pytest.fixture(scope="module")
def fmus(fmu_builder):
    return {
        "QuarterCar": FmuDescription(fmu_builder("fmus/vehicles/QuarterCar.py")),
        "Truck18": FmuDescription(fmu_builder("fmus/vehicles/Truck18.py")),
        "MovingLoad": FmuDescription(
            fmu_builder("fmus/vehicles/MovingLoad.py", structure={"n_axles": 3})
        ),
    }


@pytest.fixture(scope="module")
def numpy_fmus(fmu_builder):
    """The same FMUs built to run their numpy physics (``"compiled": false``)."""
    return {
        "QuarterCar": FmuDescription(
            fmu_builder("fmus/vehicles/QuarterCar.py", structure={"compiled": False})
        ),
        "Truck18": FmuDescription(
            fmu_builder("fmus/vehicles/Truck18.py", structure={"compiled": False})
        ),
        "MovingLoad": FmuDescription(
            fmu_builder("fmus/vehicles/MovingLoad.py", structure={"n_axles": 3, "compiled": False})
        ),
    }


class Vehicle:
    """One initialised FMU instance with by-name helpers; ``with Vehicle(...) as veh`` frees
    the instance however the test ends."""

    def __init__(self, description, name="veh", **params):
        self.fmu = FmuInstance(name, description)
        self.fmu.setup(0.0, None)
        for key, value in params.items():
            self.fmu.set_start_value(key, value)
        self.fmu.exit_initialization()
        names = [v.name for v in description.model_description.modelVariables]
        self.n = sum(1 for n in names if n.endswith(".Fz"))
        self.t = 0.0

    def set(self, name, value):
        self.fmu.set_start_value(name, value)

    def get(self, name):
        return self.fmu.get_value(name)

    def wheels(self, field):
        return np.array([self.get(f"wheel[{i}].{field}") for i in range(1, self.n + 1)])

    def step(self, dt=1e-3):
        self.fmu.do_step(self.t, dt)
        self.t += dt

    def close(self):
        self.fmu.terminate_and_free()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def ssv(name):
    return {k: v for k, v in read_ssv(PARAMS / f"{name}.ssv").items()}


def test_interface_names_and_units(fmus):
    for key, n in (("QuarterCar", 1), ("Truck18", 4), ("MovingLoad", 3)):
        md = fmus[key].model_description
        var = {v.name: v for v in md.modelVariables}
        for name, unit, causality in (("x", "m", "input"), ("v", "m/s", "input"),
                                      ("y", "m", "input")):  # fmt: skip
            assert var[name].unit == unit and var[name].causality == causality
        assert var["active"].type == "Boolean" and var["active"].causality == "input"
        for i in range(1, n + 1):
            for field, unit in zip(SURFACE, ("m", "1", "m", "m/s", "1", "m"), strict=True):
                v = var[f"wheel[{i}].{field}"]
                assert v.causality == "input" and v.unit == unit, v.name
            for field in ("x", "y", "Fz", "Fy", "Fx"):
                v = var[f"wheel[{i}].{field}"]
                assert v.causality == "output" and v.unit == ("m" if field in "xy" else "N")
        assert f"wheel[{n + 1}].Fz" not in var


@pytest.mark.parametrize(
    "params_file, key",
    [("sedan", "QuarterCar"), ("light_truck", "QuarterCar"),
     ("yang_yau_sprung_mass", "QuarterCar"), ("truck18", "Truck18")],
)  # fmt: skip
def test_parameter_sets_name_parameters_of_the_fmu(fmus, params_file, key):
    var = {v.name: v for v in fmus[key].model_description.modelVariables}
    values = ssv(params_file)
    for name, value in values.items():
        assert var[name].causality == "parameter", name
        assert var[name].type == ("Integer" if isinstance(value, int) else "Real"), name
    if key == "Truck18":  # the shipped set is the FMU's default: all parameters, same values
        params = {n for n, v in var.items() if v.causality == "parameter"}
        assert set(values) == params
        for name, value in values.items():
            assert float(var[name].start) == pytest.approx(float(value), rel=1e-15), name


@pytest.mark.parametrize("params_file", ["sedan", "light_truck", "yang_yau_sprung_mass"])
def test_quarter_car_static_equilibrium_and_no_transient(fmus, params_file):
    p = ssv(params_file)
    with Vehicle(fmus["QuarterCar"], **p) as veh:
        assert veh.wheels("Fz")[0] == 0.0  # inactive
        veh.set("v", 20.0)
        veh.set("x", -30.0)
        veh.set("wheel[1].road_r", 0.01)
        veh.set("active", True)
        weight = (p["ms"] + p["mu"]) * G
        assert veh.wheels("Fz")[0] == pytest.approx(weight, rel=1e-12)
        worst = 0.0
        for _ in range(300):
            veh.set("x", -30.0 + 20.0 * veh.t)
            veh.step()
            worst = max(worst, abs(veh.wheels("Fz")[0] - weight))
        assert worst < 1e-9 * weight
        assert veh.get("body_az") == pytest.approx(0.0, abs=1e-9)
        veh.set("active", False)
        assert veh.wheels("Fz")[0] == 0.0
        veh.step()
        assert veh.wheels("Fz")[0] == 0.0


def test_truck18_static_loads_no_transient_and_inactive_zero(fmus):
    p = ssv("truck18")
    with Vehicle(fmus["Truck18"], **{**p, "A_s_min": 0.0, "A_s_max": 0.0}) as veh:
        assert np.all(veh.wheels("Fz") == 0.0)
        veh.set("v", 22.0)
        veh.set("y", -1.875)
        veh.set("active", True)
        weight = (p["m_t"] + p["m_axle_front"] + p["m_axle_rear"]) * G
        fz = veh.wheels("Fz")
        assert fz.sum() == pytest.approx(weight, rel=1e-12)
        front_body = fz[:2].sum() - p["m_axle_front"] * G
        rear_body = fz[2:].sum() - p["m_axle_rear"] * G
        assert front_body / rear_body == pytest.approx(p["l2"] / p["l1"], rel=1e-12)
        np.testing.assert_allclose(veh.wheels("y"), -1.875 + np.array([1.2, -1.2, 1.2, -1.2]))
        np.testing.assert_allclose(veh.wheels("x"), [0, 0, -4.85, -4.85], atol=1e-12)
        static = fz.copy()
        worst = 0.0
        for _ in range(300):
            veh.set("x", 22.0 * veh.t)
            veh.step()
            worst = max(worst, np.abs(veh.wheels("Fz") - static).max())
        assert worst < 1e-6 * static.max()
        veh.set("active", False)
        assert np.all(veh.wheels("Fz") == 0.0) and np.all(veh.wheels("Fy") == 0.0)


def test_activation_in_gauss_seidel_order_starts_on_the_final_surface(fmus):
    """A master reads wheel positions (activating the car) before it sets the road under
    them: the car must start in equilibrium on the road it is given, not on the stale one."""
    p = ssv("sedan")
    with Vehicle(fmus["QuarterCar"], **p) as veh:
        veh.set("v", 25.0)
        veh.set("x", 40.0)
        veh.set("active", True)
        assert veh.wheels("x")[0] == 40.0  # this read activates on road_r = 0
        veh.set("wheel[1].road_r", 0.05)  # the road FMU's answer at x = 40 m
        veh.set("wheel[1].road_drdx", 0.01)
        weight = (p["ms"] + p["mu"]) * G
        assert veh.wheels("Fz")[0] == pytest.approx(weight, rel=1e-12)
        worst = 0.0
        for _ in range(200):
            veh.step()
            x = 40.0 + 25.0 * veh.t
            veh.set("x", x)
            veh.set("wheel[1].road_r", 0.05 + 0.01 * (x - 40.0))
            worst = max(worst, abs(veh.wheels("Fz")[0] - weight))
        assert worst < 1e-9 * weight


@pytest.mark.parametrize("name", ["QuarterCar", "Truck18"])
def test_activation_during_the_run_starts_on_the_road_of_its_new_place(fmus, name):
    """Parked (inactive) on one surface, activated elsewhere: the road under the new wheels
    can only arrive a step later (the road FMU answers the positions the vehicle has just
    given), so the first step places the vehicle and integrates nothing, and the next one
    starts from equilibrium on the new road: no transient from the parked place's surface."""
    p = ssv("sedan" if name == "QuarterCar" else "truck18")
    if name == "Truck18":
        p = {**p, "A_s_min": 0.0, "A_s_max": 0.0}
    with Vehicle(fmus[name], **p) as veh:
        n = veh.wheels("Fz").size
        veh.set("v", 25.0)
        for k in range(1, n + 1):
            veh.set(f"wheel[{k}].road_r", 0.03)  # the surface where it is parked
        for _ in range(5):
            veh.step()
        static, t0 = None, veh.t
        for i in range(300):
            veh.set("x", 10.0 + 25.0 * (veh.t - t0))
            if i == 0:
                veh.set("active", True)  # activated on the parked place's road_r = 0.03
            if i == 1:
                for k in range(1, n + 1):
                    veh.set(f"wheel[{k}].road_r", -0.01)  # the road of its new place
            fz = veh.wheels("Fz")
            if i == 1:
                static = fz.copy()  # placed again, in equilibrium on the new road
            if i >= 1:
                assert np.abs(fz - static).max() < 1e-6 * static.max(), (i, fz, static)
            veh.step()


def test_moving_load_structure_and_loads(fmus):
    loads = {"axle[1].P": 5e4, "axle[2].P": 1.2e5, "axle[3].P": 1.2e5,
             "axle[2].offset": 4.2, "axle[3].offset": 5.5}  # fmt: skip
    with Vehicle(fmus["MovingLoad"], **loads) as veh:
        assert np.all(veh.wheels("Fz") == 0.0)
        veh.set("x", 100.0)
        veh.set("v", 10.0)
        veh.set("active", True)
        np.testing.assert_array_equal(veh.wheels("Fz"), [5e4, 1.2e5, 1.2e5])
        np.testing.assert_allclose(veh.wheels("x"), [100.0, 95.8, 94.5])
        veh.step(0.01)  # a set x belongs to the end of the step it is set for (GS)
        np.testing.assert_allclose(veh.wheels("x"), [100.0, 95.8, 94.5])
        veh.step(0.01)  # no new x for this step: the position is carried forward at v
        np.testing.assert_allclose(veh.wheels("x"), [100.1, 95.9, 94.6])
        assert veh.get("total_load") == pytest.approx(2.9e5)


def test_state_rollback_reproduces_a_step(fmus):
    with Vehicle(fmus["Truck18"]) as veh:
        veh.set("v", 20.0)
        veh.set("active", True)
        for _ in range(20):
            veh.set("x", 20.0 * veh.t)
            veh.set("wheel[1].road_r", 0.003 * np.sin(7 * veh.t))
            veh.step()
        state = veh.fmu.get_state()
        t = veh.t
        veh.step()
        first = veh.wheels("Fz")
        veh.fmu.set_state(state)
        veh.t = t
        veh.step()
        np.testing.assert_array_equal(veh.wheels("Fz"), first)
        veh.fmu.free_state(state)


@pytest.mark.parametrize("key", ["QuarterCar", "Truck18", "MovingLoad"])
def test_compiled_fmu_gives_the_outputs_of_the_numpy_fmu(fmus, numpy_fmus, key):
    """Every output of the FMU (its C kernel on the adapter's arrays) against the same FMU
    running its numpy physics, to 1e-12 of each output's scale: activation in Gauss-Seidel
    order, a bump that lifts wheels off, steps with and without new inputs (the first-order
    hold), a rolled-back step, deactivation and a new vehicle."""
    params = {"ct": 300.0} if key == "QuarterCar" else {}
    pair = [Vehicle(d[key], name=f"veh{i}", **params) for i, d in enumerate((fmus, numpy_fmus))]
    names = [v.name for v in fmus[key].model_description.modelVariables
             if v.causality == "output"]  # fmt: skip
    dt, v = 1e-3, 15.0
    half = 0.175 if key == "Truck18" else 0.04  # half the bump height, m
    rows = []

    def each(action, *args):
        for veh in pair:
            getattr(veh, action)(*args)

    def surface(t):
        x = v * t
        for i in range(1, pair[0].n + 1):
            s = x - (0.0 if key == "QuarterCar" or i < 3 else 4.85) - 1.0
            on = 0.0 <= s <= 1.0 and (key != "Truck18" or i % 2 == 1)
            each("set", f"wheel[{i}].road_r", half * (1 - np.cos(2 * np.pi * s)) if on else 0.0)
            each("set", f"wheel[{i}].road_drdx", half * 2 * np.pi * np.sin(2 * np.pi * s) * on)
            each("set", f"wheel[{i}].deck_w", -1e-3 * np.sin(7 * t))
            each("set", f"wheel[{i}].deck_dwdt", -7e-3 * np.cos(7 * t))
            each("set", f"wheel[{i}].deck_v", 1e-3 * np.sin(5 * t))
        each("set", "x", x + v * dt)

    def record():
        rows.append([[veh.get(n) for n in names] for veh in pair])

    try:
        messages = [m for veh in pair for _, m in veh.fmu.messages]
        assert any("numpy step runs" in m for _, m in pair[1].fmu.messages), messages
        assert not any("numpy step runs" in m for _, m in pair[0].fmu.messages), messages
        each("set", "v", v)
        each("set", "y", -1.875)
        each("set", "active", True)
        record()  # activates on the surface before the road is set (Gauss-Seidel order)
        for k in range(250):
            t = k * dt
            if k % 5 != 4:  # every fifth step runs on the held inputs
                surface(t)
            if k == 150:  # a repeated step: rolled back, given the step's end values
                states = [veh.fmu.get_state() for veh in pair]
                each("step", dt)
                for veh, state in zip(pair, states, strict=True):
                    veh.fmu.set_state(state)
                    veh.t = t
                    veh.fmu.free_state(state)
                surface(t + dt)
            each("step", dt)
            record()
        each("set", "active", False)
        record()
        each("step", dt)
        each("set", "active", True)
        record()
        each("step", dt)
        record()
    finally:
        each("close")
    rows = np.array(rows)  # (samples, fast / numpy, outputs)
    scale = np.maximum(np.abs(rows[:, 1]).max(axis=0), 1e-6)
    error = np.abs(rows[:, 0] - rows[:, 1]) / scale
    worst = int(np.argmax(error.max(axis=0)))
    print(f"{key}: worst relative difference {error.max():.1e} ({names[worst]})")
    assert error.max() < 1e-12, names[worst]
    if key == "QuarterCar":
        assert np.any(rows[1:-3, 1, names.index("wheel[1].Fz")] == 0.0), "no lift-off"
    if key == "Truck18":  # a patch partly off the road on the bump, and after it
        assert rows[1:-3, 1, names.index("wheel[1].contact")].min() < 0.9, "no lift-off"


@pytest.mark.parametrize("key", ["QuarterCar", "Truck18"])
def test_inputs_set_after_a_rollback_belong_to_the_end_of_the_step(fmus, key):
    """An iterating master rolls a step back and sets the previous pass's values at t+h: on a
    deck sinking at a constant rate the repeated step must reproduce the plain step, where
    the values at t were set (the first-order hold is exact for a surface linear in time)."""
    veh = Vehicle(fmus[key], **({"A_s_min": 0.0, "A_s_max": 0.0} if key == "Truck18" else {}))
    rate, dt = -0.02, 1e-3  # m/s

    def set_surface(t, x):
        veh.set("x", x)  # the traffic's position at the step's end, in either pass
        for i in range(1, veh.n + 1):
            veh.set(f"wheel[{i}].deck_w", rate * t)
            veh.set(f"wheel[{i}].deck_dwdt", rate)

    with veh:
        veh.set("v", 20.0)
        veh.set("active", True)
        for _ in range(30):
            set_surface(veh.t, 20.0 * (veh.t + dt))
            veh.step(dt)
        state, t = veh.fmu.get_state(), veh.t
        x_end = 20.0 * (t + dt)
        set_surface(t, x_end)
        veh.step(dt)
        plain = np.concatenate([veh.wheels("Fz"), veh.wheels("x")])
        veh.fmu.set_state(state)
        veh.t = t
        set_surface(t + dt, x_end)  # what an iteration gives: the values at the step's end
        veh.step(dt)
        repeated = np.concatenate([veh.wheels("Fz"), veh.wheels("x")])
        np.testing.assert_allclose(repeated, plain, rtol=1e-11)
        set_surface(t + dt, x_end)  # and a set after the step is at the FMU's time again
        np.testing.assert_allclose(veh.wheels("Fz"), plain[: veh.n], rtol=1e-11)
        veh.fmu.free_state(state)


@pytest.mark.parametrize(
    "key, params, text",
    [("QuarterCar", {"ms": 0.0}, "parameter ms = 0.0 must be > 0"),
     ("QuarterCar", {"kt": float("nan")}, "parameter kt = nan is not finite"),
     ("Truck18", {"patch_length": -0.1}, "parameter patch_length = -0.1 must be > 0"),
     ("Truck18", {"k_sz_rear": 0.0}, "parameter k_sz_rear = 0.0 must be > 0"),
     ("MovingLoad", {"axle[2].P": -1.0}, r"parameter axle\[2\].P = -1.0 must be > 0")],
)  # fmt: skip
def test_bad_parameters_fail_initialisation_with_a_log_message(fmus, key, params, text):
    fmu = FmuInstance("bad", fmus[key])
    try:
        fmu.setup(0.0, None)
        for name, value in params.items():
            fmu.set_start_value(name, value)
        with pytest.raises(VbiError, match=text):
            fmu.exit_initialization()
        assert any(s == "ERROR" and key in m for s, m in fmu.messages)
    finally:
        fmu.terminate_and_free()


def test_nan_input_fails_the_step_with_a_clear_message(fmus):
    with Vehicle(fmus["QuarterCar"]) as veh:
        veh.set("v", 10.0)
        veh.set("active", True)
        veh.set("wheel[1].road_r", float("nan"))
        with pytest.raises(VbiError, match=r"input wheel\[1\].road_r = nan is not finite"):
            veh.step()
