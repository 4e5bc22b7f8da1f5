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

    def rhs(t, y):
        q, qd = y[:n_modes], y[n_modes : 2 * n_modes]
        zs, zw, vs, vw = y[2 * n_modes :]
        x = SPEED * t
        phi = np.sin(n * np.pi * x / LENGTH)
        dphi = n * np.pi / LENGTH * np.cos(n * np.pi * x / LENGTH)
        w, wdot = phi @ q, phi @ qd + SPEED * (dphi @ q)  # deck at the wheel, total rate
        suspension = ks * (zw - zs) + cs * (vw - vs)  # on the sprung mass, + up
        tyre = kt * (w - zw) + ct * (wdot - vw)  # on the wheel, + up (from equilibrium)
        force_on_deck = f_static + tyre  # + down: the deck carries what the tyre pushes up
        qdd = -(omega**2) * q - force_on_deck * phi / modal_mass
        return np.concatenate([qd, qdd, [vs, vw, suspension / ms, (tyre - suspension) / mu]])

    t_end = LENGTH / SPEED
    sol = solve_ivp(
        rhs, (0, t_end), np.zeros(2 * n_modes + 4), method="Radau", rtol=1e-9, atol=1e-12,
        dense_output=True, max_step=1e-3,
    )  # fmt: skip
    t = np.linspace(0, t_end, 20001)
    mid = np.sin(n * np.pi / 2) @ sol.sol(t)[:n_modes]
    return float(np.max(-mid))


def cosim_max_deflection(step: float) -> float:
    run = simulate(yang_yau_system(step=step), ["bridge.span[1].w_mid"])
    return float(np.max(-run["bridge.span[1].w_mid"]))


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
    assert abs(errors[1e-3]) < 5e-3 and abs(errors[5e-4]) < 5e-3
    assert abs(errors[5e-4]) <= abs(errors[4e-3])  # the coupling error shrinks with the step


def test_max_deflection_at_1ms_matches_published_benchmark():
    assert cosim_max_deflection(1e-3) == pytest.approx(2.407e-3, rel=5e-3)


def test_vehicle_acceleration_matches_published_value():
    run = simulate(yang_yau_system(step=1e-3), ["vehicle1.body_az"])
    assert np.max(np.abs(run["vehicle1.body_az"])) == pytest.approx(0.148, rel=0.03)
