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
solution, to a grid of dt/2^30 (1e-9 of the step), and the step continues in the other mode.
The maps over dt/2^j, j = 0..30, are computed once per step size (scipy ``expm``); every
sub-interval of the bisection is a product of them, so the compiled step
(``quarter_car_kernel.c``, bound in ``quarter_car_kernel.py``) applies the same maps in the
same order and equals this code to round-off.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.linalg import expm

from fmus.vehicles.contact import VehicleInputs, check_parameters, ramp_equilibrium
from fmus.vehicles.quarter_car_kernel import QuarterCarKernel

G = 9.81  # m/s², as the bridge and traffic components use
LEVELS = 30  # a mode change inside a step is located to dt / 2**LEVELS
GRID = 1 << LEVELS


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


#: the parameters the quarter-car FMUs declare (FMI 2.0 and 3.0), name: (start value, unit,
#: description); the start values are QuarterCarParams' defaults, the paper's sedan
PARAMETERS = {
    "ms": (QuarterCarParams.ms, "kg", "Sprung (body) mass"),
    "mu": (QuarterCarParams.mu, "kg", "Unsprung (wheel) mass"),
    "ks": (QuarterCarParams.ks, "N/m", "Suspension stiffness"),
    "cs": (QuarterCarParams.cs, "N.s/m", "Suspension damping"),
    "kt": (QuarterCarParams.kt, "N/m", "Tyre stiffness"),
    "ct": (QuarterCarParams.ct, "N.s/m", "Tyre damping"),
}

#: the paper's light truck (table 4); ssp/params/light_truck.ssv holds the same numbers (the
#: defaults above are its sedan, ssp/params/sedan.ssv); tests/unit/test_wheelloads_fleet.py
LIGHT_TRUCK = QuarterCarParams(ms=4450.0, mu=420.0, ks=500_000.0, cs=20_000.0, kt=1_950_000.0)


