"""The bridge's finite-element model: 12-DOF spine-beam elements, assembly, reading at points.

Owns the element matrices (axial, torsion, vertical and lateral bending, consistent mass with
rotary and torsional inertia), the mesh of any list of spans, the assembled K and M with the
supports, the ``PointOperator`` that reads the deck at points (x, y) from nodal DOFs (the FE
shape functions) and the banded Cholesky factor of the free-DOF stiffness. All of this runs
once, when a model is built; ``reduced.py`` turns it into what each step needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from fmus.bridge.params import (
    COMPONENT,
    FREE_SUPPORT,
    NDOF_NODE,
    RESTRAINT_DOF,
    TX,
    TY,
    TZ,
    BridgeParams,
    U,
    V,
    W,
)
from fmus.common.arrays import clip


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
VERTICAL_DOFS = np.array([W, TY, TX, 6 + W, 6 + TY, 6 + TX])
LATERAL_DOFS = np.array([V, TZ, 6 + V, 6 + TZ])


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
    element: np.ndarray  # (n,) element under each point (clipped to the deck's ends)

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
    return PointOperator(base + VERTICAL_DOFS, base + LATERAL_DOFS, cw, cwx, cv, on, e)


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
        self.bandwidth = bw
        (self._pbtrs,) = sla.get_lapack_funcs(("pbtrs",), (self._factor,))

    @property
    def factor(self) -> np.ndarray:
        """The upper Cholesky factor U (K_ff = U^T U) in LAPACK's banded storage:
        ``factor[bandwidth + i - j, j] = U[i, j]``, shape (bandwidth + 1, n_free)."""
        return self._factor

    def solve(self, F: np.ndarray) -> np.ndarray:
        """Full-DOF static displacement K^-1 F (restrained DOFs zero); F (n_dof,) or (n_dof, k)."""
        u = np.zeros_like(F)
        # LAPACK directly: scipy's cho_solve_banded wrapper costs more than the solve here
        u[self.free], info = self._pbtrs(self._factor, F[self.free], lower=0)
        if info != 0:
            raise ValueError(f"{COMPONENT}: banded solve failed (LAPACK info {info})")
        return u
