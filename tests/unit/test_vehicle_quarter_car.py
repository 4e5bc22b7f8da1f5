"""QuarterCar physics: eigenfrequencies, transfer function, lift-off, activation, benchmark.

Every reference here is independent of fmus/vehicles/quarter_car.py: the closed-form roots of
the 2-DOF characteristic polynomial, the analytic frequency response, a scipy solve_ivp of the
equations written out below, and the published Yang & Yau sprung-mass deflection through a
modal beam written in this file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from vehicle_state_checks import assert_step_repeats_after_set_state

from fmus.vehicles.contact import VehicleInputs
from fmus.vehicles.quarter_car import QuarterCarModel, QuarterCarParams
from orchestrator.ssp import read_ssv

PARAMS = Path(__file__).resolve().parents[2] / "ssp" / "params"
G = 9.81


def load(name: str) -> QuarterCarParams:
    return QuarterCarParams(**{k: float(v) for k, v in read_ssv(PARAMS / f"{name}.ssv").items()})


def closed_form_frequencies(p: QuarterCarParams) -> np.ndarray:
    """Roots of m_s m_u ω⁴ − (m_s(k_s+k_t) + m_u k_s) ω² + k_s k_t = 0, in Hz."""
    a, b, c = p.ms * p.mu, -(p.ms * (p.ks + p.kt) + p.mu * p.ks), p.ks * p.kt
    disc = np.sqrt(b * b - 4 * a * c)
    w2 = np.array([(-b - disc) / (2 * a), (-b + disc) / (2 * a)])
    return np.sqrt(w2) / (2 * np.pi)


# The paper's figures, printed to 3 significant digits (benchmarks.md).
PAPER = {"sedan": (2.14, 13.9), "light_truck": (1.50, 12.2)}


@pytest.mark.parametrize("name", ["sedan", "light_truck"])
def test_eigenfrequencies_match_closed_form_and_paper_rounding(name):
    p = load(name)
    model = QuarterCarModel(p)
    exact = closed_form_frequencies(p)
    np.testing.assert_allclose(model.natural_frequencies(), exact, rtol=1e-12)
    # Table 4 gives 2.1420/13.917 Hz (sedan) and 1.5021/12.180 Hz (light truck): equal to the
    # printed figures after rounding, but 1.2e-3 to 1.6e-3 away relatively for three of the
    # four, so the paper's figures are checked at their printed precision (half a unit of
    # the last digit), not to 1e-3.
    for f, printed in zip(exact, PAPER[name], strict=True):
        half_unit = 0.005 if printed < 10 else 0.05
        assert abs(f - printed) <= half_unit


def frequency_response(p: QuarterCarParams, f: float) -> tuple[complex, complex]:
    """Body displacement and tyre force per unit road amplitude, analytic, at f Hz."""
    w = 2 * np.pi * f
    m = np.diag([p.ms, p.mu])
    c = np.array([[p.cs, -p.cs], [-p.cs, p.cs + p.ct]])
    k = np.array([[p.ks, -p.ks], [-p.ks, p.ks + p.kt]])
    z = np.linalg.solve(-(w**2) * m + 1j * w * c + k, np.array([0.0, p.kt + 1j * w * p.ct]))
    return z[0], (p.kt + 1j * w * p.ct) * (1.0 - z[1])


def fit_phasor(t: np.ndarray, y: np.ndarray, f: float) -> complex:
    """Complex amplitude of the f-Hz component of y (least squares, mean removed)."""
    w = 2 * np.pi * f
    basis = np.c_[np.sin(w * t), np.cos(w * t), np.ones_like(t)]
    s, c, _ = np.linalg.lstsq(basis, y, rcond=None)[0]
    return complex(c, -s) * 1j  # y = Im(Z e^{iωt}) = s sin + c cos  ->  Z = s + i c


@pytest.mark.parametrize("name", ["sedan", "light_truck"])
def test_steady_state_sinusoidal_road_matches_transfer_function(name):
    """Road r(x) = A sin(2π n x) driven at speed v: through x, road_r and road_drdx, as the
    road FMU would supply them, so the convective term v·dr/dx is exercised too."""
    p = load(name)
    v, amp, dt = 20.0, 2e-3, 1e-3
    worst = 0.0
    for f in (0.5, 1.0, 2.0, 3.0, 5.0, 8.0, 12.0, 14.0, 17.0, 20.0):
        n = f / v  # cycle/m
        model = QuarterCarModel(p)
        inputs = VehicleInputs.flat(1, v=v)
        model.activate(inputs)
        settle = 10.0
        steps = int(round((settle + 4.0 / min(f, 1.0)) / dt))
        times, body, force = [], [], []
        for k in range(steps):
            t = k * dt
            x = v * t
            inputs.x = x
            inputs.road_r[0] = amp * np.sin(2 * np.pi * n * x)
            inputs.road_drdx[0] = amp * 2 * np.pi * n * np.cos(2 * np.pi * n * x)
            if t >= settle:
                times.append(t)
                body.append(model.state[0])
                force.append(model.contact_forces(inputs)[0][0] - model.t0)
            model.step(dt, inputs)
        t = np.array(times)
        zb, ft = fit_phasor(t, np.array(body), f), fit_phasor(t, np.array(force), f)
        hb, hf = frequency_response(p, f)
        err_b = abs(zb / amp - hb) / abs(hb)
        err_f = abs(ft / amp - hf) / abs(hf)
        worst = max(worst, err_b, err_f)
        assert err_b < 0.01, f"{name} {f} Hz body: complex error {err_b:.2e}"
        assert err_f < 0.01, f"{name} {f} Hz tyre force: complex error {err_f:.2e}"
    print(f"{name}: worst complex error over 0.5-20 Hz {worst:.2e}")


def reference_rhs(p: QuarterCarParams, surface):
    """The quarter car with lift-off written out for solve_ivp (state: z_s, z_u, ż_s, ż_u)."""
    t0 = (p.ms + p.mu) * G

    def rhs(t, y):
        zs, zu, vs, vu = y
        u, ud = surface(t)
        compression = t0 / p.kt + u - zu
        tyre = t0 + p.kt * (u - zu) + p.ct * (ud - vu)
        tyre = tyre if (compression > 0 and tyre > 0) else 0.0
        susp = p.ks * (zs - zu) + p.cs * (vs - vu)
        return [vs, vu, -susp / p.ms, (susp + tyre - t0) / p.mu]

    return rhs, t0


def test_lift_off_on_a_bump_matches_solve_ivp():
    """A 0.08 m, 1 m long cosine bump at 15 m/s throws the sedan's wheel off the road."""
    p = QuarterCarParams(ct=300.0)  # some tyre damping: the pointwise 'never tensile' clip
    v, height, length, x0 = 15.0, 0.08, 1.0, 1.0

    def surface(t):
        s = v * t - x0
        if 0.0 <= s <= length:
            return (
                0.5 * height * (1 - np.cos(2 * np.pi * s / length)),
                0.5 * height * 2 * np.pi / length * v * np.sin(2 * np.pi * s / length),
            )
        return 0.0, 0.0

    rhs, t0 = reference_rhs(p, surface)
    t_end, dt = 1.0, 1e-3
    t_eval = np.arange(0, int(round(t_end / dt)) + 1) * dt
    ref = solve_ivp(rhs, (0, t_end), [0, 0, 0, 0], t_eval=t_eval, max_step=2e-5,
                    rtol=1e-10, atol=1e-12)  # fmt: skip
    ref_force = []
    for t, y in zip(ref.t, ref.y.T, strict=True):
        u, ud = surface(t)
        f = t0 + p.kt * (u - y[1]) + p.ct * (ud - y[3])
        ref_force.append(f if (t0 / p.kt + u - y[1] > 0 and f > 0) else 0.0)
    model = QuarterCarModel(p)
    inputs = VehicleInputs.flat(1, v=v)
    model.activate(inputs)
    force = []
    for k in range(len(t_eval)):
        u, ud = surface(t_eval[k])
        inputs.road_r[0], inputs.road_drdx[0] = u, ud / v
        force.append(model.contact_forces(inputs)[0][0])
        model.step(dt, inputs)
    force, ref_force = np.array(force), np.array(ref_force)
    airborne = np.flatnonzero(ref_force == 0.0)
    assert airborne.size > 20, "the bump should throw the wheel for > 20 ms"
    assert np.all(force >= 0.0)
    assert np.sum(force == 0.0) >= airborne.size - 3
    err = np.abs(force - ref_force).max() / ref_force.max()
    assert err < 0.005, f"max force error {err:.2e} of the peak"
    print(f"lift-off: {airborne.size} ms airborne, force error {err:.2e} of peak")


