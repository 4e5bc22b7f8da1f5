"""Quarter-car vehicle: a sprung mass on a suspension, an unsprung mass on a point tyre.

Owns the physics of the QuarterCar FMU (the paper's light trucks and sedans, table 4, and the
Yang & Yau sprung-mass benchmark): equations of motion, exact integration over a step, tyre
lift-off, static equilibrium on activation. No FMI here.

Coordinates and signs
---------------------
``z_s`` (body) and ``z_u`` (wheel) are vertical displacements, m, + up, measured from the static
equilibrium on a level surface at height 0. The contact surface is at ``u`` (m, + up) and moves
at ``du/dt`` (see ``contact.VehicleInputs.surface``). With ``T0 = (m_s + m_u)·g`` the static tyre
load, the tyre's compressive force is

    T = T0 + k_t·(u − z_u) + c_t·(du/dt − dz_u/dt)   while the tyre is compressed and T > 0,
    T = 0                                             otherwise (lift-off: never tensile),

and the equations of motion are

    m_s·z_s'' = −k_s·(z_s − z_u) − c_s·(z_s' − z_u')
    m_u·z_u'' =  k_s·(z_s − z_u) + c_s·(z_s' − z_u') + (T − T0).

The load the wheel puts on the deck is ``Fz = T`` (+ down, docs/conventions.md).

Integration
-----------
Within a step the inputs are held to first order (u(τ) = u0 + u̇·τ, the convective term being
in u̇), so each contact mode is a linear system with a polynomial input whose exact solution is
a matrix exponential (Van Loan's augmented matrix). This is exact for any stiffness: a
negligible wheel mass on a very stiff tyre (the sprung-mass benchmark) is as easy as a sedan.
A change of mode (lift-off or landing) inside a step is located by bisection on the exact
solution and the step continues in the other mode.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.linalg import expm

from fmus.vehicles.contact import VehicleInputs, check_parameters, ramp_equilibrium

G = 9.81  # m/s², as the bridge and traffic components use


@dataclass(frozen=True)
class QuarterCarParams:
    """Parameters of a quarter car (SI). Defaults: the paper's sedan (table 4).

    Attributes
    ----------
    ms, mu : float
        Sprung and unsprung mass, kg (> 0).
    ks, cs : float
        Suspension stiffness (N/m, > 0) and damping (N·s/m, >= 0).
    kt, ct : float
        Tyre stiffness (N/m, > 0) and damping (N·s/m, >= 0; the paper gives none: 0).
    g : float
        Gravitational acceleration, m/s² (> 0).
    """

    ms: float = 1460.0
    mu: float = 151.0
    ks: float = 434_920.0
    cs: float = 5820.0
    kt: float = 702_000.0
    ct: float = 0.0
    g: float = G

    def check(self, component: str = "QuarterCar") -> None:
        """Raise ValueError naming the first parameter that is NaN, infinite or out of range."""
        check_parameters(
            component,
            positive={"ms": self.ms, "mu": self.mu, "ks": self.ks, "kt": self.kt, "g": self.g},
            non_negative={"cs": self.cs, "ct": self.ct},
        )


#: the paper's light truck (table 4); ssp/params/light_truck.ssv holds the same numbers (the
#: defaults above are its sedan, ssp/params/sedan.ssv); tests/unit/test_wheelloads_fleet.py
LIGHT_TRUCK = QuarterCarParams(ms=4450.0, mu=420.0, ks=500_000.0, cs=20_000.0, kt=1_950_000.0)


class QuarterCarModel:
    """Quarter car with exact piecewise-linear integration and tyre lift-off.

    Parameters
    ----------
    params : QuarterCarParams
        Checked on construction (ValueError on a bad value).
    component : str
        Name used in error messages.

    Notes
    -----
    State vector ``[z_s, z_u, z_s', z_u']`` (m, m, m/s, m/s), see the module docstring.
    The model has one wheel, at the front-axle position ``x`` (offset 0).
    """

    n_wheels = 1

    def __init__(self, params: QuarterCarParams, component: str = "QuarterCar") -> None:
        params.check(component)
        self.p = params
        self.component = component
        self.wheel_offsets = np.zeros(1)  # m behind the front axle
        self.wheel_lateral = np.zeros(1)  # m left of the lane centre
        self.t0 = (params.ms + params.mu) * params.g  # static tyre load, N
        self.state = np.zeros(4)
        self.active = False
        ms, mu, ks, cs, kt, ct = (params.ms, params.mu, params.ks, params.cs, params.kt, params.ct)
        # Each mode: y' = A y + b_u·u + b_ud·u̇ + c (u, u̇ = surface height and its rate).
        a_free = np.array(
            [
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
                [-ks / ms, ks / ms, -cs / ms, cs / ms],
                [ks / mu, -ks / mu, cs / mu, -cs / mu],
            ]
        )
        a_contact = a_free.copy()
        a_contact[3, 1] -= kt / mu
        a_contact[3, 3] -= ct / mu
        self._modes = {
            True: (a_contact, np.array([0, 0, 0, kt / mu]), np.array([0, 0, 0, ct / mu]), 0.0),
            False: (a_free, np.zeros(4), np.zeros(4), -self.t0 / mu),
        }
        self._cache: dict[tuple[bool, float], np.ndarray] = {}

    # ------------------------------------------------------------------ linear algebra
    def _propagator(self, contact: bool, tau: float) -> np.ndarray:
        """Exact map over ``tau`` s of the augmented state [y, u, u̇, 1] in one contact mode."""
        key = (contact, tau)
        phi = self._cache.get(key)
        if phi is None:
            a, bu, bud, c = self._modes[contact]
            aug = np.zeros((7, 7))
            aug[:4, :4] = a
            aug[:4, 4] = bu
            aug[:4, 5] = bud
            aug[3, 6] = c
            aug[4, 5] = 1.0  # du/dτ = u̇
            phi = expm(aug * tau)[:4]
            if len(self._cache) < 64:  # step sizes repeat; bisection sub-steps do not
                self._cache[key] = phi
        return phi

    def _advance(self, y: np.ndarray, u: float, udot: float, contact: bool, tau: float):
        return self._propagator(contact, tau) @ np.array([*y, u, udot, 1.0])

    def _tyre(self, y: np.ndarray, u: float, udot: float) -> tuple[float, float]:
        """(compression of the tyre, m; candidate force T0 + spring + damper, N)."""
        p = self.p
        compression = self.t0 / p.kt + u - y[1]
        return compression, self.t0 + p.kt * (u - y[1]) + p.ct * (udot - y[3])

    def _in_contact(self, y: np.ndarray, u: float, udot: float) -> bool:
        compression, force = self._tyre(y, u, udot)
        return compression > 0.0 and force > 0.0

    # ------------------------------------------------------------------ public interface
    def static_state(self, inputs: VehicleInputs) -> np.ndarray:
        """State of static equilibrium on the surface under the wheel, moving with it.

        On a surface at height u rising at u̇ the steady state is z_s = z_u = u with both
        velocities u̇ (``contact.ramp_equilibrium`` gives exactly this), so activation on a
        slope or on a moving deck starts without a transient.
        """
        p = self.p
        u, udot, _ = inputs.surface()
        k = np.array([[p.ks, -p.ks], [-p.ks, p.ks + p.kt]])
        c = np.array([[p.cs, -p.cs], [-p.cs, p.cs + p.ct]])
        q0, qd = ramp_equilibrium(
            k, c, np.array([0.0, p.kt * u[0] + p.ct * udot[0]]), np.array([0.0, p.kt * udot[0]])
        )
        return np.array([q0[0], q0[1], qd[0], qd[1]])

    def activate(self, inputs: VehicleInputs) -> None:
        """Put the vehicle on the road at rest on its quasi-static path (no start-up transient)."""
        self.state = self.static_state(inputs)
        self.active = True

    def deactivate(self) -> None:
        """Take the vehicle off the road: zero loads, state at rest in static equilibrium."""
        self.state = np.zeros(4)
        self.active = False

    def step(self, dt: float, inputs: VehicleInputs) -> None:
        """Advance by ``dt`` s with the inputs held to first order over the step."""
        if not self.active:
            return
        u0, udot, _ = inputs.surface()
        u0, udot = float(u0[0]), float(udot[0])
        y = self.state
        elapsed = 0.0
        contact = self._in_contact(y, u0, udot)
        for switches in range(9):
            remaining = dt - elapsed
            u_here = u0 + udot * elapsed
            y_end = self._advance(y, u_here, udot, contact, remaining)
            # After 8 mode changes in one step (chatter) finish the step in the current mode.
            if switches == 8 or self._in_contact(y_end, u0 + udot * dt, udot) == contact:
                y = y_end
                break
            # A mode change inside: bisect for the first instant the mode is wrong.
            lo, hi = 0.0, remaining
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                y_mid = self._advance(y, u_here, udot, contact, mid)
                if self._in_contact(y_mid, u_here + udot * mid, udot) == contact:
                    lo = mid
                else:
                    hi = mid
                if hi - lo < 1e-9 * dt:
                    break
            y = self._advance(y, u_here, udot, contact, hi)
            elapsed += hi
            contact = not contact
        self.state = y

    def contact_forces(self, inputs: VehicleInputs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Fz, Fy, Fx), N, that the wheel puts on the deck now (Fz + down; zero if inactive)."""
        if not self.active:
            return np.zeros(1), np.zeros(1), np.zeros(1)
        u, udot, _ = inputs.surface()
        compression, force = self._tyre(self.state, float(u[0]), float(udot[0]))
        fz = force if (compression > 0.0 and force > 0.0) else 0.0
        return np.array([fz]), np.zeros(1), np.zeros(1)

    def contact_points(self, inputs: VehicleInputs) -> tuple[np.ndarray, np.ndarray]:
        """Road coordinates (x, y), m, of the contact point: under the front axle, lane centre."""
        return np.array([inputs.x]), np.array([inputs.y])

    def body_acceleration(self) -> float:
        """Vertical acceleration of the sprung mass, m/s² (+ up)."""
        p = self.p
        zs, zu, vs, vu = self.state
        return (-p.ks * (zs - zu) - p.cs * (vs - vu)) / p.ms

    def suspension_deflection(self) -> float:
        """Suspension extension from static, z_s − z_u, m (+ when the body rises)."""
        return float(self.state[0] - self.state[1])

    def tyre_compression(self, inputs: VehicleInputs) -> float:
        """Total tyre compression, m (static T0/k_t plus dynamic; negative in the air)."""
        u, _, _ = inputs.surface()
        return float(self.t0 / self.p.kt + u[0] - self.state[1])

    def linear_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, C, K) of the in-contact model on a rigid surface, DOFs [z_s, z_u]."""
        p = self.p
        m = np.diag([p.ms, p.mu])
        c = np.array([[p.cs, -p.cs], [-p.cs, p.cs + p.ct]])
        k = np.array([[p.ks, -p.ks], [-p.ks, p.ks + p.kt]])
        return m, c, k

    def natural_frequencies(self) -> np.ndarray:
        """Undamped natural frequencies in contact on a rigid surface, Hz, ascending."""
        m, _, k = self.linear_matrices()
        lam = np.linalg.eigvals(np.linalg.solve(m, k)).real
        return np.sort(np.sqrt(lam)) / (2.0 * np.pi)

    def get_state(self) -> dict:
        """Everything that evolves, for FMU get/set state."""
        return {"state": self.state.copy(), "active": self.active}

    def set_state(self, state: dict) -> None:
        """Restore what ``get_state`` returned."""
        self.state = np.array(state["state"], dtype=float)
        self.active = bool(state["active"])

    def params_dict(self) -> dict[str, float]:
        """Parameters as a plain dict (for logs and manifests)."""
        return asdict(self.p)
