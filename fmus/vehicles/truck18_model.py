"""The paper's 18-DOF three-dimensional truck: equations of motion, integration, equilibrium.

Owns the physics of the Truck18 FMU: body x, y, z, roll, pitch, yaw and per-wheel x, y, z;
linear suspensions (eq. 7–14, kinematics re-derived), radial tyre force over the contact patch
with lift-off (eq. 1–2), Gim & Nikravesh lateral and longitudinal tyre forces (eq. 4, 6), the
random "S"-shaped path (eq. 5). The derivation, the departures from the printed equations and
the sources of the parameters the paper omits are in docs/vehicles.md. No FMI here.

The default integrator (ETD2, ``step``) also runs compiled (``truck18_kernel.c``, bound in
``truck18_kernel.py``) on the same state array, equal to this code to round-off; this code
is the definition. The propagators (scipy expm) and the S path's draws stay here.

Coordinates and signs
---------------------
x forward, y left, z up; small rotations about +x (roll φ, left side up), +y (pitch θ, nose
down) and +z (yaw ψ, nose left). The generalised coordinates, in this order, are
``[x_t, y_t, z_t, φ_t, θ_t, ψ_t, x_a1..x_a4, y_a1..y_a4, z_a1..z_a4]`` (m, rad), displacements
from the static equilibrium on a level road at height 0, moving with the nominal motion (front
axle at the input x, speed v). Wheels: 1 front-left, 2 front-right, 3 rear-left, 4 rear-right.
Forces returned to the deck: Fz + down (compressive tyre load), Fy, Fx + along y, x.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq

from fmus.vehicles.contact import VehicleInputs, check_parameters, ramp_equilibrium
from fmus.vehicles.truck18_kernel import STATE_SIZE, Truck18Kernel
from fmus.vehicles.tyre import (
    lateral_force,
    longitudinal_force,
    patch_geometry,
    radial_patch_force,
)

G = 9.81  # m/s²
N_DOF = 18
IX, IY, IZ, IROLL, IPITCH, IYAW = range(6)
WX = slice(6, 10)
WY = slice(10, 14)
WZ = slice(14, 18)
_LEFT = np.array([0, 0, 2, 2])  # wheel of the same axle on the left, for each wheel
_RIGHT = np.array([1, 1, 3, 3])


@dataclass(frozen=True)
class Truck18Params:
    """Parameters of the 18-DOF truck (SI). Defaults: table 3 plus documented assumptions.

    Per-axle values ``*_front`` apply to wheels 1–2, ``*_rear`` to wheels 3–4; suspension and
    tyre values are per wheel. The sources of every default are in docs/vehicles.md;
    "assumed" marks a value the paper does not give.
    """

    m_t: float = 26_745.0  # body mass, kg (table 3)
    I_roll: float = 67_656.0  # body roll inertia about x, kg m² (table 3, I_xt)
    I_pitch: float = 162_650.0  # body pitch inertia about y, kg m² (table 3, "I_zt")
    I_yaw: float = 123_979.0  # body yaw inertia about z, kg m² (assumed: box body, W 2.5 m)
    m_axle_front: float = 1513.0  # kg (table 3)
    m_axle_rear: float = 2674.0  # kg (table 3)
    I_axle_front: float = 2360.0  # axle roll inertia, kg m² (table 3)
    I_axle_rear: float = 2360.0  # kg m² (table 3)
    k_sz_front: float = 252_604.0  # vertical suspension, N/m per wheel (table 3)
    c_sz_front: float = 2490.0  # N s/m (table 3)
    k_sz_rear: float = 1_806_172.0  # N/m (table 3)
    c_sz_rear: float = 7982.0  # N s/m (table 3)
    k_sy_front: float = 252_604.0  # lateral suspension (assumed = vertical, table 3's labels)
    c_sy_front: float = 2490.0
    k_sy_rear: float = 1_806_172.0
    c_sy_rear: float = 7982.0
    k_sx_front: float = 252_604.0  # longitudinal suspension (assumed = vertical)
    c_sx_front: float = 2490.0
    k_sx_rear: float = 1_806_172.0
    c_sx_rear: float = 7982.0
    k_tz: float = 276_770.0  # tyre radial stiffness, N/m (table 3)
    c_tz: float = 1990.0  # tyre radial damping, N s/m (table 3)
    k_ty: float = 276_770.0  # tyre lateral stiffness, N/m (assumed = radial)
    c_ty: float = 1990.0  # tyre lateral damping, N s/m (assumed = radial)
    patch_length: float = 0.345  # m (table 3)
    patch_width: float = 0.240  # m (table 3; no lateral patch integration, kept for record)
    tyre_radius: float = 0.52  # unloaded radius, m (assumed: 295/80R22.5, 11R22.5)
    n_patch: int = 10  # integration points over the patch
    l1: float = 3.73  # front axle to body centre of mass, m (table 3)
    l2: float = 1.12  # body centre of mass to rear axle, m (table 3)
    s1: float = 2.40  # front track width, m (table 3)
    s2: float = 2.40  # rear track width, m (table 3)
    h1: float = 1.0  # centre of mass above the suspension attachment, m (assumed)
    C_alpha_front: float = 2.6e5  # cornering stiffness, N/rad per wheel (assumed)
    C_alpha_rear: float = 7.8e5
    C_gamma_front: float = 1.7e4  # camber stiffness, N/rad (assumed)
    C_gamma_rear: float = 5.2e4
    C_s_front: float = 3.8e5  # longitudinal slip stiffness, N (assumed)
    C_s_rear: float = 1.14e6
    mu_x: float = 0.7  # tyre-road friction, longitudinal (assumed)
    mu_y: float = 0.7  # lateral (assumed)
    alpha_max: float = np.deg2rad(10.0)  # slip-angle range, rad (paper, after Gim)
    gamma_max: float = np.deg2rad(8.0)  # camber range, rad (paper)
    A_s_min: float = 2.5e-3  # "S" path amplitude range, m (paper, after Fujii)
    A_s_max: float = 5.0e-3
    l_s_min: float = 6.65  # "S" path wavelength range, m (paper)
    l_s_max: float = 10.0
    seed: int = 1  # seed of the "S" path draw
    v_min: float = 1.0  # speed below which slips are computed as at v_min, m/s (assumed)
    g: float = G

    def check(self, component: str = "Truck18") -> None:
        """Raise ValueError naming the first parameter that is NaN, infinite or out of range."""
        values = asdict(self)
        positive = [
            "m_t", "I_roll", "I_pitch", "I_yaw", "m_axle_front", "m_axle_rear",
            "I_axle_front", "I_axle_rear", "k_sz_front", "k_sz_rear", "k_sy_front",
            "k_sy_rear", "k_sx_front", "k_sx_rear", "k_tz", "k_ty", "patch_length",
            "patch_width", "tyre_radius", "l1", "l2", "s1", "s2", "mu_x", "mu_y",
            "alpha_max", "gamma_max", "l_s_min", "l_s_max", "v_min", "g", "n_patch",
        ]  # fmt: skip
        non_negative = [
            "c_sz_front", "c_sz_rear", "c_sy_front", "c_sy_rear", "c_sx_front", "c_sx_rear",
            "c_tz", "c_ty", "h1", "C_alpha_front", "C_alpha_rear", "C_gamma_front",
            "C_gamma_rear", "C_s_front", "C_s_rear", "A_s_min", "A_s_max",
        ]  # fmt: skip
        check_parameters(
            component,
            positive={k: values[k] for k in positive},
            non_negative={k: values[k] for k in non_negative},
        )
        if self.tyre_radius <= 0.5 * self.patch_length:
            raise ValueError(
                f"{component}: parameter tyre_radius = {self.tyre_radius!r} must exceed "
                f"patch_length/2 = {0.5 * self.patch_length!r}"
            )
        if self.A_s_min > self.A_s_max or self.l_s_min > self.l_s_max:
            raise ValueError(
                f"{component}: S-path ranges need A_s_min <= A_s_max and l_s_min <= l_s_max "
                f"(got A_s {self.A_s_min!r}..{self.A_s_max!r}, l_s {self.l_s_min!r}.."
                f"{self.l_s_max!r})"
            )
        if int(self.n_patch) != self.n_patch:
            raise ValueError(f"{component}: parameter n_patch = {self.n_patch!r} is not integer")

    @classmethod
    def names(cls) -> list[str]:
        """Parameter names in declaration order."""
        return [f.name for f in fields(cls)]


def _per_wheel(front: float, rear: float) -> np.ndarray:
    return np.array([front, front, rear, rear], dtype=float)


#: the ETD2 propagators of every (parameters but the seed, sub-step, speed grid point) used in
#: this process (one 108 x 108 matrix exponential each)
_PROPAGATORS: dict[tuple[Any, float, float], tuple[np.ndarray, ...]] = {}


class Truck18Model:
    """18-DOF truck integrated over a communication step (see ``step``).

    Parameters
    ----------
    params : Truck18Params
        Checked on construction (ValueError on a bad value).
    component : str
        Name used in error messages.
    method : {"etd2", "rk4"}
        Exponential integrator (default) or classical Runge–Kutta, for cross-checks.
    compiled : bool
        Step (ETD2) with the compiled kernel when it is available (else the numpy code).

    Notes
    -----
    The evolving state lives in one array, updated in place (the kernel holds a pointer):
    ``q``, ``qd`` (18 each), the deck's lateral displacement of the last step and its rate
    (4 each), whether that displacement is known, and the S path (amplitude, wavelength,
    phase).
    """

    n_wheels = 4

    def __init__(
        self,
        params: Truck18Params,
        component: str = "Truck18",
        method: str = "etd2",
        compiled: bool = True,
    ) -> None:
        params.check(component)
        if method not in ("etd2", "rk4"):
            raise ValueError(f"{component}: integration method {method!r} is not etd2 or rk4")
        self.method = method
        p = self.p = params
        self.component = component
        self.a = np.array([p.l1, p.l1, -p.l2, -p.l2])  # ahead of the centre of mass, m
        self.b = np.array([p.s1, -p.s1, p.s2, -p.s2]) / 2.0  # left of the centreline, m
        self.wheel_offsets = np.array([0.0, 0.0, p.l1 + p.l2, p.l1 + p.l2])
        self.wheel_lateral = self.b.copy()
        self.m_wheel = _per_wheel(p.m_axle_front, p.m_axle_rear) / 2.0
        self.track = _per_wheel(p.s1, p.s2)
        self._build_matrices()
        self._build_tyres()
        # q, qd, deck_v of the last step, its rate, known (0/1), S path: the C t18_state
        self._state = np.zeros(STATE_SIZE)
        self._q, self._qd = self._state[0:N_DOF], self._state[N_DOF : 2 * N_DOF]
        self._deck_v_prev, self._deck_vdot = self._state[36:40], self._state[40:44]
        self._rng = np.random.default_rng(int(p.seed))
        self._draw_s_path()
        self.active = False
        self._substep_cache: dict[tuple[float, float], int] = {}
        # the trucks of a traffic stream share propagators: they differ by their S path only
        self._matrices_key = replace(params, seed=0)
        self.last_acceleration = np.zeros(N_DOF)
        self.last_contact = np.zeros(4)
        kernel = Truck18Kernel(self) if compiled and method == "etd2" else None
        reason = "compiled=False" if compiled is False else f"method={method!r}"
        self.kernel_reason = reason if kernel is None else kernel.reason
        self.kernel = kernel if kernel is not None and kernel.available else None

    # ------------------------------------------------------------------ state views
    @property
    def q(self) -> np.ndarray:
        """Generalised displacements, m and rad (a view of the state: assign in place)."""
        return self._q

    @q.setter
    def q(self, value: np.ndarray) -> None:
        self._q[:] = value

    @property
    def qd(self) -> np.ndarray:
        """Generalised velocities, m/s and rad/s (a view of the state)."""
        return self._qd

    @qd.setter
    def qd(self, value: np.ndarray) -> None:
        self._qd[:] = value

    @property
    def s_amplitude(self) -> float:
        """Amplitude of this vehicle's S path, m."""
        return float(self._state[45])

    @property
    def s_wavelength(self) -> float:
        """Wavelength of this vehicle's S path, m."""
        return float(self._state[46])

    @property
    def s_phase(self) -> float:
        """Phase of this vehicle's S path, rad."""
        return float(self._state[47])

    # ------------------------------------------------------------------ assembly
    def _build_matrices(self) -> None:
        """Mass matrix and the suspension's stiffness and damping, from the spring kinematics.

        Each suspension spring's extension is a row of G acting on q (small rotations); with
        forces k·(G q) the Lagrangian gives the symmetric K_s = Gᵀ diag(k) G (docs/vehicles.md).
        """
        p = self.p
        g = np.zeros((12, N_DOF))
        for i in range(4):
            a, b = self.a[i], self.b[i]
            # vertical: body point (a, b) moves z_t + b φ − a θ; the wheel z_ai
            g[i, [IZ, IROLL, IPITCH, 14 + i]] = [1.0, b, -a, -1.0]
            # lateral at height −h1: y_t + a ψ + h1 φ; the wheel y_ai
            g[4 + i, [IY, IYAW, IROLL, 10 + i]] = [1.0, a, p.h1, -1.0]
            # longitudinal at height −h1: x_t − h1 θ − b ψ; the wheel x_ai
            g[8 + i, [IX, IPITCH, IYAW, 6 + i]] = [1.0, -p.h1, -b, -1.0]
        k = np.concatenate(
            [
                _per_wheel(p.k_sz_front, p.k_sz_rear),
                _per_wheel(p.k_sy_front, p.k_sy_rear),
                _per_wheel(p.k_sx_front, p.k_sx_rear),
            ]
        )
        c = np.concatenate(
            [
                _per_wheel(p.c_sz_front, p.c_sz_rear),
                _per_wheel(p.c_sy_front, p.c_sy_rear),
                _per_wheel(p.c_sx_front, p.c_sx_rear),
            ]
        )
        self.spring_map = g
        self.k_susp = g.T @ (k[:, None] * g)
        self.c_susp = g.T @ (c[:, None] * g)
        m = np.zeros((N_DOF, N_DOF))
        m[[IX, IY, IZ], [IX, IY, IZ]] = p.m_t
        m[IROLL, IROLL], m[IPITCH, IPITCH], m[IYAW, IYAW] = p.I_roll, p.I_pitch, p.I_yaw
        m[WX, WX] = np.diag(self.m_wheel)
        m[WY, WY] = np.diag(self.m_wheel)
        # A rigid axle of mass m and roll inertia I on two vertical wheel coordinates z_L, z_R
        # at ±s/2: kinetic energy ½ m ((ż_L + ż_R)/2)² + ½ I ((ż_L − ż_R)/s)².
        for left, mass, inertia, s in (
            (14, p.m_axle_front, p.I_axle_front, p.s1),
            (16, p.m_axle_rear, p.I_axle_rear, p.s2),
        ):
            diag, off = mass / 4.0 + inertia / s**2, mass / 4.0 - inertia / s**2
            m[left : left + 2, left : left + 2] = [[diag, off], [off, diag]]
        self.mass = m
        self.mass_inv = np.linalg.inv(m)

    def _build_tyres(self) -> None:
        """Static wheel loads (lever arms) and the static compression profile of each patch."""
        p = self.p
        wheelbase = p.l1 + p.l2
        # Body weight to the axles by the lever arms, half per side; plus half the axle.
        body_share = p.m_t * p.g * np.array([p.l2, p.l2, p.l1, p.l1]) / (2.0 * wheelbase)
        self.static_load = body_share + self.m_wheel * p.g  # N per wheel
        self.xi, self.weight, drop, self.cos_theta = patch_geometry(
            p.tyre_radius, p.patch_length, int(p.n_patch)
        )
        self.k_len = np.full(4, p.k_tz / p.patch_length)
        self.c_len = np.full(4, p.c_tz / p.patch_length)
        zeros = np.zeros(4)
        profile = np.zeros((4, len(self.xi)))
        for i in range(4):
            # the uniform part Δ_s of the static compression that carries the static load
            def excess(delta: float, i: int = i) -> float:
                d = np.full((1, len(self.xi)), delta) - drop
                f, _ = radial_patch_force(
                    zeros[:1],
                    zeros[:1],
                    zeros[:1],
                    d,
                    self.xi,
                    self.weight,
                    self.cos_theta,
                    self.k_len[:1],
                    self.c_len[:1],
                )
                return float(f[0]) - self.static_load[i]

            hi = self.static_load[i] / p.k_tz + drop.max() + 1.0
            profile[i] = brentq(excess, 0.0, hi, xtol=1e-14) - drop
        self.static_profile = profile
        self.c_alpha = _per_wheel(p.C_alpha_front, p.C_alpha_rear)
        self.c_gamma = _per_wheel(p.C_gamma_front, p.C_gamma_rear)
        self.c_slip = _per_wheel(p.C_s_front, p.C_s_rear)

    def _draw_s_path(self) -> None:
        """Draw the "S" path of the next vehicle (eq. 5), uniform within the paper's ranges.

        One path per vehicle, followed by every wheel at its own road position. A slot that
        is reused by the traffic draws a new path for each vehicle, from one seeded stream.
        """
        p = self.p
        self._state[45] = self._rng.uniform(p.A_s_min, p.A_s_max)
        self._state[46] = self._rng.uniform(p.l_s_min, p.l_s_max)
        self._state[47] = self._rng.uniform(0.0, 2.0 * np.pi)

    # ------------------------------------------------------------------ forces
    def s_path(self, x: np.ndarray, v: float) -> tuple[np.ndarray, np.ndarray]:
        """Lateral offset (m) and its time derivative (m/s) of the "S" path at road positions x."""
        k = 2.0 * np.pi / self.s_wavelength
        arg = k * x + self.s_phase
        return self.s_amplitude * np.sin(arg), self.s_amplitude * k * v * np.cos(arg)

    def _forces(self, q: np.ndarray, qd: np.ndarray, ctx: tuple, tau: float):
        """Generalised force vector (N, N m) and the tyre forces on the ground at time τ."""
        u0, udot, slope, yg0, ygdot, ybdot, inv_v = ctx
        p = self.p
        u = u0 + udot * tau
        za = q[WZ]
        fz, contact = radial_patch_force(
            u - za, udot - qd[WZ], slope, self.static_profile, self.xi, self.weight,
            self.cos_theta, self.k_len, self.c_len,
        )  # fmt: skip
        # lateral tyre spring (eq. 4d) between the wheel and the ground point of the S path
        stretch = q[WY] - (yg0 + ygdot * tau)
        f_spring = -contact * (p.k_ty * stretch + p.c_ty * (qd[WY] - ygdot))
        alpha = np.arctan((qd[WY] - ybdot) * inv_v) - q[IYAW]
        rel = za - u  # the axle's lean relative to the road surface is its camber
        camber = (rel[_LEFT] - rel[_RIGHT]) / self.track
        f_slip = lateral_force(
            alpha, camber, fz, self.c_alpha, self.c_gamma, p.mu_y, p.alpha_max, p.gamma_max
        )
        fy = f_spring + f_slip
        fx = longitudinal_force(qd[WX] * inv_v, fz, self.c_slip, p.mu_x)
        f = -(self.k_susp @ q) - (self.c_susp @ qd)
        f[WZ] += fz - self.static_load
        f[WY] += fy
        f[WX] += fx
        return f, fz, fy, fx, contact

    def _context(self, inputs: VehicleInputs) -> tuple:
        """Inputs of one step, held to first order in time (τ from the step's start).

        The ground point of the lateral tyre spring, y_b + y_s, is linear in τ too: over 1 ms
        the S path's curvature moves it by ½·A·(2π/l_s)²·v²·τ² < 1e-6 m.
        """
        u, udot, slope = inputs.surface()
        v = float(inputs.v)
        yp, ypd = self.s_path(inputs.x - self.wheel_offsets, v)
        yb = inputs.deck_v.astype(float)
        ybdot = self._deck_vdot.copy()
        return (u, udot, slope, yb + yp, ybdot + ypd, ybdot, 1.0 / max(v, self.p.v_min))

    def accelerations(
        self, q: np.ndarray, qd: np.ndarray, inputs: VehicleInputs, tau: float = 0.0
    ) -> np.ndarray:
        """Generalised accelerations q'' (m/s², rad/s²) for the given state and inputs."""
        f = self._forces(q, qd, self._context(inputs), tau)[0]
        return self.mass_inv @ f

    # ------------------------------------------------------------------ linearisation
    def linear_matrices(self, v: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, C, K) of the model linearised about static equilibrium at speed v, full contact.

        K holds the suspension, the tyres' radial and lateral springs and the slip-angle
        couplings (−C_α to yaw, camber); C the dampers and the slip damping C_α/v, C_s/v
        (from F ≈ −C·S at small slip). Not symmetric in general (slip forces).
        """
        p = self.p
        v_eff = max(v, p.v_min)
        k = self.k_susp.copy()
        c = self.c_susp.copy()
        iz, iy, ix = np.arange(14, 18), np.arange(10, 14), np.arange(6, 10)
        k[iz, iz] += p.k_tz
        c[iz, iz] += p.c_tz
        k[iy, iy] += p.k_ty
        c[iy, iy] += p.c_ty + self.c_alpha / v_eff
        k[iy, IYAW] -= self.c_alpha  # F_yα ≈ −C_α (ẏ/v − ψ)
        for i in range(4):
            left, right = (14, 15) if i < 2 else (16, 17)
            k[10 + i, left] += self.c_gamma[i] / self.track[i]  # F_yγ ≈ −C_γ γ
            k[10 + i, right] -= self.c_gamma[i] / self.track[i]
        c[ix, ix] += self.c_slip / v_eff
        return self.mass.copy(), c, k

    def natural_frequencies(self) -> np.ndarray:
        """Undamped natural frequencies, Hz, ascending, of suspension plus tyre springs.

        The slip forces (velocity-dependent, non-conservative) are left out; the longitudinal
        rigid-body mode (no longitudinal spring to the ground) appears as 0 Hz.
        """
        p = self.p
        k = self.k_susp.copy()
        k[np.arange(14, 18), np.arange(14, 18)] += p.k_tz
        k[np.arange(10, 14), np.arange(10, 14)] += p.k_ty
        lam = np.linalg.eigvals(np.linalg.solve(self.mass, k)).real
        return np.sort(np.sqrt(np.clip(lam, 0.0, None))) / (2.0 * np.pi)

    def _first_order(self, v: float) -> np.ndarray:
        """A of y' = A y (y = [q, q']) for the model linearised at speed v (§3.8 of the docs)."""
        m, c, k = self.linear_matrices(v)
        a = np.zeros((2 * N_DOF, 2 * N_DOF))
        a[:N_DOF, N_DOF:] = np.eye(N_DOF)
        a[N_DOF:, :N_DOF] = -self.mass_inv @ k
        a[N_DOF:, N_DOF:] = -self.mass_inv @ c
        return a

    @staticmethod
    def _speed_grid(v: float, v_min: float, ratio: float) -> float:
        """v rounded to a geometric grid v_min·ratio^k, so that matrices can be cached."""
        v_eff = max(v, v_min)
        return v_min * ratio ** round(np.log(v_eff / v_min) / np.log(ratio))

    def substeps(self, dt: float, v: float) -> int:
        """Sub-steps per communication step.

        RK4: |λ|·h <= 0.5 for the spectral radius of the linearised system. Exponential
        (ETD2RK): the linear part is exact, so only what is treated explicitly counts: the
        tyre's terms, which lift-off and saturation switch off, must satisfy ρ·h <= 0.5 with
        ρ the largest of their rates (√(k/m), c/m, C_α/(v m), C_s/(v m)). Both take λ at the
        lower end of the speed's octave: the slip damping C/v stiffens the model at low speed.
        """
        p = self.p
        v_low = max(p.v_min, 2.0 ** np.floor(np.log2(max(v, 1e-9))))
        key = (dt, v_low)
        n = self._substep_cache.get(key)
        if n is None:
            if self.method == "rk4":
                rho = float(np.abs(np.linalg.eigvals(self._first_order(v_low))).max())
            else:
                m = self.m_wheel
                rho = float(
                    np.max(
                        [
                            np.sqrt(p.k_tz / m), np.sqrt(p.k_ty / m), p.c_tz / m,
                            (p.c_ty + self.c_alpha / v_low) / m, self.c_slip / (v_low * m),
                        ]
                    )
                )  # fmt: skip
            n = max(1, int(np.ceil(dt * rho / 0.5)))
            self._substep_cache[key] = n
        return n

    def _propagators(self, h: float, v: float) -> tuple[np.ndarray, ...]:
        """(A, e^{Ah}, h φ1(Ah), h² φ2(Ah)) at v on a 5 % speed grid, from one block expm."""
        v_ref = self._speed_grid(v, self.p.v_min, 1.05)
        key = (self._matrices_key, h, v_ref)
        hit = _PROPAGATORS.get(key)
        if hit is None:
            a = self._first_order(v_ref)
            n = 2 * N_DOF
            block = np.zeros((3 * n, 3 * n))
            block[:n, :n] = a
            block[:n, n : 2 * n] = np.eye(n)
            block[n : 2 * n, 2 * n :] = np.eye(n)
            e = expm(block * h)
            # contiguous copies: the kernel reads them as plain row-major arrays
            hit = (a, *(np.ascontiguousarray(e[:n, k * n : (k + 1) * n]) for k in range(3)))
            if len(_PROPAGATORS) >= 1024:
                _PROPAGATORS.clear()
            _PROPAGATORS[key] = hit
        return hit

    # ------------------------------------------------------------------ life cycle
    def activate(self, inputs: VehicleInputs) -> None:
        """Start at static equilibrium on the surface under the wheels, moving with it."""
        self._deck_v_prev[:] = inputs.deck_v
        self._state[44] = 1.0  # the deck's lateral displacement is known from here on
        self._deck_vdot[:] = 0.0
        m, c, k = self.linear_matrices(inputs.v)
        ctx = self._context(inputs)
        zero = np.zeros(N_DOF)
        f0 = self._forces(zero, zero, ctx, 0.0)[0]
        # the generalised load grows as the wheels run along the surface: dF/dt, one-sided
        h = 1e-4
        fdot = (self._forces(zero, zero, ctx, h)[0] - f0) / h
        self.q[:], self.qd[:] = ramp_equilibrium(k, c, f0, fdot)
        self.active = True

    def deactivate(self) -> None:
        """Off the road: zero loads, state at rest in static equilibrium."""
        self._state[:45] = 0.0  # q, qd, the deck's lateral motion: unknown until activated
        self.active = False
        self._draw_s_path()

    def step(self, dt: float, inputs: VehicleInputs) -> None:
        """Advance by ``dt`` s with the inputs held to first order over the step.

        Default ``method="etd2"``: exponential time differencing (Cox & Matthews' ETD2RK). The
        model is split into its linearisation A y (§3.8 of the docs, at v on a 5 % grid) and
        the remainder N(y, τ) = y' − A y (inputs, lift-off, tyre saturation, the speed's
        rounding); the linear part is integrated exactly, the remainder to second order:

            a = e^{Ah} y + h φ1(Ah) N(y, 0),   y+ = a + h φ2(Ah) (N(a, h) − N(y, 0)),

        two force evaluations per sub-step, exact when N is linear in time (a surface rising
        at a constant rate). ``method="rk4"``: classical Runge–Kutta, four evaluations.
        """
        if not self.active:
            return
        if self.kernel is not None:
            self.kernel.step_inputs(inputs, dt)
            return
        ctx = self._context(inputs)
        n = self.substeps(dt, inputs.v)
        h = dt / n
        if self.method == "rk4":
            self._rk4(ctx, h, n)
        else:
            a, phi0, phi1, phi2 = self._propagators(h, inputs.v)
            y = np.concatenate([self.q, self.qd])
            tau = 0.0
            for _ in range(n):
                n0 = self._derivative(y, ctx, tau) - a @ y
                mid = phi0 @ y + phi1 @ n0
                n1 = self._derivative(mid, ctx, tau + h) - a @ mid
                y = mid + phi2 @ (n1 - n0) / h
                tau += h
            self.q[:], self.qd[:] = y[:N_DOF], y[N_DOF:]
        # deck lateral velocity for the next step, by backward difference of the inputs
        dv = inputs.deck_v.astype(float)
        if self._state[44]:
            self._deck_vdot[:] = (dv - self._deck_v_prev) / dt
        self._deck_v_prev[:] = dv
        self._state[44] = 1.0

    def _derivative(self, y: np.ndarray, ctx: tuple, tau: float) -> np.ndarray:
        q, qd = y[:N_DOF], y[N_DOF:]
        return np.concatenate([qd, self.mass_inv @ self._forces(q, qd, ctx, tau)[0]])

    def _rk4(self, ctx: tuple, h: float, n: int) -> None:
        q, qd = self.q, self.qd
        minv = self.mass_inv
        forces = self._forces
        tau = 0.0
        for _ in range(n):
            a1 = minv @ forces(q, qd, ctx, tau)[0]
            q2, qd2 = q + 0.5 * h * qd, qd + 0.5 * h * a1
            a2 = minv @ forces(q2, qd2, ctx, tau + 0.5 * h)[0]
            q3, qd3 = q + 0.5 * h * qd2, qd + 0.5 * h * a2
            a3 = minv @ forces(q3, qd3, ctx, tau + 0.5 * h)[0]
            q4, qd4 = q + h * qd3, qd + h * a3
            a4 = minv @ forces(q4, qd4, ctx, tau + h)[0]
            q = q + h / 6.0 * (qd + 2.0 * qd2 + 2.0 * qd3 + qd4)
            qd = qd + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            tau += h
        self.q[:], self.qd[:] = q, qd

    def contact_forces(self, inputs: VehicleInputs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Fz, Fy, Fx), N, the wheels put on the deck now (Fz + down); zeros if inactive."""
        if not self.active:
            z = np.zeros(4)
            self.last_acceleration, self.last_contact = np.zeros(N_DOF), z.copy()
            return z, z.copy(), z.copy()
        f, fz, fy, fx, contact = self._forces(self.q, self.qd, self._context(inputs), 0.0)
        # kept for the adapter's outputs, so that one evaluation serves them all
        self.last_acceleration, self.last_contact = self.mass_inv @ f, contact
        return fz, -fy, -fx

    def contact_points(self, inputs: VehicleInputs) -> tuple[np.ndarray, np.ndarray]:
        """Road coordinates (x, y), m, of the four contact points (the S path included)."""
        xw = inputs.x - self.wheel_offsets
        yp, _ = self.s_path(xw, inputs.v)
        return xw + self.q[WX], inputs.y + self.b + yp

    def suspension_extension(self) -> np.ndarray:
        """Vertical suspension extensions from static, m (+ when the body rises), per wheel."""
        return self.spring_map[:4] @ self.q

    def get_state(self) -> dict:
        """Everything that evolves, for FMU get/set state."""
        return {
            "state": self._state.copy(),  # q, qd, deck motion, S path
            "active": self.active,
            "rng": self._rng.bit_generator.state,
        }

    def set_state(self, state: dict) -> None:
        """Restore what ``get_state`` returned (in place: the kernel keeps its pointer)."""
        self._state[:] = state["state"]
        self.active = bool(state["active"])
        self._rng.bit_generator.state = state["rng"]
