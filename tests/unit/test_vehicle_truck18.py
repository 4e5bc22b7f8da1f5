"""Truck18 physics against references written here, independently of truck18_model.py.

The reference truck below is built from energies: kinetic energy of the body and of two rigid
axles, potential energy of the springs with the attachment points moved by an explicit
small-rotation cross product; M and K are their Hessians (finite differences, exact for
quadratics). The monolithic reference integrates those matrices with scipy solve_ivp on the
continuous road r(x(t)), calling only the tyre laws of tyre.py (checked against closed forms
in test_vehicle_tyre.py).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from vehicle_state_checks import assert_step_repeats_after_set_state

from fmus.vehicles.contact import VehicleInputs
from fmus.vehicles.truck18_model import Truck18Model, Truck18Params
from fmus.vehicles.tyre import (
    lateral_force,
    longitudinal_force,
    patch_geometry,
    radial_patch_force,
)
from orchestrator.ssp import read_ssv

SSV = Path(__file__).resolve().parents[2] / "ssp" / "params" / "truck18.ssv"


def ssv_params() -> Truck18Params:
    values = read_ssv(SSV)
    return Truck18Params(**{k: (int(v) if k in ("seed", "n_patch") else float(v))
                            for k, v in values.items()})  # fmt: skip


# ------------------------------------------------------------------ the reference truck
class Reference:
    """The same truck from energies (indices: x y z roll pitch yaw, x_a1..4, y_a1..4, z_a1..4)."""

    def __init__(self, p: Truck18Params):
        self.p = p
        self.a = np.array([p.l1, p.l1, -p.l2, -p.l2])
        self.b = np.array([p.s1 / 2, -p.s1 / 2, p.s2 / 2, -p.s2 / 2])
        front, rear = slice(0, 2), slice(2, 4)
        self.k = {}
        self.c = {}
        for d in ("z", "y", "x"):
            kk, cc = np.zeros(4), np.zeros(4)
            kk[front], kk[rear] = getattr(p, f"k_s{d}_front"), getattr(p, f"k_s{d}_rear")
            cc[front], cc[rear] = getattr(p, f"c_s{d}_front"), getattr(p, f"c_s{d}_rear")
            self.k[d], self.c[d] = kk, cc
        self.M = hessian(self.kinetic, 18)
        self.K_susp = hessian(lambda q: self.potential(q, self.k), 18)
        self.C_susp = hessian(lambda q: self.potential(q, self.c), 18)  # Rayleigh function
        self.K = self.K_susp.copy()
        self.K[range(14, 18), range(14, 18)] += p.k_tz
        self.K[range(10, 14), range(10, 14)] += p.k_ty
        wheelbase = p.l1 + p.l2
        m_w = np.array([p.m_axle_front] * 2 + [p.m_axle_rear] * 2) / 2
        lever = np.array([p.l2, p.l2, p.l1, p.l1]) / wheelbase
        self.static_load = p.g * (p.m_t * lever / 2 + m_w)

    def kinetic(self, qd):
        p = self.p
        body = p.m_t * (qd[0] ** 2 + qd[1] ** 2 + qd[2] ** 2)
        body += p.I_roll * qd[3] ** 2 + p.I_pitch * qd[4] ** 2 + p.I_yaw * qd[5] ** 2
        m_w = np.array([p.m_axle_front] * 2 + [p.m_axle_rear] * 2) / 2
        wheels = np.sum(m_w * (qd[6:10] ** 2 + qd[10:14] ** 2))
        axles = 0.0
        for (i, j), m, inertia, s in (
            ((14, 15), p.m_axle_front, p.I_axle_front, p.s1),
            ((16, 17), p.m_axle_rear, p.I_axle_rear, p.s2),
        ):
            axles += m * ((qd[i] + qd[j]) / 2) ** 2 + inertia * ((qd[i] - qd[j]) / s) ** 2
        return 0.5 * (body + wheels + axles)

    def potential(self, q, coef):
        rotation = q[3:6]
        energy = 0.0
        for i in range(4):
            point = np.array([self.a[i], self.b[i], -self.p.h1])
            moved = q[0:3] + np.cross(rotation, point)
            vertical = moved[2] - q[14 + i]
            lateral = moved[1] - q[10 + i]
            longitudinal = moved[0] - q[6 + i]
            energy += coef["z"][i] * vertical**2 + coef["y"][i] * lateral**2
            energy += coef["x"][i] * longitudinal**2
        return 0.5 * energy


def hessian(f, n, h=1e-3):
    out = np.zeros((n, n))
    e = np.eye(n) * h
    for i in range(n):
        for j in range(n):
            out[i, j] = (f(e[i] + e[j]) - f(e[i] - e[j]) - f(e[j] - e[i]) + f(-e[i] - e[j])) / (
                4 * h * h
            )
    return out


# ------------------------------------------------------------------ statics
def test_static_wheel_loads_sum_to_weight_and_follow_the_lever_arms():
    p = ssv_params()
    model = Truck18Model(p)
    weight = (p.m_t + p.m_axle_front + p.m_axle_rear) * p.g
    inputs = VehicleInputs.flat(4, x=10.0, v=20.0)
    model.activate(inputs)
    fz, fy, fx = model.contact_forces(inputs)
    assert fz.sum() == pytest.approx(weight, rel=1e-12)
    body_front = (fz[0] + fz[1]) - p.m_axle_front * p.g
    body_rear = (fz[2] + fz[3]) - p.m_axle_rear * p.g
    assert body_front / body_rear == pytest.approx(p.l2 / p.l1, rel=1e-12)  # lever arms
    assert fz[0] == pytest.approx(fz[1], rel=1e-12) and fz[2] == pytest.approx(fz[3], rel=1e-12)
    print("static wheel loads, N:", np.round(fz, 1))


def test_flat_road_without_s_path_stays_in_static_equilibrium():
    p = replace(ssv_params(), A_s_min=0.0, A_s_max=0.0)
    model = Truck18Model(p)
    inputs = VehicleInputs.flat(4, x=0.0, v=25.0)
    model.activate(inputs)
    static = model.contact_forces(inputs)[0].copy()
    worst = 0.0
    for k in range(1000):
        inputs.x = 25.0 * k * 1e-3
        model.step(1e-3, inputs)
        worst = max(worst, np.abs(model.contact_forces(inputs)[0] - static).max())
    assert worst < 1e-6 * static.max()


def test_activation_on_a_slope_starts_without_transient():
    p = replace(ssv_params(), A_s_min=0.0, A_s_max=0.0)
    model = Truck18Model(p)
    v, slope = 20.0, 0.03
    inputs = VehicleInputs.flat(4, x=0.0, v=v)
    offsets = model.wheel_offsets
    inputs.road_r[:] = slope * (0.0 - offsets)
    inputs.road_drdx[:] = slope
    model.activate(inputs)
    static = model.static_load
    worst = 0.0
    for k in range(500):
        x = v * k * 1e-3
        inputs.x = x
        inputs.road_r[:] = slope * (x - offsets)
        worst = max(worst, np.abs(model.contact_forces(inputs)[0] - static).max())
        model.step(1e-3, inputs)
    # on a constant grade the static loads do not change in this linearised model
    assert worst < 1e-5 * static.max()


# ------------------------------------------------------------------ linearisation
def test_matrices_and_eigenfrequencies_match_the_energy_reference():
    p = ssv_params()
    model = Truck18Model(p)
    ref = Reference(p)
    np.testing.assert_allclose(model.mass, ref.M, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(model.k_susp, ref.K_susp, rtol=1e-9, atol=1e-3)
    np.testing.assert_allclose(model.c_susp, ref.C_susp, rtol=1e-9, atol=1e-5)
    lam = np.sort(np.linalg.eigvals(np.linalg.solve(ref.M, ref.K)).real)
    f_ref = np.sqrt(np.clip(lam, 0, None)) / (2 * np.pi)
    np.testing.assert_allclose(model.natural_frequencies(), f_ref, rtol=1e-8, atol=1e-6)
    print("natural frequencies, Hz:", np.round(f_ref, 3))


def test_nonlinear_forces_linearise_to_the_declared_matrices():
    """Finite-difference Jacobian of the model's accelerations at static equilibrium equals
    −M⁻¹K and −M⁻¹C of ``linear_matrices`` (tyre, slip and camber terms included)."""
    p = replace(ssv_params(), A_s_min=0.0, A_s_max=0.0)
    model = Truck18Model(p)
    v = 20.0
    inputs = VehicleInputs.flat(4, x=0.0, v=v)
    model.activate(inputs)
    m, c, k = model.linear_matrices(v)
    minv = np.linalg.inv(m)
    h = 1e-7
    zero = np.zeros(18)
    jac_q, jac_qd = np.zeros((18, 18)), np.zeros((18, 18))
    for i in range(18):
        e = np.zeros(18)
        e[i] = h
        jac_q[:, i] = (model.accelerations(e, zero, inputs) -
                       model.accelerations(-e, zero, inputs)) / (2 * h)  # fmt: skip
        jac_qd[:, i] = (model.accelerations(zero, e, inputs) -
                        model.accelerations(zero, -e, inputs)) / (2 * h)  # fmt: skip
    scale_k, scale_c = np.abs(minv @ k).max(), np.abs(minv @ c).max()
    assert np.abs(jac_q + minv @ k).max() < 1e-5 * scale_k
    assert np.abs(jac_qd + minv @ c).max() < 1e-5 * scale_c


@pytest.mark.parametrize("method", ["etd2", "rk4"])
def test_free_vibration_frequency_matches_eigen_analysis(method):
    """Bounce the body, integrate with the model's own stepper, read the frequency."""
    p = replace(ssv_params(), A_s_min=0.0, A_s_max=0.0)
    model = Truck18Model(p)
    ref = Reference(p)
    lam, vec = np.linalg.eig(np.linalg.solve(ref.M, ref.K))
    order = np.argsort(lam.real)
    lam, vec = lam.real[order], vec.real[:, order]
    # the lowest mode with body bounce dominant
    mode = next(i for i in range(18) if lam[i] > 1 and abs(vec[2, i]) == np.abs(vec[:6, i]).max())
    f_mode = np.sqrt(lam[mode]) / (2 * np.pi)
    undamped = replace(p, c_sz_front=0, c_sz_rear=0, c_sy_front=0, c_sy_rear=0, c_sx_front=0,
                       c_sx_rear=0, c_tz=0, c_ty=0, A_s_min=0.0, A_s_max=0.0,
                       C_alpha_front=0, C_alpha_rear=0, C_gamma_front=0, C_gamma_rear=0,
                       C_s_front=0, C_s_rear=0)  # fmt: skip
    model = Truck18Model(undamped, method=method)
    inputs = VehicleInputs.flat(4, v=20.0)
    model.activate(inputs)
    model.q = 1e-3 * vec[:, mode] / np.abs(vec[:, mode]).max()
    dt, n = 1e-3, 6000
    z = np.empty(n)
    for k in range(n):
        z[k] = model.q[2]
        model.step(dt, inputs)
    crossings = np.flatnonzero(np.diff(np.sign(z)) > 0)
    period = (crossings[-1] - crossings[0]) * dt / (len(crossings) - 1)
    assert 1 / period == pytest.approx(f_mode, rel=2e-3)