def test_activation_on_slope_and_moving_deck_has_no_transient():
    p = load("sedan")
    model = QuarterCarModel(p)
    v, slope, deck_rate = 25.0, 0.02, -0.004
    inputs = VehicleInputs.flat(1, x=-5.0, v=v)
    inputs.road_r[0], inputs.road_drdx[0], inputs.deck_dwdt[0] = 0.3, slope, deck_rate
    model.activate(inputs)
    expected = (p.ms + p.mu) * G
    dt, forces = 1e-3, []
    for k in range(2000):
        t = k * dt
        inputs.x = -5.0 + v * t
        inputs.road_r[0] = 0.3 + slope * v * t
        inputs.deck_w[0] = deck_rate * t
        forces.append(model.contact_forces(inputs)[0][0])
        model.step(dt, inputs)
    assert np.abs(np.array(forces) - expected).max() < 1e-6 * expected


def test_inactive_vehicle_has_zero_loads_and_rests():
    model = QuarterCarModel(QuarterCarParams())
    inputs = VehicleInputs.flat(1, v=20.0)
    inputs.road_r[0] = 0.05
    model.step(1e-3, inputs)
    assert model.contact_forces(inputs)[0][0] == 0.0
    model.activate(inputs)
    model.step(1e-3, inputs)
    model.deactivate()
    assert model.contact_forces(inputs)[0][0] == 0.0
    assert np.all(model.state == 0.0)