#: the exact maps of every (parameters, step) used in this process: the cars of a traffic
#: stream share them (31 matrix exponentials each)
_MAPS: dict[tuple[QuarterCarParams, float], np.ndarray] = {}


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

    def __init__(
        self, params: QuarterCarParams, component: str = "QuarterCar", compiled: bool = True
    ) -> None:
        params.check(component)
        self.p = params
        self.component = component
        self.wheel_offsets = np.zeros(1)  # m behind the front axle
        self.wheel_lateral = np.zeros(1)  # m left of the lane centre
        self.t0 = (params.ms + params.mu) * params.g  # static tyre load, N
        self._state = np.zeros(4)  # updated in place: the compiled step holds a pointer to it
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
        self._modes = (  # index 0: wheel in the air, 1: tyre on the road
            (a_free, np.zeros(4), np.zeros(4), -self.t0 / mu),
            (a_contact, np.array([0, 0, 0, kt / mu]), np.array([0, 0, 0, ct / mu]), 0.0),
        )
        kernel = QuarterCarKernel(self) if compiled else None
        self.kernel_reason = "compiled=False" if kernel is None else kernel.reason
        self.kernel = kernel if kernel is not None and kernel.available else None

    @property
    def state(self) -> np.ndarray:
        """[z_s, z_u, z_s', z_u'] (m, m/s); assigning copies into it (the kernel's array)."""
        return self._state

    @state.setter
    def state(self, value: np.ndarray) -> None:
        self._state[:] = value

    # ------------------------------------------------------------------ linear algebra
    def maps(self, dt: float) -> np.ndarray:
        """Exact maps of the augmented state [y, u, u̇, 1] over dt/2^j s, j = 0..LEVELS.

        Shape (2, LEVELS + 1, 4, 7): ``maps[mode, j] @ [y, u, u̇, 1]`` is the state dt/2^j s
        later in mode 0 (wheel in the air) or 1 (tyre on the road), C-contiguous.
        """
        key = (self.p, dt)
        maps = _MAPS.get(key)
        if maps is None:
            maps = np.empty((2, LEVELS + 1, 4, 7))
            for mode, (a, bu, bud, c) in enumerate(self._modes):
                aug = np.zeros((7, 7))
                aug[:4, :4] = a
                aug[:4, 4] = bu
                aug[:4, 5] = bud
                aug[3, 6] = c
                aug[4, 5] = 1.0  # du/dτ = u̇
                for j in range(LEVELS + 1):
                    maps[mode, j] = expm(aug * (dt / (1 << j)))[:4]
            if len(_MAPS) >= 64:  # a master keeps its step; a few sizes and vehicles at most
                _MAPS.clear()
            _MAPS[key] = maps
        return maps

    def _advance(
        self, maps: np.ndarray, y: np.ndarray, u0: float, udot: float, mode: int,
        start: int, count: int, unit: float,
    ) -> np.ndarray:  # fmt: skip
        """The state ``count`` grid units of ``unit`` s after grid instant ``start``, in one
        mode: the maps of the binary digits of ``count``, largest first."""
        if count == GRID:
            return maps[mode, 0] @ np.array([*y, u0, udot, 1.0])
        for j in range(1, LEVELS + 1):
            size = GRID >> j
            if count & size:
                y = maps[mode, j] @ np.array([*y, u0 + udot * (start * unit), udot, 1.0])
                start += size
        return y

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
        self.state[:] = self.static_state(inputs)
        self.active = True

    def deactivate(self) -> None:
        """Take the vehicle off the road: zero loads, state at rest in static equilibrium."""
        self.state[:] = 0.0
        self.active = False

    def step(self, dt: float, inputs: VehicleInputs) -> None:
        """Advance by ``dt`` s with the inputs held to first order over the step."""
        if not self.active:
            return
        if self.kernel is not None:
            self.kernel.step_inputs(inputs, dt)
            return
        u0, udot, _ = inputs.surface()
        self.state[:] = self.integrate(self.state, float(u0[0]), float(udot[0]), dt)

    def integrate(self, y: np.ndarray, u0: float, udot: float, dt: float) -> np.ndarray:
        """The state ``dt`` s after ``y`` on the surface u0 + u̇·τ (m, m/s), exactly.

        The step runs in the mode it starts in; if the mode at its end differs, the last
        grid instant (dt/2^30) still in that mode is found by bisection, the mode changes one
        grid unit later and the rest of the step runs in the other mode (at most 8 changes:
        after that, chatter, the step finishes in the mode it is in).
        """
        maps = self.maps(dt)
        unit = dt / GRID
        done = 0  # grid units of the step integrated so far
        mode = int(self._in_contact(y, u0, udot))
        for switches in range(9):
            y_end = self._advance(maps, y, u0, udot, mode, done, GRID - done, unit)
            if switches == 8 or int(self._in_contact(y_end, u0 + udot * dt, udot)) == mode:
                return y_end
            # the largest grid instant before the end still in this mode, binary digit by
            # binary digit from the state at ``done``
            for j in range(1, LEVELS + 1):
                size = GRID >> j
                if done + size < GRID:
                    u, u_next = u0 + udot * (done * unit), u0 + udot * ((done + size) * unit)
                    trial = maps[mode, j] @ np.array([*y, u, udot, 1.0])
                    if int(self._in_contact(trial, u_next, udot)) == mode:
                        y, done = trial, done + size
            y = maps[mode, LEVELS] @ np.array([*y, u0 + udot * (done * unit), udot, 1.0])
            done += 1
            mode = 1 - mode
        return y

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
        """Restore what ``get_state`` returned (in place: the compiled step keeps a pointer)."""
        self.state[:] = state["state"]
        self.active = bool(state["active"])

    def params_dict(self) -> dict[str, float]:
        """Parameters as a plain dict (for logs and manifests)."""
        return asdict(self.p)