# ------------------------------------------------------------------ monolithic reference
def road_profile(seed: int, n_terms: int = 40):
    """Two tracks of a rough road (left, right): sums of cosines, class-B-like amplitudes."""
    rng = np.random.default_rng(seed)
    n = np.geomspace(0.05, 2.0, n_terms)  # cycle/m
    dn = np.gradient(n)
    amp = np.sqrt(2 * 64e-6 * (n / 0.1) ** -2 * dn)  # ISO 8608 class B, Gd(n0) 64e-6 m³
    phases = rng.uniform(0, 2 * np.pi, (2, n_terms))

    def r(x, track):
        arg = 2 * np.pi * np.multiply.outer(x, n) + phases[track]
        return (amp * np.cos(arg)).sum(-1), (-amp * 2 * np.pi * n * np.sin(arg)).sum(-1)

    return r


def reference_rhs(p: Truck18Params, model: Truck18Model, surface, v: float, x0: float):
    """solve_ivp right-hand side of the energy-reference truck on the continuous surface."""
    ref = Reference(p)
    minv = np.linalg.inv(ref.M)
    xi, weight, drop, cos_theta = patch_geometry(p.tyre_radius, p.patch_length, p.n_patch)
    profile = (ref.static_load / p.k_tz + drop.mean())[:, None] - drop[None, :]
    k_len = np.full(4, p.k_tz / p.patch_length)
    c_len = np.full(4, p.c_tz / p.patch_length)
    offsets = np.array([0, 0, p.l1 + p.l2, p.l1 + p.l2])
    track = np.array([p.s1, p.s1, p.s2, p.s2])
    c_alpha = np.array([p.C_alpha_front] * 2 + [p.C_alpha_rear] * 2)
    c_gamma = np.array([p.C_gamma_front] * 2 + [p.C_gamma_rear] * 2)
    c_slip = np.array([p.C_s_front] * 2 + [p.C_s_rear] * 2)
    b = np.array([p.s1, -p.s1, p.s2, -p.s2]) / 2

    def forces(t, q, qd):
        xw = x0 + v * t - offsets
        u, dudx = surface(xw, b)
        udot = v * dudx
        fz, contact = radial_patch_force(u - q[14:18], udot - qd[14:18], dudx, profile, xi,
                                         weight, cos_theta, k_len, c_len)  # fmt: skip
        arg = 2 * np.pi * xw / model.s_wavelength + model.s_phase
        yp = model.s_amplitude * np.sin(arg)
        ypd = model.s_amplitude * 2 * np.pi / model.s_wavelength * v * np.cos(arg)
        fy = -contact * (p.k_ty * (q[10:14] - yp) + p.c_ty * (qd[10:14] - ypd))
        alpha = np.arctan(qd[10:14] / max(v, p.v_min)) - q[5]
        rel = q[14:18] - u
        camber = np.repeat([(rel[0] - rel[1]) / p.s1, (rel[2] - rel[3]) / p.s2], 2)
        fy = fy + lateral_force(alpha, camber, fz, c_alpha, c_gamma, p.mu_y, p.alpha_max,
                                p.gamma_max)  # fmt: skip
        fx = longitudinal_force(qd[6:10] / max(v, p.v_min), fz, c_slip, p.mu_x)
        return fz, fy, fx

    def rhs(t, y):
        q, qd = y[:18], y[18:]
        fz, fy, fx = forces(t, q, qd)
        f = -ref.K_susp @ q - ref.C_susp @ qd
        f[14:18] += fz - ref.static_load
        f[10:14] += fy
        f[6:10] += fx
        return np.concatenate([qd, minv @ f])

    del track
    return rhs, forces


