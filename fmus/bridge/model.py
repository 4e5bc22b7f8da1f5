"""Bridge physics: a 3D spine-beam FE model, its modes, and a modal time integrator.

This file owns the deck dynamics of the VBI toolkit (docs/bridge.md has the derivations):

- ``BridgeParams``: section, material, supports, damping and mode cut-off, with the checks;
- ``assemble``: 12-DOF beam elements along x (axial, torsion, vertical and lateral bending,
  consistent mass with rotary and torsional inertia) on any list of spans;
- ``BridgeModel``: modal superposition in Newmark average-acceleration form, with the
  mode-acceleration static correction, u = Phi q + (K^-1 F - Phi Omega^-2 Phi^T F), so that a
  crawling load reproduces the exact static solution of the full stiffness matrix; or, from
  imported modal data (``modal_csv.py``), plain modal superposition.

Axes and signs follow docs/conventions.md: x along the deck (0 at the first abutment), y to the
left, z up; displacements are positive along the axes. Node DOFs are (u, v, w, theta_x,
theta_y, theta_z), rotations right-handed, so theta_y = -dw/dx and theta_z = +dv/dx. A contact
force Fz > 0 pushes the deck down; Fy > 0 pushes it to +y and acts at the deck centroid (no
torsion from Fy). The deck's vertical displacement at (x, y) is w(x) + y * theta_x(x): a
right-handed twist lifts the left (+y) edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from fmus.common.arrays import clip

COMPONENT = "Bridge"
NDOF_NODE = 6
U, V, W, TX, TY, TZ = range(NDOF_NODE)
#: restraint letters of a support code and the node DOF each one fixes
RESTRAINT_DOF = {"x": U, "y": V, "z": W, "t": TX}
FREE_SUPPORT = "-"
KINDS = ("axial", "lateral", "vertical", "torsional")

FIVE_SPAN_SPANS = (55.0, 70.0, 90.0, 80.0, 55.0)
#: Section and mass of the assumed 1980 box girder: ``section.five_span_box()`` rounded to
#: 6 significant digits (tests/unit/test_bridge_params.py checks the two agree).
FIVE_SPAN_SECTION = {
    "E": 3.25e10,
    "G": 1.3e10,
    "A": 6.79,
    "Iy": 13.0645,
    "Iz": 46.8652,
    "J": 23.3426,
    "m": 21374.0,
    "Im": 217724.0,
}


@dataclass(frozen=True)
class BridgeParams:
    """Everything that defines the bridge model; defaults are the paper's 5-span bridge.

    Parameters
    ----------
    spans : tuple of float
        Span lengths from the first abutment, m.
    E, G : float
        Young's and shear moduli, Pa.
    A : float
        Section area (axial stiffness EA; rotary inertia radius sqrt(I/A)), m^2.
    Iy, Iz : float
        Second moments for vertical bending (about y) and lateral bending (about z), m^4.
    J : float
        St Venant torsion constant, m^4.
    m : float
        Mass per unit length, kg/m (structure and superimposed mass).
    Im : float
        Torsional mass moment of inertia per unit length about the x axis, kg*m^2/m.
    rotary_inertia : bool
        Include the rotary inertia of bending, m*I/A per unit length.
    element_size : float
        Largest element length, m; each span gets an even number of equal elements, so that
        every mid-span is a node.
    supports : str
        Comma-separated restraint codes, one per support from x = 0: letters ``x`` (longitudinal),
        ``y`` (lateral), ``z`` (vertical), ``t`` (torsion), or ``-`` for none. Empty: ``yzt``
        everywhere plus ``x`` at the support nearest the middle of the bridge.
    damping : str
        ``"modal"`` (ratio ``zeta`` in every mode) or ``"rayleigh"`` (C = a0 M + a1 K with
        ratio ``zeta`` at ``rayleigh_f1`` and ``rayleigh_f2``).
    zeta : float
        Damping ratio, 1 (default 0.02, see docs/bridge.md).
    rayleigh_f1, rayleigh_f2 : float
        Rayleigh anchor frequencies, Hz; 0 means the lowest / highest kept mode.
    f_cut : float
        Keep the modes below this frequency, Hz (0: no frequency limit).
    n_modes_max : int
        Keep at most this many modes (0: no count limit).
    static_correction : bool
        Add the mode-acceleration correction (FE model only). Off, the response is the
        truncated modal sum (for studying the truncation error).
    """

    spans: tuple[float, ...] = FIVE_SPAN_SPANS
    E: float = FIVE_SPAN_SECTION["E"]
    G: float = FIVE_SPAN_SECTION["G"]
    A: float = FIVE_SPAN_SECTION["A"]
    Iy: float = FIVE_SPAN_SECTION["Iy"]
    Iz: float = FIVE_SPAN_SECTION["Iz"]
    J: float = FIVE_SPAN_SECTION["J"]
    m: float = FIVE_SPAN_SECTION["m"]
    Im: float = FIVE_SPAN_SECTION["Im"]
    rotary_inertia: bool = True
    element_size: float = 2.0
    supports: str = ""
    damping: str = "modal"
    zeta: float = 0.02
    rayleigh_f1: float = 0.0
    rayleigh_f2: float = 0.0
    f_cut: float = 30.0
    n_modes_max: int = 0
    static_correction: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "spans", tuple(float(s) for s in np.atleast_1d(self.spans)))
        for name, value in vars(self).items():  # numpy scalars print as np.float64(...)
            if isinstance(value, np.floating | np.integer | np.bool_):
                object.__setattr__(self, name, value.item())

    @property
    def length(self) -> float:
        """Total deck length, m."""
        return float(sum(self.spans))

    @property
    def support_x(self) -> np.ndarray:
        """Positions of the supports (abutments and piers), m."""
        return np.concatenate([[0.0], np.cumsum(self.spans)])

    def support_codes(self) -> list[str]:
        """The restraint code of every support, defaults filled in."""
        n_sup = len(self.spans) + 1
        if not self.supports.strip():
            middle = int(np.argmin(np.abs(self.support_x - self.length / 2)))
            return ["xyzt" if s == middle else "yzt" for s in range(n_sup)]
        return [c.strip().lower() for c in self.supports.split(",")]

    def check(self) -> None:
        """Raise ValueError naming the first bad parameter."""
        if len(self.spans) == 0:
            raise ValueError(f"{COMPONENT}: spans is empty; give at least one span length (m)")
        for j, s in enumerate(self.spans):
            if not (math.isfinite(s) and s > 0):
                raise ValueError(f"{COMPONENT}: span {j + 1} length = {s!r} m must be > 0")
        units = {"E": "Pa", "G": "Pa", "A": "m2", "Iy": "m4", "Iz": "m4", "J": "m4",
                 "m": "kg/m", "Im": "kg.m2/m", "element_size": "m"}  # fmt: skip
        for name, unit in units.items():
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{COMPONENT}: parameter {name} = {value!r} {unit} must be > 0")
        if not (math.isfinite(self.zeta) and 0 <= self.zeta < 1):
            raise ValueError(f"{COMPONENT}: parameter zeta = {self.zeta!r} must be in [0, 1)")
        if self.damping not in ("modal", "rayleigh"):
            raise ValueError(
                f"{COMPONENT}: parameter damping = {self.damping!r} must be 'modal' or 'rayleigh'"
            )
        for name in ("rayleigh_f1", "rayleigh_f2", "f_cut"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{COMPONENT}: parameter {name} = {value!r} Hz must be >= 0")
        if self.n_modes_max < 0:
            raise ValueError(f"{COMPONENT}: parameter n_modes_max = {self.n_modes_max} is < 0")
        if self.f_cut == 0 and self.n_modes_max == 0:
            raise ValueError(f"{COMPONENT}: f_cut = 0 and n_modes_max = 0 keep every mode; set one")
        codes = self.support_codes()
        if len(codes) != len(self.spans) + 1:
            raise ValueError(
                f"{COMPONENT}: parameter supports = {self.supports!r} has {len(codes)} codes, "
                f"expected {len(self.spans) + 1} (one per support of {len(self.spans)} spans)"
            )
        for s, code in enumerate(codes):
            bad = set(code) - set(RESTRAINT_DOF) - {FREE_SUPPORT}
            if bad or not code:
                raise ValueError(
                    f"{COMPONENT}: support {s + 1} code {code!r} in supports = {self.supports!r} "
                    f"is unknown; use letters x, y, z, t or '-'"
                )
        if not any("x" in c for c in codes):
            raise ValueError(
                f"{COMPONENT}: supports = {self.supports!r} fix no support longitudinally "
                "('x'); the deck would slide"
            )


# ---------------------------------------------------------------------------- elements
def beam_stiffness(EI: float, l: float) -> np.ndarray:
    """Euler-Bernoulli bending stiffness on (d1, d1', d2, d2'), d' = dd/dx."""
    return (EI / l**3) * np.array(
        [
            [12, 6 * l, -12, 6 * l],
            [6 * l, 4 * l * l, -6 * l, 2 * l * l],
            [-12, -6 * l, 12, -6 * l],
            [6 * l, 2 * l * l, -6 * l, 4 * l * l],
        ]
    )


