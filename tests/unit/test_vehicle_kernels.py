"""The compiled vehicle kernels equal their numpy definitions to round-off.

quarter_car_kernel.c, truck18_kernel.c and moving_load_kernel.c against quarter_car.py,
truck18_model.py and moving_load.py (the same models built with ``compiled=False``), step by
step through lift-off (the quarter car's bisection, the truck's pointwise patch lift-off) and
friction saturation (the Gim forces on their sliding branch, slip angles at their limit), and
the adapters' outputs (contact points, loads, body outputs) against the numpy path, with the
inputs carried over a step (first-order hold) and inactive. Tolerance: 1e-12 of the
quantity's scale (max |value| over the run).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fmus.vehicles.contact import VehicleInputs
from fmus.vehicles.moving_load import MovingLoadModel
from fmus.vehicles.quarter_car import QuarterCarModel, QuarterCarParams
from fmus.vehicles.quarter_car_kernel import pack_inputs
from fmus.vehicles.truck18_model import IYAW, WY, Truck18Model, Truck18Params
from fmus.vehicles.tyre import radial_patch_force
from orchestrator.ssp import read_ssv

PARAMS = Path(__file__).resolve().parents[2] / "ssp" / "params"
TOL = 1e-12


def truck_params(**changes) -> Truck18Params:
    values = read_ssv(PARAMS / "truck18.ssv")
    p = Truck18Params(**{k: (int(v) if k in ("seed", "n_patch") else float(v))
                         for k, v in values.items()})  # fmt: skip
    return replace(p, **changes)


def pair(make):
    """(compiled model, numpy model); the compiled one must have its kernel here."""
    fast, ref = make(True), make(False)
    assert fast.kernel is not None, f"no compiled kernel: {fast.kernel_reason}"
    assert ref.kernel is None
    return fast, ref


def bump(height: float, length: float, start: float):
    """A cosine bump of ``height`` m over ``length`` m from ``start`` m: (u, du/dx) at x."""

    def surface(x):
        s = np.asarray(x, dtype=float) - start
        on = (s >= 0) & (s <= length)
        arg = 2 * np.pi * s / length
        return (np.where(on, 0.5 * height * (1 - np.cos(arg)), 0.0),
                np.where(on, 0.5 * height * 2 * np.pi / length * np.sin(arg), 0.0))  # fmt: skip

    return surface


def carried(inputs: VehicleInputs, age: float, x_age: float) -> VehicleInputs:
    """``inputs`` as the kernels' outputs carry them on: the surface heights ``age`` s and the
    position ``x_age`` s along at the speed v (the adapter's numpy path)."""
    return VehicleInputs(
        inputs.x + inputs.v * x_age, inputs.v, inputs.y,
        inputs.road_r + inputs.v * inputs.road_drdx * age, inputs.road_drdx,
        inputs.deck_w + (inputs.deck_dwdt + inputs.v * inputs.deck_dwdx) * age,
        inputs.deck_dwdt, inputs.deck_dwdx, inputs.deck_v,
    )  # fmt: skip


# ------------------------------------------------------------------ quarter car
@pytest.mark.parametrize("params", [QuarterCarParams(ct=300.0),
                                    QuarterCarParams(ms=5750.0, mu=1.0, ks=1.595e6, cs=0.0,
                                                     kt=3e8, ct=3.5e4)])  # fmt: skip
def test_quarter_car_kernel_steps_as_numpy_through_lift_off(params):
    """The sedan thrown off a 8 cm bump at 15 m/s (wheel airborne for tens of ms, the mode
    located by bisection in the step where it changes), and the stiff-tyred Yang & Yau car
    on the same bump, with a deck moving under it."""
    fast, ref = pair(lambda c: QuarterCarModel(params, compiled=c))
    surface = bump(0.08, 1.0, 1.0)
    v, dt = 15.0, 1e-3
    inputs = VehicleInputs.flat(1, v=v)
    fast.activate(inputs)
    ref.activate(inputs)
    states, forces = [], []
    for k in range(1000):
        t = k * dt
        inputs.x = v * t
        inputs.road_r[:], inputs.road_drdx[:] = surface(inputs.x)
        inputs.deck_w[0], inputs.deck_dwdt[0] = 1e-3 * np.sin(9 * t), 9e-3 * np.cos(9 * t)
        forces.append([m.contact_forces(inputs)[0][0] for m in (fast, ref)])
        fast.step(dt, inputs)
        ref.step(dt, inputs)
        states.append([fast.state.copy(), ref.state.copy()])
    states, forces = np.array(states), np.array(forces)
    airborne = int(np.sum(forces[:, 1] == 0.0))
    if params.mu > 100:
        assert airborne > 20, "the bump should throw the sedan's wheel for > 20 ms"
    scale = np.abs(states[:, 1]).max(axis=0)
    error = (np.abs(states[:, 0] - states[:, 1]) / scale).max()
    print(f"quarter car (kt {params.kt:.0e}): {airborne} ms airborne, state error {error:.1e}")
    assert error < TOL


def test_quarter_car_kernel_outputs_equal_the_numpy_adapter_path():
    """qc_forces against the numpy path of VehicleSlave.update_outputs: the inputs carried
    over 0.7 ms (surface) and 0.4 ms (position), in contact, in the air and inactive."""
    p = QuarterCarParams(ct=300.0)
    fast, ref = pair(lambda c: QuarterCarModel(p, compiled=c))
    age, x_age = 7e-4, 4e-4
    inputs = VehicleInputs.flat(1, x=3.0, v=18.0, y=-1.5)
    inputs.road_r[0], inputs.road_drdx[0] = 0.02, 0.01
    inputs.deck_w[0], inputs.deck_dwdt[0], inputs.deck_dwdx[0] = -2e-3, -0.01, 1e-4
    held = carried(inputs, age, x_age)
    packed, out = pack_inputs(inputs, np.zeros(9)), np.zeros(9)
    call = fast.kernel.bind(packed, out)
    for state, active in (([1e-3, -2e-3, 0.05, -0.3], True),  # tyre compressed
                          ([0.0, 0.1, 0.0, 0.4], True),  # wheel above the road
                          ([1e-3, -2e-3, 0.05, -0.3], False)):  # fmt: skip
        for m in (fast, ref):
            m.state[:], m.active = state, active
        call.struct.age, call.struct.x_age, call.struct.active = age, x_age, active
        assert call.forces(call.ref) == 0
        fz = ref.contact_forces(held)[0][0]
        tyre = ref.tyre_compression(held) if active else ref.t0 / p.kt
        expected = [held.x, held.y, fz, 0.0, 0.0, ref.state[0], ref.body_acceleration(),
                    ref.suspension_deflection(), tyre]  # fmt: skip
        np.testing.assert_allclose(out, expected, rtol=TOL, atol=TOL * ref.t0 * 1e-6)
        if active and state[1] > 0:
            assert out[2] == 0.0  # lifted off
    packed[3] = np.nan
    assert call.forces(call.ref) == 0  # inactive: the surface is not looked at
    call.struct.active = True
    assert call.forces(call.ref) == 1  # a bad input is reported, not computed on


# ------------------------------------------------------------------ truck
def truck_run(params: Truck18Params, v: float, steps: int, deck_v_amplitude: float):
    """Both trucks over a 0.35 m bump under the left track, the deck swaying laterally."""
    fast, ref = pair(lambda c: Truck18Model(params, compiled=c))
    surface = bump(0.35, 1.5, 2.0)
    dt = 1e-3
    inputs = VehicleInputs.flat(4, v=v)
    left = fast.wheel_lateral > 0
    fast.activate(inputs)
    ref.activate(inputs)
    states, sliding, lifted = [], 0, 0
    for k in range(steps):
        t = k * dt
        inputs.x = v * t
        u, dudx = surface(inputs.x - fast.wheel_offsets)
        inputs.road_r[:], inputs.road_drdx[:] = np.where(left, u, 0), np.where(left, dudx, 0)
        inputs.deck_v[:] = deck_v_amplitude * np.sin(2 * np.pi * 4.0 * t)
        sliding += lateral_sliding(ref, inputs)
        ref.contact_forces(inputs)
        lifted += int(np.sum(ref.last_contact < 1.0))
        fast.step(dt, inputs)
        ref.step(dt, inputs)
        states.append([fast._state.copy(), ref._state.copy()])
    return np.array(states), sliding, lifted


def lateral_sliding(model: Truck18Model, inputs: VehicleInputs) -> int:
    """Wheels whose lateral Gim force is on its sliding branch (l_n clipped to 0) now."""
    u0, udot, slope, _, _, ybdot, inv_v = model._context(inputs)
    fz, _ = radial_patch_force(u0 - model.q[14:18], udot - model.qd[14:18], slope,
                               model.static_profile, model.xi, model.weight, model.cos_theta,
                               model.k_len, model.c_len)  # fmt: skip
    p = model.p
    alpha = np.clip(np.arctan((model.qd[WY] - ybdot) * inv_v) - model.q[IYAW], -p.alpha_max,
                    p.alpha_max)  # fmt: skip
    capacity = p.mu_y * fz
    return int(np.sum((model.c_alpha * np.abs(np.tan(alpha)) >= 3 * capacity) & (fz > 0)))


@pytest.mark.parametrize("v, mu, sway", [(15.0, 0.7, 1e-3), (2.0, 0.2, 0.05)])
def test_truck18_kernel_steps_as_numpy_through_lift_off_and_sliding(v, mu, sway):
    """15 m/s: the front-left wheel leaves the road on the bump (pointwise patch lift-off).
    2 m/s on a slippery deck swaying 5 cm at 4 Hz: the tyres slide sideways (Gim force at
    its friction limit, slip angles at their 10 degree limit), the bump lifts wheels too."""
    p = truck_params(mu_x=mu, mu_y=mu)
    steps = int(4.5 / v * 1000) + 200
    states, sliding, lifted = truck_run(p, v, steps, sway)
    scale = np.abs(states[:, 1, :44]).max(axis=0)
    error = (np.abs(states[:, 0, :44] - states[:, 1, :44]) / scale).max()
    print(f"truck at {v} m/s, mu {mu}: {lifted} wheel-steps with a patch partly off the road, "
          f"{sliding} sliding; state error {error:.1e}")  # fmt: skip
    assert error < TOL
    assert lifted > 10, "some patch should be partly off the road for > 10 ms"
    if mu < 0.5:
        assert sliding > 100, "the tyres should slide sideways for > 100 wheel-steps"


def test_truck18_kernel_keeps_its_propagators_while_the_speed_stays_on_its_grid_point():
    """``Truck18Kernel.use`` skips the model's rounding of v while ``grid_key`` says the
    octave (sub-steps) and the speed-grid point (propagators) are the same: speeds with one
    key must round to one sub-step count and one grid speed in the model, near the grid's
    boundaries too (there the key is None and the model decides)."""
    from fmus.vehicles.truck18_kernel import SPEED_GRID_RATIO, grid_key

    model = Truck18Model(truck_params())
    v_min = model.p.v_min
    rng = np.random.default_rng(2)
    edges = np.concatenate(
        [2.0 ** np.arange(-2, 6), v_min * SPEED_GRID_RATIO ** (np.arange(80) + 0.5)]
    )
    speeds = np.concatenate([rng.uniform(0.0, 45.0, 4000), edges, edges * (1 + 1e-12),
                             edges * (1 - 1e-12), [0.0, v_min]])  # fmt: skip
    seen: dict = {}
    for v in speeds.tolist():
        key = grid_key(1e-3, v, v_min)
        if key is None:
            continue
        rounded = (model.substeps(1e-3, v), Truck18Model._speed_grid(v, v_min, SPEED_GRID_RATIO))
        assert seen.setdefault(key, rounded) == rounded, (v, key)
    assert len(seen) > 50
    # and the kernel follows: along a speed ramp, the propagators are those of the model
    kernel = model.kernel
    for v in np.linspace(3.0, 30.0, 3000).tolist():
        kernel.use(1e-3, v)
        n = model.substeps(1e-3, v)
        a, phi0, *_ = model._propagators(1e-3 / n, v)
        assert kernel.prop.n == n and kernel.tables.phi0 is phi0
        assert kernel.prop.phi0 == kernel.tables.by_columns[0].ctypes.data


def test_the_c_grid_key_is_python_s_and_says_when_the_propagators_fit():
    """``t18_grid_key`` (the fleet kernel's check, in C) gives ``grid_key``'s octave end and
    grid index for every speed, near every rounding boundary too (where both give none), and
    ``t18_prop_fits`` says yes exactly when ``Truck18Kernel.use`` would only note v."""
    import ctypes

    from fmus.vehicles.truck18_kernel import LOG_GRID, SPEED_GRID_RATIO, grid_key

    model = Truck18Model(truck_params())
    kernel, v_min = model.kernel, model.p.v_min
    c_key = kernel.library.function(
        "t18_grid_key",
        [ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p],
        ctypes.c_int,
    )
    fits = kernel.library.function(
        "t18_prop_fits", [ctypes.c_void_p, *[ctypes.c_double] * 4], ctypes.c_int
    )
    edges = np.concatenate(
        [2.0 ** np.arange(-2, 6), v_min * SPEED_GRID_RATIO ** (np.arange(80) + 0.5)]
    )
    rng = np.random.default_rng(5)
    speeds = np.concatenate([rng.uniform(0.0, 45.0, 4000), edges, edges * (1 + 1e-12),
                             edges * (1 - 1e-12), edges * (1 + 3e-9), [0.0, v_min, np.nan,
                             np.inf]])  # fmt: skip
    v_low, index = ctypes.c_double(), ctypes.c_long()
    near = 0
    for v in speeds.tolist():
        key = grid_key(1e-3, v, v_min)
        found = c_key(v, v_min, LOG_GRID, ctypes.byref(v_low), ctypes.byref(index))
        near += key is None
        assert (found == 1) == (key is not None), v
        if key is not None:
            assert (v_low.value, index.value) == key[1:], v
    assert near >= len(edges)  # the boundaries were tried
    prop = ctypes.addressof(kernel.prop)
    assert not fits(prop, 1e-3, 20.0, v_min, LOG_GRID)  # no propagators yet
    for v in np.linspace(3.0, 30.0, 1500).tolist():
        expected = kernel.dt == 1e-3 and grid_key(1e-3, v, v_min) not in (None, kernel._key)
        before = (kernel._key, kernel.prop.phi0)
        kernel.use(1e-3, v)  # after it, the propagators are v's
        assert fits(prop, 1e-3, v, v_min, LOG_GRID) == (grid_key(1e-3, v, v_min) is not None)
        assert not fits(prop, 2e-3, v, v_min, LOG_GRID)  # another step
        if expected:  # v's key was another: use made others
            assert (kernel._key, kernel.prop.phi0) != before


def test_truck18_kernel_outputs_equal_the_numpy_adapter_path():
    """t18_forces against the numpy path (contact_points, contact_forces, accelerations,
    suspension extension, contact fractions), inputs carried over a step, and inactive."""
    p = truck_params()
    fast, ref = pair(lambda c: Truck18Model(p, compiled=c))
    rng = np.random.default_rng(3)
    age, x_age = 6e-4, 3e-4
    inputs = VehicleInputs.flat(4, x=12.0, v=21.0, y=-1.875)
    for name in ("road_r", "road_drdx", "deck_w", "deck_dwdt", "deck_dwdx", "deck_v"):
        getattr(inputs, name)[:] = rng.normal(0, 1e-3, 4)
    fast.activate(inputs)
    ref.activate(inputs)
    state = ref._state.copy()
    state[:36] += rng.normal(0, 1e-3, 36)
    state[14] += ref.static_profile[0].mean()  # front-left wheel up: patch ends off the road
    state[40:44] = rng.normal(0, 0.01, 4)  # a deck lateral velocity estimate
    held = carried(inputs, age, x_age)
    packed, out = pack_inputs(inputs, np.zeros(27)), np.zeros(38)
    call = fast.kernel.bind(packed, out)
    for active in (True, False):
        for m in (fast, ref):
            m._state[:], m.active = state, active
        call.struct.age, call.struct.x_age, call.struct.active = age, x_age, active
        assert call.forces(call.ref) == 0
        xs, ys = ref.contact_points(held)
        fz, fy, fx = ref.contact_forces(held)
        acc, q = ref.last_acceleration, ref.q
        expected = np.concatenate([
            xs, ys, fz, fy, fx, [q[2], q[1], q[3], q[4], q[5], acc[2], acc[1],
                                 ref.s_amplitude, ref.s_wavelength, ref.s_phase],
            ref.suspension_extension(), ref.last_contact,
        ])  # fmt: skip
        scale = np.array([20.0] * 8 + [1e5] * 12 + [0.1] * 5 + [10.0] * 2 + [10.0] * 3
                         + [0.1] * 4 + [1.0] * 4)  # fmt: skip
        np.testing.assert_array_less(np.abs(out - expected), TOL * scale)
        if active:
            assert 0.0 < out[34] < 1.0  # the lifted wheel's patch is partly in contact
    packed[5] = np.inf
    call.struct.active = True
    assert call.forces(call.ref) == 1


# ------------------------------------------------------------------ moving load
def test_moving_load_kernel_outputs_equal_the_numpy_model():
    """ml_forces against contact_points and contact_forces, active and not, x carried on."""
    fast, ref = pair(lambda c: MovingLoadModel([5e4, 1.2e5, 1.2e5], [0.0, 4.2, 5.5], compiled=c))
    x_age = 3e-4
    inputs = VehicleInputs.flat(3, x=100.0, v=10.0, y=-1.875)
    inputs.road_r[:] = 0.01
    held = VehicleInputs.flat(3, x=inputs.x + inputs.v * x_age, v=10.0, y=-1.875)
    packed = np.zeros(3 + 18)
    packed[:3], packed[3:6] = (inputs.x, inputs.v, inputs.y), inputs.road_r
    out = np.zeros(16)
    call = fast.kernel.bind(packed, out)
    for active in (True, False):
        ref.active = active
        call.struct.x_age, call.struct.active = x_age, active
        assert call.forces(call.ref) == 0
        xs, ys = ref.contact_points(held)
        fz, fy, fx = ref.contact_forces(held)
        expected = np.concatenate([xs, ys, fz, fy, fx, [fz.sum()]])
        np.testing.assert_allclose(out, expected, rtol=TOL, atol=0.0)
    packed[10] = np.nan
    assert call.step(call.ref) == 1 and call.forces(call.ref) == 0  # inactive: not looked at
    call.struct.active = True
    assert call.forces(call.ref) == 1


# ------------------------------------------------------------------ one unit, many vehicles
FLEET = """
#include "{dir}/quarter_car_kernel.c"
#include "{dir}/truck18_kernel.c"
#include "{dir}/moving_load_kernel.c"

/* n quarter cars of one parameter set and step, then n trucks likewise */
int fleet_step(int n, const qc_params *qp, const qc_maps *qm, qc_state *qs,
               const qc_inputs *qi, const t18_params *tp, const t18_prop *tq, t18_state *ts,
               const t18_inputs *ti, double age)
{{
    int bad = 0;
    for (int i = 0; i < n; i++) bad |= qc_step(qp, qm, qs + i, qi + i, age);
    for (int i = 0; i < n; i++) bad |= t18_step(tp, tq, ts + i, ti + i, age, 0.0);
    return bad;
}}
"""


def test_one_translation_unit_steps_several_vehicles_with_the_per_vehicle_functions(tmp_path):
    """The three kernels #included together (no clashing names, no shared state) step two
    quarter cars and two trucks in one C call, each as its own model steps alone."""
    import ctypes

    from fmus.common import kernel as compiled
    from fmus.vehicles.quarter_car_kernel import SOURCE

    source = tmp_path / "fleet.c"
    source.write_text(FLEET.format(dir=SOURCE.parent))
    compiled.compile_kernel(source, tmp_path / "fleet.so")
    fleet = ctypes.CDLL(str(tmp_path / "fleet.so")).fleet_step
    fleet.restype = ctypes.c_int
    fleet.argtypes = [ctypes.c_int] + [ctypes.c_void_p] * 8 + [ctypes.c_double]
    cars = [QuarterCarModel(QuarterCarParams(ct=300.0)) for _ in range(4)]
    trucks = [Truck18Model(truck_params()) for _ in range(4)]
    inputs_car, inputs_truck = np.zeros((2, 9)), np.zeros((2, 27))
    car_states, truck_states = np.zeros((2, 4)), np.zeros((2, 48))
    for k in range(2):
        car = VehicleInputs.flat(1, x=float(k), v=15.0 + k)
        car.road_r[0], car.road_drdx[0] = 0.01 * (k + 1), 0.02
        truck = VehicleInputs.flat(4, x=float(k), v=12.0)  # one speed: one propagator set
        truck.road_r[:], truck.deck_v[:] = [0.02 * (k + 1), 0, 0.01, 0], 1e-3
        for alone in (cars[k], cars[k + 2]):
            alone.activate(car)
        for alone in (trucks[k], trucks[k + 2]):
            alone.activate(truck)
        cars[k + 2].state[1] += 0.01 * (k + 1)  # different states: the wheel pushed up
        trucks[k + 2].q[14] += 0.02 * (k + 1)
        pack_inputs(car, inputs_car[k])
        pack_inputs(truck, inputs_truck[k])
        car_states[k], truck_states[k] = cars[k + 2].state, trucks[k + 2]._state
    qc, t18 = cars[0].kernel, trucks[0].kernel
    qc.use(1e-3)
    t18.use(1e-3, 12.0)
    for _ in range(50):
        bad = fleet(
            2,
            ctypes.byref(qc.params),
            ctypes.byref(qc.maps),
            car_states.ctypes.data,
            inputs_car.ctypes.data,
            ctypes.byref(t18.params),
            ctypes.byref(t18.prop),
            truck_states.ctypes.data,
            inputs_truck.ctypes.data,
            ctypes.c_double(0.0),
        )
        assert bad == 0
        for k in range(2):
            cars[k + 2].kernel.step_inputs(unpack(inputs_car[k], 1), 1e-3)
            trucks[k + 2].kernel.step_inputs(unpack(inputs_truck[k], 4), 1e-3)
    for k in range(2):
        np.testing.assert_array_equal(car_states[k], cars[k + 2].state)
        np.testing.assert_array_equal(truck_states[k], trucks[k + 2]._state)
    assert not np.array_equal(car_states[0], car_states[1])


def unpack(row: np.ndarray, n: int) -> VehicleInputs:
    """The VehicleInputs of a packed ``*_inputs`` row (the inverse of pack_inputs)."""
    rows = [row[3 + k * n : 3 + (k + 1) * n].copy() for k in range(6)]
    return VehicleInputs(float(row[0]), float(row[1]), float(row[2]), *rows)