def run_model(model: Truck18Model, surface, v: float, x0: float, t_end: float, dt: float):
    inputs = VehicleInputs.flat(4, x=x0, v=v)
    b = model.wheel_lateral

    def set_inputs(t):
        inputs.x = x0 + v * t
        u, dudx = surface(inputs.x - model.wheel_offsets, b)
        inputs.road_r[:], inputs.road_drdx[:] = u, dudx

    set_inputs(0.0)
    model.activate(inputs)
    start = np.concatenate([model.q, model.qd])
    n = int(round(t_end / dt))
    out = np.empty((n + 1, 3, 4))
    for k in range(n + 1):
        set_inputs(k * dt)
        out[k] = model.contact_forces(inputs)
        if k < n:
            model.step(dt, inputs)
    return out, start


def compare_with_solve_ivp(p, surface, v, x0, t_end, dt=1e-3, method="etd2"):
    model = Truck18Model(p, method=method)
    fmu_like, y0 = run_model(model, surface, v, x0, t_end, dt)
    rhs, forces = reference_rhs(p, model, surface, v, x0)
    t_eval = np.arange(len(fmu_like)) * dt
    sol = solve_ivp(rhs, (0, t_end), y0, method="DOP853", t_eval=t_eval, rtol=1e-10,
                    atol=1e-12, max_step=2e-3)  # fmt: skip
    assert sol.success
    ref = np.array([forces(t, y[:18], y[18:]) for t, y in zip(sol.t, sol.y.T, strict=True)])
    ref[:, 1:] *= -1  # forces on the deck
    return fmu_like, ref


