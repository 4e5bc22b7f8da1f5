"""What every vehicle model reads from the road and the bridge, and how it checks its numbers.

Owns: ``VehicleInputs`` (the interface inputs of docs/conventions.md as numpy arrays, with the
contact-surface height and its total time derivative), the units and descriptions the vehicle
FMUs declare that interface with (``MOTION_INPUTS``, ``SURFACE_INPUTS``, ``WHEEL_OUTPUTS``),
the first-order hold of those inputs over a communication step, the static-equilibrium solve
used on activation, and the parameter checks shared by the vehicle models.

Signs (docs/conventions.md): z up; the contact surface under wheel i is at height
``u_i = road_r_i + deck_w_i`` (a deflected deck has w < 0); its total time derivative seen by a
wheel moving at speed v is ``du_i/dt = v·(road_drdx_i + deck_dwdx_i) + deck_dwdt_i`` (the
convective term v·∂(r + w)/∂x plus the deck's own velocity at fixed x).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: the vehicle FMUs' interface (docs/conventions.md), name: (unit, description), one table for
#: every adapter that declares it (FMI 2.0 and 3.0): the inputs of the whole vehicle, ...
MOTION_INPUTS = {
    "x": ("m", "Position of the front axle along the road"),
    "v": ("m/s", "Forward speed"),
    "y": ("m", "Lateral position of the lane centre followed"),
}
#: ... the inputs under each wheel i (``wheel[i].<name>``), in the order of the
#: ``VehicleInputs`` fields and of the rows of the kernels' input structs, ...
SURFACE_INPUTS = {
    "road_r": ("m", "Road elevation, + up"),
    "road_drdx": ("1", "Road slope dr/dx"),
    "deck_w": ("m", "Deck displacement, + up"),
    "deck_dwdt": ("m/s", "Deck velocity dw/dt at fixed x"),
    "deck_dwdx": ("1", "Deck slope dw/dx"),
    "deck_v": ("m", "Deck lateral displacement, + left"),
}
#: ... and the outputs of each wheel i (``wheel[i].<name>``), in the kernels' output order
WHEEL_OUTPUTS = {
    "x": ("m", "Contact point along the road"),
    "y": ("m", "Contact point, lateral (+ left)"),
    "Fz": ("N", "Load on the deck, + down"),
    "Fy": ("N", "Lateral force on the deck, + left"),
    "Fx": ("N", "Longitudinal force on the deck, + forward"),
}


@dataclass
class VehicleInputs:
    """Interface inputs of a vehicle FMU at one communication point (SI units).

    Attributes
    ----------
    x : float
        Position of the front axle along the road, m.
    v : float
        Forward speed, m/s (>= 0).
    y : float
        Lateral position of the lane centre the vehicle follows, m (+ left).
    road_r, road_drdx : ndarray, shape (n_wheels,)
        Road elevation (m, + up) and its slope dr/dx (1) under each wheel.
    deck_w, deck_dwdt, deck_dwdx : ndarray, shape (n_wheels,)
        Deck vertical displacement (m, + up), its partial time derivative at fixed x (m/s) and
        its slope (1) under each wheel; zero off the bridge.
    deck_v : ndarray, shape (n_wheels,)
        Deck lateral displacement under each wheel, m (+ left).
    """

    x: float
    v: float
    y: float
    road_r: np.ndarray
    road_drdx: np.ndarray
    deck_w: np.ndarray
    deck_dwdt: np.ndarray
    deck_dwdx: np.ndarray
    deck_v: np.ndarray

    @classmethod
    def flat(cls, n_wheels: int, x: float = 0.0, v: float = 0.0, y: float = 0.0) -> VehicleInputs:
        """Inputs of a rigid, flat, level road: every per-wheel array zero."""
        z = np.zeros(n_wheels)
        return cls(x, v, y, z.copy(), z.copy(), z.copy(), z.copy(), z.copy(), z.copy())

    def surface(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Contact-surface height u (m), its total time derivative du/dt (m/s), slope (1)."""
        slope = self.road_drdx + self.deck_dwdx
        return self.road_r + self.deck_w, self.v * slope + self.deck_dwdt, slope

    def check(self, component: str) -> None:
        """Raise ValueError naming the first input that is not finite (or a negative speed)."""
        total = self.x + self.v + self.y + float(
            self.road_r.sum() + self.road_drdx.sum() + self.deck_w.sum()
            + self.deck_dwdt.sum() + self.deck_dwdx.sum() + self.deck_v.sum()
        )  # fmt: skip
        if math.isfinite(total) and self.v >= 0.0:
            return  # the common case, in one pass; a NaN or inf anywhere makes the sum so
        for name in ("x", "v", "y"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"{component}: input {name} = {value!r} is not a finite number")
        if self.v < 0.0:
            raise ValueError(f"{component}: input v = {self.v!r} m/s must be >= 0")
        for name in ("road_r", "road_drdx", "deck_w", "deck_dwdt", "deck_dwdx", "deck_v"):
            values = getattr(self, name)
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                i = int(bad[0])
                raise ValueError(
                    f"{component}: input wheel[{i + 1}].{name} = {float(values[i])!r} is not finite"
                )


def check_parameters(
    component: str,
    positive: dict[str, float] | None = None,
    non_negative: dict[str, float] | None = None,
    finite: dict[str, float] | None = None,
) -> None:
    """Raise ValueError with a one-line message naming the first bad parameter.

    Parameters
    ----------
    component : str
        Name used at the start of the message, e.g. ``"QuarterCar"``.
    positive, non_negative, finite : dict
        Parameter name -> value; each must be a finite number, and > 0 or >= 0 respectively.
    """
    groups = ((positive or {}, "> 0"), (non_negative or {}, ">= 0"), (finite or {}, None))
    for values, rule in groups:
        for name, value in values.items():
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise ValueError(
                    f"{component}: parameter {name} = {value!r} is not a number"
                ) from None
            if not math.isfinite(number):
                raise ValueError(f"{component}: parameter {name} = {number!r} is not finite")
            if rule == "> 0" and number <= 0.0:
                raise ValueError(f"{component}: parameter {name} = {number!r} must be > 0")
            if rule == ">= 0" and number < 0.0:
                raise ValueError(f"{component}: parameter {name} = {number!r} must be >= 0")


def ramp_equilibrium(
    k: np.ndarray, c: np.ndarray, f: np.ndarray, fdot: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Steady state of ``M q'' + C q' + K q = f + fdot·t`` (a load growing linearly in time).

    Used on activation so that a vehicle placed on a sloped or moving surface starts on its
    quasi-static path instead of at rest, which would start a transient. With q = q0 + qd·t:
    K qd = fdot and K q0 = f − C qd (q'' = 0). ``K`` may be singular (a vehicle with no
    longitudinal stiffness to the ground): the pseudo-inverse puts nothing in the free modes.

    Returns
    -------
    q0, qd : ndarray
        Displacements (at t = 0) and velocities of the steady state.
    """
    kinv = np.linalg.pinv(k)
    qd = kinv @ fdot
    return kinv @ (f - c @ qd), qd