@pytest.mark.parametrize(
    "field, value, text",
    [("ms", 0.0, "ms = 0.0 must be > 0"), ("kt", -1.0, "kt = -1.0 must be > 0"),
     ("ks", float("nan"), "ks = nan is not finite"), ("cs", -5.0, "cs = -5.0 must be >= 0")],
)  # fmt: skip
def test_bad_parameters_are_rejected_with_a_clear_message(field, value, text):
    with pytest.raises(ValueError, match=f"QuarterCar: parameter {text}"):
        QuarterCarModel(QuarterCarParams(**{field: value}))


def test_state_round_trip_reproduces_the_step():
    model = QuarterCarModel(QuarterCarParams())
    inputs = VehicleInputs.flat(1, v=20.0)
    model.activate(inputs)
    inputs.road_r[0] = 0.01
    assert_step_repeats_after_set_state(model, inputs, 1e-3, lambda m: m.state)


def test_yang_yau_sprung_mass_on_modal_beam_gives_published_deflection():
    """The Biggs / Yang & Yau sprung mass (ssp/params/yang_yau_sprung_mass.ssv) crossing a
    25 m simply supported beam at 100 km/h, coupled here at 1 ms to 10 exact-integrated modes:
    the published converged maximum mid-span deflection is 2.407 mm, the vehicle's maximum
    acceleration about 0.148 m/s². This checks that the stiff tyre standing in for the rigid
    contact is handled at the coupling step; the master's own system test is the lead's."""
    p = load("yang_yau_sprung_mass")
    model = QuarterCarModel(p)
    assert model.natural_frequencies()[0] == pytest.approx(
        np.sqrt(p.ks / p.ms) / (2 * np.pi), rel=3e-3
    )  # the 3e8 N/m tyre lowers the 2.65 Hz sprung-mass frequency by 0.27 %
    span, e_mod, inertia, mass = 25.0, 2.87e9, 2.9, 2303.0
    v, dt = 100 / 3.6, 1e-3
    j = np.arange(1, 11)
    w = (j * np.pi / span) ** 2 * np.sqrt(e_mod * inertia / mass)
    q, qd = np.zeros(10), np.zeros(10)
    cw, sw = np.cos(w * dt), np.sin(w * dt)
    inputs = VehicleInputs.flat(1, v=v)
    model.activate(inputs)
    w_max = acc_max = 0.0
    for k in range(int(round(span / v / dt)) + 1):
        x = v * k * dt
        phi = np.sin(j * np.pi * x / span)
        inputs.x = x
        inputs.deck_w[0], inputs.deck_dwdt[0] = phi @ q, phi @ qd
        inputs.deck_dwdx[0] = (j * np.pi / span * np.cos(j * np.pi * x / span)) @ q
        fz = model.contact_forces(inputs)[0][0]
        w_max = max(w_max, -np.sin(j * np.pi / 2) @ q)
        acc_max = max(acc_max, abs(model.body_acceleration()))
        static = -2.0 / (mass * span) * fz * phi / w**2  # modal force held over the step
        q, qd = (q - static) * cw + qd / w * sw + static, -(q - static) * w * sw + qd * cw
        model.step(dt, inputs)
    assert w_max == pytest.approx(2.407e-3, rel=0.002)
    assert acc_max == pytest.approx(0.148, rel=0.02)
    print(f"Yang & Yau: {w_max * 1e3:.4f} mm (2.407), {acc_max:.4f} m/s2 (about 0.148)")