@pytest.mark.parametrize("method", ["etd2", "rk4"])
def test_rough_road_response_matches_monolithic_solve_ivp(method):
    p = ssv_params()
    road = road_profile(seed=7)

    def surface(xw, b):
        left = b > 0
        u, dudx = np.empty(4), np.empty(4)
        for track, sel in ((0, left), (1, ~left)):
            u[sel], dudx[sel] = road(xw[sel], track)
        return u, dudx

    fmu_like, ref = compare_with_solve_ivp(p, surface, v=20.0, x0=0.0, t_end=3.0, method=method)
    peak = np.abs(ref[:, 0]).max()
    err_z = np.abs(fmu_like[:, 0] - ref[:, 0]).max() / peak
    dyn = np.abs(ref[:, 0] - ref[0, 0]).max() / peak
    err_y = np.abs(fmu_like[:, 1] - ref[:, 1]).max() / np.abs(ref[:, 1]).max()
    assert dyn > 0.05, "the road should load the wheels dynamically by > 5 %"
    assert err_z < 0.005, f"wheel force error {err_z:.2e} of peak"
    assert err_y < 0.02, f"lateral force error {err_y:.2e} of peak"
    print(f"rough road ({method}): Fz error {err_z:.2e} of peak (dynamic part {dyn:.1%}), "
          f"Fy error {err_y:.2e} of peak Fy")  # fmt: skip


