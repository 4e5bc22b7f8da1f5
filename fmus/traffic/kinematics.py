"""Smooth motion between the automaton's once-a-second positions.

This file owns the interpolation that turns the CA's node positions (front of each vehicle at
t_k = k·dt, unwrapped along the road, m) into a motion x(t) with continuous position, speed
and acceleration, and the lateral blend of y(t) when a vehicle changes lane.

Longitudinal: let x_lin(t) be the CA motion taken literally, linear between the nodes with the
interval speeds ``V_j = (P_j+1 - P_j)/dt``. The output is x_lin filtered by a triangle of
half-width dt centred on t (two box filters of width dt in a row):
``x(t) = ∫ tri(t - s) x_lin(s) ds``. On [t_k, t_k+1], with tau = (t - t_k)/dt, that is

    v(tau) = V_k-1 (1 - tau)^2 / 2 + V_k (1 + 2 tau - 2 tau^2) / 2 + V_k+1 tau^2 / 2
    x(tau) = P_k + dt (V_k - V_k-1) / 6 + dt ∫_0^tau v

(a quadratic B-spline in the speeds), so it needs the nodes k-1 .. k+2. Properties (derived in
docs/traffic.md, checked in tests):

- x, v, a continuous; the jerk (V_k-1 - 2 V_k + V_k+1)/dt^2 is finite, constant per interval;
- v is a weighted mean of CA speeds: 0 <= v <= vmax, no overshoot; |a| <= max |V_j+1 - V_j| / dt
  (7.5 m/s^2 when accelerating, since the CA gains at most one cell/s per step; braking is as
  abrupt as NaSch's, at most vmax/dt);
- a constant-speed motion is reproduced exactly; x(t_k) - P_k = dt (V_k - V_k-1)/6, so the
  output is never more than vmax·dt/6 (6.25 m) from the CA node;
- filtering with a non-negative kernel keeps order: if a follower's x_lin is behind its
  leader's rear at every instant (the CA guarantees it: a follower ends a step at most at the
  rear its leader had at the start of the step), the filtered positions are too, for two
  vehicles that share a lane over [t - dt, t + dt].

Lateral: when the lane changes at a node, y follows a quintic from its current (y, y', y'') to
the new lane centre with zero speed and acceleration after ``duration`` seconds.
"""

from __future__ import annotations

import numpy as np

from fmus.common.arrays import clip


def interval_speeds(P: np.ndarray, dt: float) -> np.ndarray:
    """Interval speeds (n, 3) m/s from node positions ``P`` (n, 4) at t_k-1 .. t_k+2, m."""
    V = np.diff(P, axis=1) / dt
    if np.any(V < -1e-9):
        raise ValueError("Traffic: a vehicle moved backwards between two CA steps")
    return np.maximum(V, 0.0)


def evaluate(
    p_k: np.ndarray, V: np.ndarray, tau: float | np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position (m), speed (m/s) and acceleration (m/s^2) at ``tau`` in [0, 1] of an interval.

    Parameters
    ----------
    p_k : array (n,)
        CA node positions at the interval start t_k, m.
    V : array (n, 3)
        Interval speeds V_k-1, V_k, V_k+1, m/s.
    tau : float or array
        Normalised time (t - t_k)/dt.
    dt : float
        CA step, s.
    """
    t = clip(tau, 0.0, 1.0)
    Vm, V0, Vp = V[:, 0], V[:, 1], V[:, 2]
    s = 1.0 - t
    v = 0.5 * (Vm * s * s + V0 * (1.0 + 2.0 * t - 2.0 * t * t) + Vp * t * t)
    i_p = t**3 / 6.0  # integrals of the three basis functions from 0 to tau
    i_m = (1.0 - s**3) / 6.0
    i_0 = t - i_p - i_m
    x = p_k + dt * ((V0 - Vm) / 6.0 + Vm * i_m + V0 * i_0 + Vp * i_p)
    a = (Vp * t - V0 * (2.0 * t - 1.0) - Vm * s) / dt
    return x, v, a


def quintic_to_rest(
    y0: np.ndarray, v0: np.ndarray, a0: np.ndarray, y1: np.ndarray, T: float
) -> np.ndarray:
    """Coefficients (n, 6) of y(s) = sum c_i s^i, s in [0, T], from (y0, v0, a0) to (y1, 0, 0)."""
    d = y1 - y0 - v0 * T - 0.5 * a0 * T * T
    e = -v0 - a0 * T
    f = -a0
    T2, T3 = T * T, T * T * T
    c3 = (10.0 * d - 4.0 * e * T + 0.5 * f * T2) / T3
    c4 = (-15.0 * d + 7.0 * e * T - f * T2) / (T3 * T)
    c5 = (6.0 * d - 3.0 * e * T + 0.5 * f * T2) / (T3 * T2)
    return np.stack([y0, v0, 0.5 * a0, c3, c4, c5], axis=-1)


def eval_quintic(coef: np.ndarray, s: np.ndarray, T: float) -> tuple[np.ndarray, ...]:
    """(y, y', y'') of quintic(s) coefficients at times s since their start; held after T."""
    s = clip(s, 0.0, T)
    c0, c1, c2, c3, c4, c5 = (coef[..., i] for i in range(6))
    y = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    yd = c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))
    ydd = 2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))
    return y, yd, ydd
