"""The bridge's modal step (fmus/bridge/modal_step.py) against closed forms and an ODE solver.

References: the undamped oscillator under a force linear in time, solved by hand; damped and
overdamped oscillators integrated by scipy's solve_ivp (DOP853, tolerances 1e-12); and the
property that makes the step exact: under loads that vary linearly in time, the bridge's
response at shared instants does not depend on the step.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from fmus.bridge.modal_step import first_order_hold_propagator, propagate
from fmus.bridge.model import BridgeModel, BridgeParams

SPAN = BridgeParams(spans=(30.0,), E=3e10, G=1.2e10, A=5.0, Iy=3.0, Iz=20.0, J=6.0, m=15000.0,
                    Im=9e4, element_size=1.0, f_cut=200.0)  # fmt: skip


def test_undamped_oscillator_under_a_ramp_is_exact_over_one_long_step():
    w, h = 2 * np.pi * 3.0, 0.37  # more than a period in one step
    q0, v0, f0, f1 = 0.2, -1.5, 4.0, -7.0
    b = (f1 - f0) / h  # f(t) = f0 + b t
    table = first_order_hold_propagator(np.array([w**2]), np.array([0.0]), h)
    q, v, a = propagate(table, np.array([q0]), np.array([v0]), np.array([f0]), np.array([f1]),
                        np.array([w**2]), np.array([0.0]))  # fmt: skip
    # q = (f0 + b t) / w^2 + C cos(w t) + S sin(w t)
    c, s = q0 - f0 / w**2, (v0 - b / w**2) / w
    exact_q = (f0 + b * h) / w**2 + c * np.cos(w * h) + s * np.sin(w * h)
    exact_v = b / w**2 - c * w * np.sin(w * h) + s * w * np.cos(w * h)
    np.testing.assert_allclose([q[0], v[0]], [exact_q, exact_v], rtol=1e-12)
    np.testing.assert_allclose(a[0], f1 - w**2 * exact_q, rtol=1e-10)


def test_damped_and_overdamped_modes_match_an_ode_solver():
    omega2 = np.array([(2 * np.pi * 1.1) ** 2, (2 * np.pi * 8.0) ** 2, 4.0])
    damping = np.array([2 * 0.02 * np.sqrt(omega2[0]), 2 * 0.3 * np.sqrt(omega2[1]), 10.0])
    h = 0.05
    q0, v0 = np.array([1e-3, -2e-3, 0.5]), np.array([0.1, 0.3, -1.0])
    f0, f1 = np.array([2.0, -30.0, 1.0]), np.array([-1.0, 50.0, 3.0])
    q, v, _ = propagate(first_order_hold_propagator(omega2, damping, h), q0, v0, f0, f1,
                        omega2, damping)  # fmt: skip
    for i in range(3):

        def rhs(t, y, i=i):
            force = f0[i] + (f1[i] - f0[i]) * t / h
            return [y[1], force - damping[i] * y[1] - omega2[i] * y[0]]

        ref = solve_ivp(rhs, (0.0, h), [q0[i], v0[i]], method="DOP853", rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose([q[i], v[i]], ref.y[:, -1], rtol=1e-9, atol=1e-13)


def test_bridge_response_to_loads_linear_in_time_does_not_depend_on_the_step():
    """A load at a fixed point growing linearly: the modal force is linear in time, so the
    step is exact at any length, and 5 ms and 1 ms steps agree at every 5 ms (Newmark's
    rule would not: its period error grows with the step)."""

    def run(dt: float, t_end: float = 0.4) -> np.ndarray:
        m = BridgeModel.from_params(SPAN)
        m.reset()
        out = []
        for k in range(1, round(t_end / dt) + 1):
            m.step(11.0, 0.3, 1e6 * k * dt, 2e4 * k * dt, dt)
            out.append((m.w_mid[0], m.v_mid[0], m.a_mid[0]))
        return np.array(out)

    coarse, fine = run(5e-3), run(1e-3)[4::5]
    scale = np.abs(fine).max(axis=0)
    np.testing.assert_allclose(coarse / scale, fine / scale, rtol=0, atol=1e-11)