@pytest.mark.parametrize("method", ["etd2", "rk4"])
def test_lift_off_on_a_large_bump_is_handled(method):
    """A 0.35 m, 1.5 m long cosine bump under the left track at 15 m/s lifts wheels off."""
    p = ssv_params()
    height, length, start = 0.35, 1.5, 2.0

    def surface(xw, b):
        s = xw - start
        on = (s >= 0) & (s <= length) & (b > 0)
        u = np.where(on, 0.5 * height * (1 - np.cos(2 * np.pi * s / length)), 0.0)
        dudx = np.where(on, 0.5 * height * 2 * np.pi / length * np.sin(2 * np.pi * s / length),
                        0.0)  # fmt: skip
        return u, dudx

    fmu_like, ref = compare_with_solve_ivp(p, surface, v=15.0, x0=0.0, t_end=1.5, method=method)
    fz, fz_ref = fmu_like[:, 0], ref[:, 0]
    assert np.all(fz >= 0.0) and np.all(np.isfinite(fmu_like))
    lifted = (fz_ref[:, 0] == 0.0).sum()
    assert lifted >= 10, "the front-left wheel should leave the road for >= 10 ms"
    assert (fz[:, 0] == 0.0).sum() >= lifted - 3
    err = np.abs(fz - fz_ref).max() / fz_ref.max()
    assert err < 0.01, f"wheel force error {err:.2e} of peak through lift-off"
    print(f"bump ({method}): front-left airborne {lifted} ms, Fz error {err:.2e} of peak")