def beam_mass(m: float, l: float) -> np.ndarray:
    """Consistent translational mass of a Hermite beam element on (d1, d1', d2, d2')."""
    return (m * l / 420) * np.array(
        [
            [156, 22 * l, 54, -13 * l],
            [22 * l, 4 * l * l, 13 * l, -3 * l * l],
            [54, 13 * l, 156, -22 * l],
            [-13 * l, -3 * l * l, -22 * l, 4 * l * l],
        ]
    )


def beam_rotary_mass(rho_I: float, l: float) -> np.ndarray:
    """Consistent rotary inertia of a Hermite beam element (rho*I per length, kg*m)."""
    return (rho_I / (30 * l)) * np.array(
        [
            [36, 3 * l, -36, 3 * l],
            [3 * l, 4 * l * l, -3 * l, -l * l],
            [-36, -3 * l, 36, -3 * l],
            [3 * l, -l * l, -3 * l, 4 * l * l],
        ]
    )


def bar_matrices(stiffness: float, inertia: float, l: float) -> tuple[np.ndarray, np.ndarray]:
    """Two-node linear element (axial or torsion): stiffness EA or GJ, inertia m or Im."""
    k = (stiffness / l) * np.array([[1.0, -1.0], [-1.0, 1.0]])
    mm = (inertia * l / 6) * np.array([[2.0, 1.0], [1.0, 2.0]])
    return k, mm


