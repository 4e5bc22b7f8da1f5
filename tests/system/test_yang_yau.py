"""The sprung mass of Biggs (1964) / Yang & Yau (1997) crossing the 25 m beam at 100 km/h.

Through the real QuarterCar, Traffic (convoy) and Bridge FMUs and our master, against
(1) the published converged maximum mid-span deflection 2.407 mm (benchmarks.md) and
(2) a monolithic solve of the same equations written here: the beam by its analytic modes
sin(nπx/L), the two-mass vehicle (sprung mass on the suspension, 1 kg wheel on the stiff tyre of
ssp/params/yang_yau_sprung_mass.ssv), coupled at the contact point, integrated by Radau.
The co-simulation error against (2) is shown for communication steps 4, 2, 1, 0.5 ms.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from orchestrator.simulate import simulate
from orchestrator.studies.catalogue import ssv
from orchestrator.studies.systems import yang_yau_system

SPEED = 100 / 3.6
LENGTH = 25.0
G = 9.81


def monolithic_max_deflection(n_modes: int = 12) -> float:
    """Max |w(L/2)| of the coupled beam–vehicle system while the vehicle is on the beam, m."""
    beam, car = ssv("bridge_single_25m"), ssv("yang_yau_sprung_mass")
    ei, m = beam["E"] * beam["Iy"], beam["m"]
    n = np.arange(1, n_modes + 1)
    omega = (n * np.pi / LENGTH) ** 2 * np.sqrt(ei / m)
    modal_mass = m * LENGTH / 2
    ms, mu, ks, cs, kt, ct = (car[k] for k in ("ms", "mu", "ks", "cs", "kt", "ct"))
    f_static = (ms + mu) * G

    size = 2 * n_modes + 4
    iq, iqd = slice(0, n_modes), slice(n_modes, 2 * n_modes)
    zs, zw, vs, vw = range(2 * n_modes, size)
    # the equations are linear in the state at each instant: y' = A(t) y + b(t); the part of
    # A that does not move with the wheel is built once
    a_fixed = np.zeros((size, size))
    a_fixed[iq, iqd] = np.eye(n_modes)
    a_fixed[iqd, iq] = -np.diag(omega**2)
    a_fixed[zs, vs], a_fixed[zw, vw] = 1.0, 1.0
    # suspension force on the sprung mass (+ up): ks (zw - zs) + cs (vw - vs); the tyre's
    # on the wheel (+ up, from equilibrium): kt (w - zw) + ct (wdot - vw), with the deck at
    # the wheel w = phi q and its total rate wdot = phi qd + v dphi q
    a_fixed[vs, [zs, zw, vs, vw]] = np.array([-ks, ks, -cs, cs]) / ms
    a_fixed[vw, [zs, zw, vs, vw]] = np.array([ks, -ks - kt, cs, -cs - ct]) / mu

    def matrices(t):
        x = SPEED * t
        phi = np.sin(n * np.pi * x / LENGTH)
        dphi = n * np.pi / LENGTH * np.cos(n * np.pi * x / LENGTH)
        tyre_q, tyre_qd = kt * phi + ct * SPEED * dphi, ct * phi
        a = a_fixed.copy()
        # the deck carries f_static + tyre (+ down): qdd = -omega^2 q - (f_static + tyre) phi/M
        a[iqd, iq] -= np.outer(phi, tyre_q) / modal_mass
        a[iqd, iqd] = -np.outer(phi, tyre_qd) / modal_mass
        a[iqd, zw] = kt * phi / modal_mass
        a[iqd, vw] = ct * phi / modal_mass
        a[vw, iq], a[vw, iqd] = tyre_q / mu, tyre_qd / mu
        b = np.zeros(size)
        b[iqd] = -f_static * phi / modal_mass
        return a, b

    def rhs(t, y):
        a, b = matrices(t)
        return a @ y + b

    t_end = LENGTH / SPEED
    sol = solve_ivp(
        rhs,
        (0, t_end),
        np.zeros(size),
        method="Radau",
        rtol=1e-6,
        atol=1e-10,
        dense_output=True,
        max_step=1e-3,
        jac=lambda t, y: matrices(t)[0],
    )  # fmt: skip  (rtol 1e-9, atol 1e-12 move the maximum by 2e-13 of it, at 4x the time)
    t = np.linspace(0, t_end, 20001)
    mid = np.sin(n * np.pi / 2) @ sol.sol(t)[:n_modes]
    return float(np.max(-mid))


def cosim_max_deflection(step: float) -> float:
    return cosim_maxima(step)[0]


def cosim_maxima(step: float, iterations: int = 0) -> tuple[float, float, float]:
    """(max mid-span deflection m, min and max wheel load N) of the co-simulation."""
    run = simulate(
        yang_yau_system(step=step), ["bridge.span[1].w_mid", "vehicle1.wheel[1].Fz"],
        iterations=iterations, tolerance=1e-12,
    )  # fmt: skip
    fz = run["vehicle1.wheel[1].Fz"]
    return float(np.max(-run["bridge.span[1].w_mid"])), float(fz.min()), float(fz.max())


@pytest.fixture(scope="module")
def reference():
    return monolithic_max_deflection()


def test_monolithic_reference_matches_the_published_value(reference):
    assert reference == pytest.approx(2.407e-3, rel=5e-3)


def test_cosimulation_error_against_monolithic_solve(reference):
    errors = {}
    for step in (4e-3, 2e-3, 1e-3, 5e-4):
        errors[step] = cosim_max_deflection(step) / reference - 1
        print(f"h = {step * 1e3:g} ms: max deflection error {errors[step]:+.3%} vs monolithic")
    assert all(abs(e) < 1e-3 for e in errors.values())
    # what the coupling adds (the error beyond the finest step's) shrinks with the step
    coupling = [abs(errors[step] - errors[5e-4]) for step in (4e-3, 2e-3, 1e-3)]
    assert coupling[0] > coupling[1] > coupling[2], coupling


def test_iterated_steps_converge_to_a_coupling_no_worse_than_one_pass(reference):
    """Fixed-point iteration with state rollback repeats each step from the saved states with
    the previous pass's values at t+h: the vehicle must take those as the surface at the end
    of the repeated step, not run a step ahead of the deck (a stiff tyre turns that lead
    into a wheel load of several times the weight, and lift-off)."""
    weight = (5750.0 + 1.0) * G
    w_plain, _, fz_plain = cosim_maxima(1e-3)
    error_plain = abs(w_plain / reference - 1)
    results = {n: cosim_maxima(1e-3, iterations=n) for n in (1, 2)}
    for n, (w, fz_min, fz_max) in results.items():
        error = abs(w / reference - 1)
        print(f"{n} iteration(s): max deflection error {error:.3%} (one pass {error_plain:.3%})"
              f", wheel load {fz_min / 1e3:.2f}..{fz_max / 1e3:.2f} kN")  # fmt: skip
        assert error <= error_plain
        assert 0.98 * weight < fz_min and fz_max < 1.02 * weight  # 56.4 kN +- the dynamics
        assert fz_max == pytest.approx(fz_plain, rel=2e-3)
    assert results[2][0] == pytest.approx(results[1][0], rel=1e-8)  # converged in one


def test_max_deflection_at_1ms_matches_published_benchmark():
    assert cosim_max_deflection(1e-3) == pytest.approx(2.407e-3, rel=5e-3)


def test_vehicle_acceleration_matches_published_value():
    run = simulate(yang_yau_system(step=1e-3), ["vehicle1.body_az"])
    assert np.max(np.abs(run["vehicle1.body_az"])) == pytest.approx(0.148, rel=0.03)
