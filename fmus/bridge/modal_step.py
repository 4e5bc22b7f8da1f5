"""The bridge's time step in modal coordinates: exact for a load that varies linearly over it.

Each mode i is an oscillator with unit modal mass,

    q_i'' + c_i q_i' + w_i^2 q_i = f_i(t),        c_i = 2 zeta_i w_i,

and over a step [t, t + h] the modal force is taken as the straight line between its values
at the two ends, f_i(t) and f_i(t + h) (the first-order hold: the loads the bridge is given
act at the end of its step, those of the step before at its start). For that force the step
is solved exactly (the state-transition matrix of the oscillator and its integrals against the
line, from one matrix exponential per mode): no period elongation or numerical damping at any
h, unlike Newmark's rule, whose error grows as (w h)^2 (7 % in period at 30 Hz and h = 5 ms).

The propagator of a step h is the table ``P`` (n_modes, 8), per mode

    q(t + h)  = P0 q + P1 q' + P4 f(t) + P5 f(t + h)
    q'(t + h) = P2 q + P3 q' + P6 f(t) + P7 f(t + h)

and the acceleration at t + h follows from the equation of motion. Units: q in m·sqrt(kg)
(unit modal mass), f in N/sqrt(kg), h in s; w in rad/s, c in 1/s.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm


def first_order_hold_propagator(omega2: np.ndarray, damping: np.ndarray, h: float) -> np.ndarray:
    """The exact step of length ``h`` (s) of each mode under a force linear over the step.

    Parameters
    ----------
    omega2 : (n,) array
        The modes' squared circular frequencies w_i^2, rad²/s².
    damping : (n,) array
        Their viscous coefficients c_i = 2 zeta_i w_i, 1/s (any damping: under, critical,
        over).
    h : float
        The step, s (> 0).

    Returns
    -------
    (n, 8) array: per mode P0 … P7 of the module's docstring.
    """
    omega2, damping = np.asarray(omega2, float), np.asarray(damping, float)
    n = omega2.size
    # the state (q, q', u, s) with the force u(t) = f(t) + s (tau) and its slope s constant
    a = np.zeros((n, 4, 4))
    a[:, 0, 1] = 1.0
    a[:, 1, 0], a[:, 1, 1], a[:, 1, 2] = -omega2, -damping, 1.0
    a[:, 2, 3] = 1.0
    e = expm(a * h)
    # (u, s) = (f0, (f1 - f0) / h): the force's columns recombined into f0 and f1
    out = np.empty((n, 8))
    out[:, 0], out[:, 1], out[:, 2], out[:, 3] = e[:, 0, 0], e[:, 0, 1], e[:, 1, 0], e[:, 1, 1]
    out[:, 4], out[:, 5] = e[:, 0, 2] - e[:, 0, 3] / h, e[:, 0, 3] / h
    out[:, 6], out[:, 7] = e[:, 1, 2] - e[:, 1, 3] / h, e[:, 1, 3] / h
    return out


def propagate(
    table: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    f0: np.ndarray,
    f1: np.ndarray,
    omega2: np.ndarray,
    damping: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One step by ``table`` (``first_order_hold_propagator``): (q, q', q'') at its end from
    (q, q') at its start and the modal forces f0 at its start, f1 at its end."""
    p = table.T
    q1 = p[0] * q + p[1] * qd + p[4] * f0 + p[5] * f1
    qd1 = p[2] * q + p[3] * qd + p[6] * f0 + p[7] * f1
    return q1, qd1, f1 - damping * qd1 - omega2 * q1