def test_stable_over_a_20_s_crossing_and_decays_on_flat_road():
    """20 s on a class-B road at 25 m/s (500 m), then 5 s of flat road: the response stays
    bounded and decays (no drift, no growing mode; the body modes are lightly damped)."""
    p = ssv_params()
    road = road_profile(seed=3)
    model = Truck18Model(replace(p, A_s_min=0.0, A_s_max=0.0))
    v, dt = 25.0, 1e-3
    inputs = VehicleInputs.flat(4, v=v)
    model.activate(inputs)
    left = model.wheel_lateral > 0
    deviation = np.empty(25_000)
    for k in range(25_000):
        inputs.x = v * k * dt
        xw = inputs.x - model.wheel_offsets
        if k < 20_000:
            for track, sel in ((0, left), (1, ~left)):
                inputs.road_r[sel], inputs.road_drdx[sel] = road(xw[sel], track)
        else:
            inputs.road_r[:], inputs.road_drdx[:] = 0.0, 0.0
        deviation[k] = np.abs(model.contact_forces(inputs)[0] - model.static_load).max()
        model.step(dt, inputs)
    peak = deviation[:20_000].max()
    first, last = deviation[20_000:21_000].max(), deviation[24_000:].max()
    assert np.all(np.isfinite(model.q)) and 0.02 * model.static_load.max() < peak
    assert peak < model.static_load.max()
    assert last < 0.5 * first and last < 0.15 * peak
    print(f"20 s crossing: peak dynamic load {peak:.0f} N; on flat road {first:.0f} N in the "
          f"first second, {last:.0f} N in the fifth")  # fmt: skip


# ------------------------------------------------------------------ checks and state
@pytest.mark.parametrize(
    "field, value, text",
    [("m_t", 0.0, "m_t = 0.0 must be > 0"), ("k_tz", -1.0, "k_tz = -1.0 must be > 0"),
     ("patch_length", 0.0, "patch_length = 0.0 must be > 0"),
     ("I_yaw", float("nan"), "I_yaw = nan is not finite"),
     ("c_sz_rear", -1.0, "c_sz_rear = -1.0 must be >= 0")],
)  # fmt: skip
def test_bad_parameters_are_rejected_with_a_clear_message(field, value, text):
    with pytest.raises(ValueError, match=f"Truck18: parameter {text}"):
        Truck18Model(replace(Truck18Params(), **{field: value}))


def test_s_path_is_drawn_from_the_seed_within_the_paper_ranges():
    draws = [Truck18Model(replace(Truck18Params(), seed=s)) for s in (1, 1, 2)]
    a, b, c = ((m.s_amplitude, m.s_wavelength, m.s_phase) for m in draws)
    assert a == b and a != c
    for m in draws:
        assert 2.5e-3 <= m.s_amplitude <= 5e-3 and 6.65 <= m.s_wavelength <= 10.0
        assert 0.0 <= m.s_phase <= 2 * np.pi


def test_each_vehicle_of_a_reused_slot_draws_a_new_s_path():
    model = Truck18Model(Truck18Params(seed=5))
    first = (model.s_amplitude, model.s_wavelength, model.s_phase)
    inputs = VehicleInputs.flat(4, v=20.0)
    model.activate(inputs)
    model.activate(inputs)  # re-placed before stepping: same vehicle, same path
    assert (model.s_amplitude, model.s_wavelength, model.s_phase) == first
    model.deactivate()
    second = (model.s_amplitude, model.s_wavelength, model.s_phase)
    assert second != first
    again = Truck18Model(Truck18Params(seed=5))
    again.deactivate()
    assert (again.s_amplitude, again.s_wavelength, again.s_phase) == second  # reproducible


def test_state_round_trip_reproduces_the_step():
    model = Truck18Model(Truck18Params())
    inputs = VehicleInputs.flat(4, v=20.0)
    model.activate(inputs)
    inputs.road_r[:] = [0.01, 0.0, 0.0, 0.005]
    inputs.deck_v[:] = 1e-3
    model.step(1e-3, inputs)
    assert_step_repeats_after_set_state(model, inputs, 1e-3, lambda m: m.q)