def element_matrices(p: BridgeParams, l: float) -> tuple[np.ndarray, np.ndarray]:
    """12x12 stiffness and consistent mass of a straight element along x, length l (m).

    DOF order: (u, v, w, theta_x, theta_y, theta_z) at node 1, then at node 2.
    """
    k = np.zeros((12, 12))
    mm = np.zeros((12, 12))

    def put(target: np.ndarray, block: np.ndarray, dofs: list[int], signs: list[int]) -> None:
        s = np.array(signs, dtype=float)
        target[np.ix_(dofs, dofs)] += block * np.outer(s, s)

    axial = [U, U + 6]
    torsion = [TX, TX + 6]
    # vertical plane: (w, dw/dx) with dw/dx = -theta_y; lateral plane: (v, dv/dx = theta_z)
    vertical, v_signs = [W, TY, W + 6, TY + 6], [1, -1, 1, -1]
    lateral, l_signs = [V, TZ, V + 6, TZ + 6], [1, 1, 1, 1]
    ka, ma = bar_matrices(p.E * p.A, p.m, l)
    kt, mt = bar_matrices(p.G * p.J, p.Im, l)
    put(k, ka, axial, [1, 1])
    put(mm, ma, axial, [1, 1])
    put(k, kt, torsion, [1, 1])
    put(mm, mt, torsion, [1, 1])
    put(k, beam_stiffness(p.E * p.Iy, l), vertical, v_signs)
    put(k, beam_stiffness(p.E * p.Iz, l), lateral, l_signs)
    put(mm, beam_mass(p.m, l), vertical, v_signs)
    put(mm, beam_mass(p.m, l), lateral, l_signs)
    if p.rotary_inertia:
        put(mm, beam_rotary_mass(p.m * p.Iy / p.A, l), vertical, v_signs)
        put(mm, beam_rotary_mass(p.m * p.Iz / p.A, l), lateral, l_signs)
    return k, mm


@dataclass
class Mesh:
    """The assembled FE model: nodes along x, full-DOF K and M, supports."""

    node_x: np.ndarray
    K: sp.csr_matrix
    M: sp.csr_matrix
    support_nodes: np.ndarray
    restrained: np.ndarray  # sorted global DOF numbers fixed by the supports
    free: np.ndarray  # the other DOFs, ascending

    @property
    def n_dof(self) -> int:
        return self.K.shape[0]