def test_stiff_yang_yau_car_is_stable_over_a_20_s_crossing():
    """The 1 kg wheel on the 3e8 N/m tyre (wheel hop at 2.8 kHz, far above 1/dt) over 20 s of
    rough road, then 5 s of level road: the exact integration stays bounded and the response
    decays as the body's damping says (a growing numerical mode would fail both checks).

    Not an accuracy check on a rough road: with a near-rigid tyre the first-order hold of the
    surface between samples, off by about ½|u''|(v·dt)² ≈ 1e-6 m here, becomes a force error of
    k_t times that, ~1 kN (a Radau solve on the exact road shows 4 % of the dynamic load). The
    benchmark set is meant for the smooth deck of the sprung-mass test (docs/vehicles.md)."""
    benchmark = load("yang_yau_sprung_mass")
    # c_v = 0 in the benchmark: an undamped body would resonate without bound on a rough road,
    # which is physics, not the numerical stability checked here; give it 5 % of critical.
    zeta = 0.05
    p = QuarterCarParams(
        **{**benchmark.__dict__, "cs": 2 * zeta * np.sqrt(benchmark.ks * benchmark.ms)}
    )
    rng = np.random.default_rng(4)
    n = np.geomspace(0.05, 2.0, 30)
    amp = np.geomspace(3e-3, 1e-5, 30)
    phase = rng.uniform(0, 2 * np.pi, 30)
    x_flat = 500.0  # the road is rough up to here, then level at the height it reached

    def road(x):
        arg = 2 * np.pi * n * min(x, x_flat) + phase
        slope = (amp * 2 * np.pi * n) @ np.cos(arg) if x < x_flat else 0.0
        return amp @ np.sin(arg), slope

    model = QuarterCarModel(p)
    inputs = VehicleInputs.flat(1, v=25.0)
    inputs.road_r[0], inputs.road_drdx[0] = road(0.0)  # placed on the road where it starts
    model.activate(inputs)
    deviation = np.empty(25_000)
    for k in range(25_000):
        inputs.x = 25.0 * k * 1e-3
        inputs.road_r[0], inputs.road_drdx[0] = road(inputs.x)
        deviation[k] = abs(model.contact_forces(inputs)[0][0] - model.t0)
        model.step(1e-3, inputs)
    peak = deviation[:20_000].max()
    assert np.all(np.isfinite(model.state)) and peak < model.t0  # bounded, no lift-off
    # on the level road the body mode (2.64 Hz, ζ = 5 %) decays as e^(−ζ ω t)
    first, last = deviation[20_500:21_500].max(), deviation[24_000:].max()
    expected = np.exp(-zeta * 2 * np.pi * model.natural_frequencies()[0] * 3.5)
    assert last < 1.5 * expected * first
    print(f"stiff car: peak dynamic load {peak:.0f} N; decay over 3.5 s {last / first:.3f} "
          f"(e^-ζωt = {expected:.3f})")  # fmt: skip