def mesh_nodes(spans: tuple[float, ...], element_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Node positions (m) and the node index of every support.

    Each span is cut into an even number (>= 2) of equal elements no longer than element_size.
    """
    xs = [np.array([0.0])]
    support_nodes = [0]
    x0 = 0.0
    for length in spans:
        n = max(2, math.ceil(length / element_size - 1e-9))
        n += n % 2
        xs.append(x0 + length * np.arange(1, n + 1) / n)
        x0 += length
        support_nodes.append(support_nodes[-1] + n)
    return np.concatenate(xs), np.array(support_nodes)


def assemble(p: BridgeParams) -> Mesh:
    """Assemble the spine-beam model of ``p`` (checked first)."""
    p.check()
    node_x, support_nodes = mesh_nodes(p.spans, p.element_size)
    n_dof = NDOF_NODE * len(node_x)
    rows, cols, kv, mv = [], [], [], []
    cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
    for e in range(len(node_x) - 1):
        l = round(float(node_x[e + 1] - node_x[e]), 12)
        if l not in cache:
            cache[l] = element_matrices(p, l)
        ke, me = cache[l]
        dofs = np.arange(NDOF_NODE * e, NDOF_NODE * e + 12)
        rr, cc = np.meshgrid(dofs, dofs, indexing="ij")
        rows.append(rr.ravel())
        cols.append(cc.ravel())
        kv.append(ke.ravel())
        mv.append(me.ravel())
    r, c = np.concatenate(rows), np.concatenate(cols)
    K = sp.csr_matrix((np.concatenate(kv), (r, c)), shape=(n_dof, n_dof))
    M = sp.csr_matrix((np.concatenate(mv), (r, c)), shape=(n_dof, n_dof))
    fixed = sorted(
        NDOF_NODE * int(node) + RESTRAINT_DOF[letter]
        for node, code in zip(support_nodes, p.support_codes(), strict=True)
        for letter in set(code) - {FREE_SUPPORT}
    )
    restrained = np.array(fixed, dtype=int)
    free = np.setdiff1d(np.arange(n_dof), restrained)
    return Mesh(node_x, K, M, support_nodes, restrained, free)


# ---------------------------------------------------------------------------- evaluation
#: element-local DOFs (0..11) that carry the deck's vertical motion and its lateral motion
_VERTICAL = np.array([W, TY, TX, 6 + W, 6 + TY, 6 + TX])
_LATERAL = np.array([V, TZ, 6 + V, 6 + TZ])


@dataclass
class PointOperator:
    """Sparse rows that read the deck at points (x, y) from a full nodal vector.

    ``iz`` (n, 6) are the DOFs (w, theta_y, theta_x at both ends) of the element under each
    point and ``w``, ``dwdx`` (n, 6) the weights that give the deck's vertical displacement
    w(x) + y theta_x(x) and its x-derivative; ``iy`` (n, 4) and ``v`` (n, 4) do the same for
    the lateral displacement v(x). Points off the deck (x outside [0, L]) have zero weights:
    they read zero and, used as load rows, load nothing.
    """

    iz: np.ndarray
    iy: np.ndarray
    w: np.ndarray
    dwdx: np.ndarray
    v: np.ndarray
    on: np.ndarray

    def read(self, u: np.ndarray, which: str = "w") -> np.ndarray:
        """The field ``which`` (w, dwdx or v) at the points, from u (n_dof,) or (n_dof, k)."""
        weights = getattr(self, which)
        g = u[self.iy if which == "v" else self.iz]
        if g.ndim == 3:
            return np.einsum("pj,pjk->pk", weights, g)
        return (weights * g).sum(axis=1)

    def loads(self, Fz: np.ndarray, Fy: np.ndarray, n_dof: int) -> np.ndarray:
        """Generalised nodal force vector of downward Fz and lateral Fy at the points."""
        F = np.bincount(self.iz.ravel(), weights=(-Fz[:, None] * self.w).ravel(), minlength=n_dof)
        F += np.bincount(self.iy.ravel(), weights=(Fy[:, None] * self.v).ravel(), minlength=n_dof)
        return F


def point_operator(node_x: np.ndarray, x: np.ndarray, y: np.ndarray) -> PointOperator:
    """Build the ``PointOperator`` of points (x, y) on a mesh with nodes ``node_x``.

    Within an element the beam's w and v are the cubic Hermite interpolants of the nodal
    values and slopes (exactly the FE shape functions), theta_x is linear.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    on = (x >= node_x[0]) & (x <= node_x[-1])
    e = clip(np.searchsorted(node_x, x, side="right") - 1, 0, len(node_x) - 2)
    x1 = node_x[e]
    l = node_x[e + 1] - x1
    s = (x - x1) / l
    s2 = s * s
    s3 = s2 * s
    # columns filled in place: this runs every step for every wheel, and numpy's per-call
    # cost, not the arithmetic, is what a step of a few points pays
    cw, cwx, cv = np.empty((x.size, 6)), np.empty((x.size, 6)), np.empty((x.size, 4))
    cv[:, 0] = cw[:, 0] = 1 - 3 * s2 + 2 * s3
    cv[:, 1] = l * (s - 2 * s2 + s3)
    cv[:, 2] = cw[:, 3] = 3 * s2 - 2 * s3
    cv[:, 3] = l * (s3 - s2)
    # vertical plane slopes are -theta_y, hence the signs on the rotation columns
    cw[:, 1], cw[:, 4] = -cv[:, 1], -cv[:, 3]
    cw[:, 2], cw[:, 5] = y * (1 - s), y * s
    cwx[:, 0] = (6 * s2 - 6 * s) / l
    cwx[:, 1] = -(1 - 4 * s + 3 * s2)
    cwx[:, 2] = -y / l
    cwx[:, 3] = -cwx[:, 0]
    cwx[:, 4] = -(3 * s2 - 2 * s)
    cwx[:, 5] = y / l
    if not on.all():  # points off the deck read nothing and load nothing
        off = ~on
        cw[off], cwx[off], cv[off] = 0.0, 0.0, 0.0
    base = NDOF_NODE * e[:, None]
    return PointOperator(base + _VERTICAL, base + _LATERAL, cw, cwx, cv, on)


# ---------------------------------------------------------------------------- modes
@dataclass
class Modes:
    """The kept modes, mass-normalised (Phi^T M Phi = I).

    Attributes
    ----------
    freq_hz : ndarray (n,)
        Natural frequencies, Hz, ascending.
    zeta : ndarray (n,)
        Damping ratio of each mode.
    kind : tuple of str
        Dominant motion of each mode: axial, lateral, vertical or torsional.
    energy : ndarray (n, 4)
        Kinetic-energy fraction of each mode in the four kinds, in the order of ``KINDS``.
    shapes : ndarray (n_dof, n)
        Mode shapes on the full nodal DOF vector (restrained DOFs zero), units 1/sqrt(kg).
    """

    freq_hz: np.ndarray
    zeta: np.ndarray
    kind: tuple[str, ...]
    energy: np.ndarray
    shapes: np.ndarray

    @property
    def omega(self) -> np.ndarray:
        """Circular frequencies, rad/s."""
        return 2 * np.pi * self.freq_hz

    def first(self, kind: str) -> float:
        """Lowest frequency (Hz) of a mode of this kind; NaN if none was kept."""
        hits = [f for f, k in zip(self.freq_hz, self.kind, strict=True) if k == kind]
        return float(hits[0]) if hits else math.nan


def energy_fractions(shapes: np.ndarray, mass_times_shapes: np.ndarray) -> np.ndarray:
    """Kinetic-energy fraction of each mode in (axial, lateral, vertical, torsional) DOFs."""
    e = shapes * mass_times_shapes
    groups = {"axial": [U], "lateral": [V, TZ], "vertical": [W, TY], "torsional": [TX]}
    out = np.zeros((shapes.shape[1], len(KINDS)))
    for i, kind in enumerate(KINDS):
        rows = np.concatenate([np.arange(d, shapes.shape[0], NDOF_NODE) for d in groups[kind]])
        out[:, i] = e[rows].sum(axis=0)
    total = out.sum(axis=1, keepdims=True)
    return out / np.where(total > 0, total, 1.0)


def damping_ratios(p: BridgeParams, freq_hz: np.ndarray) -> np.ndarray:
    """Modal damping ratios: ``zeta`` everywhere, or those of C = a0 M + a1 K."""
    if p.damping == "modal":
        return np.full(len(freq_hz), p.zeta)
    f1 = p.rayleigh_f1 or float(freq_hz[0])
    f2 = p.rayleigh_f2 or float(freq_hz[-1])
    if f2 <= f1:
        raise ValueError(
            f"{COMPONENT}: Rayleigh frequencies rayleigh_f1 = {f1:g} Hz and rayleigh_f2 = "
            f"{f2:g} Hz must be distinct and ascending"
        )
    w1, w2, w = 2 * np.pi * f1, 2 * np.pi * f2, 2 * np.pi * freq_hz
    a0 = 2 * p.zeta * w1 * w2 / (w1 + w2)
    a1 = 2 * p.zeta / (w1 + w2)
    return a0 / (2 * w) + a1 * w / 2


def _eigen_block(K: np.ndarray, M: np.ndarray, p: BridgeParams) -> tuple[np.ndarray, np.ndarray]:
    """Lowest eigenpairs of one uncoupled block: below f_cut, at most n_modes_max."""
    if p.f_cut > 0:
        top = (2 * np.pi * p.f_cut) ** 2
        lam, vec = sla.eigh(K, M, subset_by_value=(-np.inf, top), driver="gvx")
    else:
        n = min(p.n_modes_max, len(K))
        lam, vec = sla.eigh(K, M, subset_by_index=(0, n - 1), driver="gvx")
    if p.n_modes_max:
        lam, vec = lam[: p.n_modes_max], vec[:, : p.n_modes_max]
    return lam, vec


def solve_modes(mesh: Mesh, p: BridgeParams) -> Modes:
    """Lowest modes of the free DOFs, kept by ``f_cut`` and ``n_modes_max``.

    DOF groups that K and M do not couple (on a straight spine beam: axial, lateral, vertical,
    torsion) are solved as separate dense eigenproblems: the same modes, an order of magnitude
    faster than one problem of all DOFs, and free of round-off mixing between the groups.
    """
    f = mesh.free
    Kff, Mff = mesh.K[f][:, f], mesh.M[f][:, f]
    pattern = (abs(Kff) + abs(Mff)).tocsr()
    pattern.eliminate_zeros()
    n_blocks, label = connected_components(pattern, directed=False)
    lams, vecs = [], []
    for b in range(n_blocks):
        rows = np.flatnonzero(label == b)
        lam, vec = _eigen_block(Kff[rows][:, rows].toarray(), Mff[rows][:, rows].toarray(), p)
        full = np.zeros((len(f), len(lam)))
        full[rows] = vec
        lams.append(lam)
        vecs.append(full)
    lam, vec = np.concatenate(lams), np.hstack(vecs)
    order = np.argsort(lam, kind="stable")
    if p.n_modes_max:
        order = order[: p.n_modes_max]
    lam, vec = lam[order], vec[:, order]
    if len(lam) == 0:
        first = sla.eigh(Kff.toarray(), Mff.toarray(), subset_by_index=(0, 0), eigvals_only=True)
        f1 = math.sqrt(max(first[0], 0.0)) / (2 * np.pi)
        raise ValueError(
            f"{COMPONENT}: parameter f_cut = {p.f_cut:g} Hz keeps no mode (the first is at "
            f"{f1:.4g} Hz)"
        )
    shapes = np.zeros((mesh.n_dof, len(lam)))
    shapes[f] = vec
    # a fixed sign (largest entry positive) makes runs and exported shapes reproducible
    big = np.argmax(np.abs(shapes), axis=0)
    shapes *= np.sign(shapes[big, np.arange(len(lam))])
    energy = energy_fractions(shapes, mesh.M @ shapes)
    freq = np.sqrt(np.maximum(lam, 0)) / (2 * np.pi)
    kind = tuple(KINDS[i] for i in np.argmax(energy, axis=1))
    return Modes(freq, damping_ratios(p, freq), kind, energy, shapes)


# ---------------------------------------------------------------------------- static solver
class BandedStiffness:
    """Cholesky factor of the free-DOF stiffness in banded form, reused for every solve."""

    def __init__(self, K: sp.csr_matrix, free: np.ndarray) -> None:
        Kff = K[free][:, free].tocoo()
        upper = Kff.col >= Kff.row
        r, c, v = Kff.row[upper], Kff.col[upper], Kff.data[upper]
        bw = int((c - r).max())
        ab = np.zeros((bw + 1, len(free)))
        np.add.at(ab, (bw + r - c, c), v)
        try:
            self._factor = sla.cholesky_banded(ab, lower=False, check_finite=False)
        except np.linalg.LinAlgError as exc:
            raise ValueError(
                f"{COMPONENT}: the stiffness is singular: the supports leave a mechanism"
            ) from exc
        self.free = free
        (self._pbtrs,) = sla.get_lapack_funcs(("pbtrs",), (self._factor,))

    def solve(self, F: np.ndarray) -> np.ndarray:
        """Full-DOF static displacement K^-1 F (restrained DOFs zero)."""
        u = np.zeros_like(F)
        # LAPACK directly: scipy's cho_solve_banded wrapper costs more than the solve here
        u[self.free], info = self._pbtrs(self._factor, F[self.free], lower=0)
        if info != 0:
            raise ValueError(f"{COMPONENT}: banded solve failed (LAPACK info {info})")
        return u


# ---------------------------------------------------------------------------- results
@dataclass
class Response:
    """Deck response at contact points and at span mid-points.

    Per point (n,): ``w`` vertical displacement at (x, y) (m), ``dwdt`` its partial time
    derivative at fixed x (m/s), ``dwdx`` its x-derivative (1), ``v`` lateral displacement (m).
    Per span (n_spans,), on the centreline: ``w_mid``, ``v_mid`` (m), ``a_mid`` (m/s^2),
    ``w_mid_static`` (m, the same loads applied statically). Per support: ``Rz`` (N, upward on
    the deck).
    """

    w: np.ndarray
    dwdt: np.ndarray
    dwdx: np.ndarray
    v: np.ndarray
    w_mid: np.ndarray
    v_mid: np.ndarray
    a_mid: np.ndarray
    w_mid_static: np.ndarray
    Rz: np.ndarray


@dataclass
class _State:
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    u: np.ndarray  # full nodal displacement
    ud: np.ndarray  # full nodal velocity
    u_static: np.ndarray  # K^-1 F of the current loads
    u_res: np.ndarray  # static correction u_static - Phi Omega^-2 Phi^T F
    F: np.ndarray  # current generalised load vector
    time: float = 0.0


# ---------------------------------------------------------------------------- the model
class BridgeModel:
    """Modal model of the deck: FE modes with a static correction, or imported modes.

    Build it with ``BridgeModel.from_params(...)`` (FE) or
    ``BridgeModel.from_modal_csv(path, ...)`` (modes from another FE tool). Then ``step``
    advances it with moving point loads; ``static_response`` gives the static solution.

    Parameters
    ----------
    params : BridgeParams
        The parameters (spans fix the deck and the span outputs).
    node_x : ndarray
        Positions of the nodes (or of the imported stations), m.
    modes : Modes
        The kept modes on the full nodal DOF vector.
    mesh : Mesh or None
        The FE model; None for imported modes (no static correction, no reactions).
    """

    def __init__(
        self, params: BridgeParams, node_x: np.ndarray, modes: Modes, mesh: Mesh | None
    ) -> None:
        self.params = params
        self.node_x = node_x
        self.modes = modes
        self.mesh = mesh
        self.n_dof = NDOF_NODE * len(node_x)
        self._phi = modes.shapes
        self._omega2 = modes.omega**2
        self._c = 2 * modes.zeta * modes.omega
        self._stiffness = BandedStiffness(mesh.K, mesh.free) if mesh is not None else None
        spans = np.array(params.spans)
        self.span_mid_x = params.support_x[:-1] + spans / 2
        self._mid = point_operator(node_x, self.span_mid_x, np.zeros(len(spans)))
        self._mid_phi = self._mid.read(self._phi, "w")  # (n_spans, n_modes)
        # reactions need the FE rows of the supports' vertical DOFs (none for imported modes)
        self._has_z = np.array(["z" in code for code in params.support_codes()])
        if mesh is not None:
            self._z_dofs = NDOF_NODE * mesh.support_nodes[self._has_z] + W
            self._K_z = mesh.K[self._z_dofs]
            self._MPhi_z = np.asarray(mesh.M[self._z_dofs] @ self._phi)
        self._newmark: tuple[float, tuple[Any, ...]] | None = None
        self.reset()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_params(cls, params: BridgeParams | None = None, **overrides: Any) -> BridgeModel:
        """FE model from parameters (defaults: the 5-span bridge), with keyword overrides."""
        p = replace(params or BridgeParams(), **overrides)
        mesh = assemble(p)
        return cls(p, mesh.node_x, solve_modes(mesh, p), mesh)

    @classmethod
    def from_modal_csv(
        cls, path: str, params: BridgeParams | None = None, **overrides: Any
    ) -> BridgeModel:
        """Model from imported modal data (``modal_csv.py`` gives the format)."""
        from fmus.bridge.modal_csv import read_modal_csv

        p = replace(params or BridgeParams(), **overrides)
        p.check()
        data = read_modal_csv(path, p.length)
        return cls(p, data.x, data.to_modes(p), None)

    # ------------------------------------------------------------------ properties
    @property
    def length(self) -> float:
        """Deck length, m."""
        return self.params.length

    @property
    def n_spans(self) -> int:
        return len(self.params.spans)

    @property
    def n_supports(self) -> int:
        return len(self.params.spans) + 1

    @property
    def time(self) -> float:
        """Time advanced by ``step`` since the last ``reset``, s."""
        return self._s.time

    def first_vertical_frequency(self) -> float:
        """Lowest vertical-bending frequency among the kept modes, Hz."""
        return self.modes.first("vertical")

    def mode_shapes_at(self, x: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Centreline shapes (w, v, theta_x) of the kept modes at stations x, each (n_x, n)."""
        centre, left = self._operator(x, 0.0), self._operator(x, 1.0)
        w = centre.read(self._phi, "w")
        theta = left.read(self._phi, "w") - w  # w at y = 1 m minus w at y = 0
        return w, centre.read(self._phi, "v"), theta

    def export_modal_csv(self, path: str, x: Any) -> None:
        """Write the kept modes at stations x in the format of ``modal_csv.py``."""
        from fmus.bridge.modal_csv import write_modal_csv

        w, v, theta = self.mode_shapes_at(x)
        write_modal_csv(path, np.asarray(x, dtype=float), self.modes.freq_hz, w, v, theta)

    # ------------------------------------------------------------------ loads and statics
    def _operator(self, x: Any, y: Any) -> PointOperator:
        x = np.atleast_1d(np.asarray(x, dtype=float))
        y = np.broadcast_to(np.asarray(y, dtype=float), x.shape)
        return point_operator(self.node_x, x, y)

    def _load(self, x: Any, y: Any, Fz: Any, Fy: Any) -> tuple[PointOperator, np.ndarray]:
        x = np.atleast_1d(np.asarray(x, dtype=float))
        arrays = {"x": x}
        for name, a in (("y", y), ("Fz", Fz), ("Fy", Fy)):
            a = np.asarray(a, dtype=float)
            arrays[name] = a if a.shape == x.shape else np.broadcast_to(a, x.shape)
        # one sum finds any NaN or inf in the common case; the loop names the first one
        if not math.isfinite(sum(float(a.sum()) for a in arrays.values())):
            for name, a in arrays.items():
                bad = np.flatnonzero(~np.isfinite(a))
                if bad.size:
                    k = int(bad[0])
                    raise ValueError(
                        f"{COMPONENT}: input slot[{k + 1}].{name} = {float(a[k])} is not finite"
                    )
        op = point_operator(self.node_x, arrays["x"], arrays["y"])
        return op, op.loads(arrays["Fz"], arrays["Fy"], self.n_dof)

    def load_vector(self, x: Any, y: Any, Fz: Any, Fy: Any) -> np.ndarray:
        """Generalised nodal forces (full DOFs) of point loads Fz (down) and Fy (+y), N."""
        return self._load(x, y, Fz, Fy)[1]

    def _static_u(self, F: np.ndarray) -> np.ndarray:
        """Exact static displacement (FE), or the modal static sum for imported modes."""
        if self._stiffness is not None:
            return self._stiffness.solve(F)
        return self._phi @ ((self._phi.T @ F) / self._omega2)

    def _reactions(self, u: np.ndarray, qdd: np.ndarray, F: np.ndarray) -> np.ndarray:
        """Support forces on the deck, +z: K_c u + M_c Phi qdd - F_c (damping not included)."""
        Rz = np.zeros(self.n_supports)
        if self.mesh is not None:
            Rz[self._has_z] = self._K_z @ u + self._MPhi_z @ qdd - F[self._z_dofs]
        return Rz

    def static_response(
        self,
        x: Any,
        y: Any,
        Fz: Any,
        Fy: Any = 0.0,
        x_eval: Any = None,
        y_eval: Any = None,
    ) -> Response:
        """The static solution under point loads, read at the load points or at (x_eval, y_eval).

        Parameters
        ----------
        x, y : array_like
            Load positions, m (off-deck loads are ignored).
        Fz, Fy : array_like
            Downward and lateral (+y) forces on the deck, N.
        x_eval, y_eval : array_like, optional
            Where to read w, dwdx and v (default: the load points); ``dwdt`` is zero.
        """
        op, F = self._load(x, y, Fz, Fy)
        u = self._static_u(F)
        if x_eval is not None:
            op = self._operator(x_eval, 0.0 if y_eval is None else y_eval)
        w_mid = self._mid.read(u, "w")
        return Response(
            w=op.read(u, "w"),
            dwdt=np.zeros(len(op.on)),
            dwdx=op.read(u, "dwdx"),
            v=op.read(u, "v"),
            w_mid=w_mid,
            v_mid=self._mid.read(u, "v"),
            a_mid=np.zeros(self.n_spans),
            w_mid_static=w_mid,
            Rz=self._reactions(u, np.zeros(len(self._omega2)), F),
        )

    # ------------------------------------------------------------------ dynamics
    def _correction(self, F: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(static displacement, static correction) of loads F with modal forces f."""
        u_static = self._static_u(F)
        if self._stiffness is None or not self.params.static_correction:
            return u_static, np.zeros(self.n_dof)
        return u_static, u_static - self._phi @ (f / self._omega2)

    def reset(
        self, x: Any = (), y: Any = 0.0, Fz: Any = 0.0, Fy: Any = 0.0, static: bool = False
    ) -> None:
        """Restart at t = 0 with the given loads on the deck, at rest or in static equilibrium.

        At rest (``static=False``) the loads act suddenly at t = 0; with ``static=True`` the
        deck starts deflected under them, with no transient.
        """
        n = len(self._omega2)
        F = self.load_vector(x, y, Fz, Fy) if np.size(x) else np.zeros(self.n_dof)
        f = self._phi.T @ F
        u_static, u_res = self._correction(F, f)
        q = f / self._omega2 if static else np.zeros(n)
        qdd = np.zeros(n) if static else f.copy()
        u = self._phi @ q + u_res
        self._s = _State(q, np.zeros(n), qdd, u, np.zeros(self.n_dof), u_static, u_res, F)
        self._at_rest = not np.any(F)  # exactly zero state: unloaded steps keep it (step)

    def _coefficients(self, dt: float) -> tuple[Any, ...]:
        """Newmark average-acceleration (beta = 1/4, gamma = 1/2) constants for step dt.

        With beta = 1/4: a0 = 1/(beta dt^2), a1 = gamma/(beta dt), a2 = 1/(beta dt), and the
        effective stiffness of each mode is w^2 + a0 + a1 c. Kept for the last dt used.
        """
        if self._newmark is None or self._newmark[0] != dt:
            a0, a1, a2 = 4 / dt**2, 2 / dt, 4 / dt
            self._newmark = (dt, (a0, a1, a2, self._omega2 + a0 + a1 * self._c))
        return self._newmark[1]

    def step(self, x: Any, y: Any, Fz: Any, Fy: Any, dt: float) -> Response:
        """Advance by ``dt`` (s) to the loads given, which act at the end of the step.

        Newmark's average-acceleration rule is implicit: pass the loads at t + dt (a master
        holding inputs constant passes those at t, which delays the loads by one step).
        Returns the response at the load points and span mid-points at t + dt.
        """
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"{COMPONENT}: step size dt = {dt!r} s must be > 0")
        op, F = self._load(x, y, Fz, Fy)
        s = self._s
        if self._at_rest and not op.on.any():
            # no load on a deck at rest: Newmark's update would give zeros again (a vehicle
            # still on the approach road); only the clock moves
            self._s = replace(s, time=s.time + dt)
            return self._response(op)
        self._at_rest = False
        f = self._phi.T @ F
        a0, a1, a2, k_eff = self._coefficients(dt)
        # Newmark's displacement update with beta = 1/4, gamma = 1/2 for unit modal masses
        rhs = f + a0 * s.q + a2 * s.qd + s.qdd + self._c * (a1 * s.q + s.qd)
        q = rhs / k_eff
        qdd = a0 * (q - s.q) - a2 * s.qd - s.qdd
        qd = s.qd + 0.5 * dt * (s.qdd + qdd)
        u_static, u_res = self._correction(F, f)
        u = self._phi @ q + u_res
        # the correction is quasi-static: its rate is that of the loads, by finite difference
        ud = self._phi @ qd + (u_res - s.u_res) / dt
        self._s = _State(q, qd, qdd, u, ud, u_static, u_res, F, s.time + dt)
        return self._response(op)

    def _response(self, op: PointOperator) -> Response:
        s = self._s
        return Response(
            w=op.read(s.u, "w"),
            dwdt=op.read(s.ud, "w"),
            dwdx=op.read(s.u, "dwdx"),
            v=op.read(s.u, "v"),
            w_mid=self._mid.read(s.u, "w"),
            v_mid=self._mid.read(s.u, "v"),
            a_mid=self._mid_phi @ s.qdd,
            w_mid_static=self._mid.read(s.u_static, "w"),
            Rz=self._reactions(s.u, s.qdd, s.F),
        )

    def evaluate(self, x: Any, y: Any = 0.0) -> Response:
        """The current dynamic response read at points (x, y), without stepping."""
        return self._response(self._operator(x, y))

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict[str, Any]:
        """A copy of the dynamic state, for rollback with ``set_state``."""
        return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in vars(self._s).items()}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state from ``get_state``."""
        self._s = _State(**{k: (v.copy() if isinstance(v, np.ndarray) else v)
                            for k, v in state.items()})  # fmt: skip
        self._at_rest = False


__all__ = [
    "BridgeModel",
    "BridgeParams",
    "Modes",
    "Response",
    "assemble",
    "element_matrices",
    "point_operator",
]
