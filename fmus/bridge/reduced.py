"""What a bridge step needs, built once from the FE model: per-element shapes and flexibilities.

A step of the deck under moving point loads touches only the elements under the loads and the
points it reads. This file turns the FE model and its modes into tables indexed by element, so
that no step builds a full-DOF vector, solves with the stiffness or grows with the mesh:

- ``phi_v[e]`` (6, n_modes), ``phi_l[e]`` (4, n_modes): the kept modes on the vertical DOFs
  (w, theta_y, theta_x at both nodes) and lateral DOFs (v, theta_z) of element e, which the FE
  shape functions at a point turn into the modes' values there;
- ``flex_v``, ``flex_l``: the static flexibility K^-1 on the vertical group (w, theta_y,
  theta_x of every node, three per node) and the lateral group (v, theta_z); element e's DOFs
  are rows ``3e .. 3e+5`` and ``2e .. 2e+3``. The straight spine beam does not couple the two
  groups (``reduced_operators`` checks it);
- ``band_v``, ``band_l``: the same flexibilities as banded Cholesky factors of each group's
  free-DOF stiffness (``free_v``, ``free_l`` give a group DOF's row there, -1 if restrained),
  for reading the static field at many points in one sweep (O(DOFs), not O(points x loads));
- per span mid-point: the modes there and the static influence lines of w and v;
- per vertical support: the reaction's rows K_z Phi, M_z Phi and the static influence
  K_z K^-1 - E_z.

``model.BridgeModel`` combines them into the mode-acceleration method (docs/bridge.md): the
response at a point p is Phi(p) q plus the static correction sum_j G(p, s_j) F_j -
Phi(p) Omega^-2 f, where G is the FE static flexibility between points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fmus.bridge.fe import (
    LATERAL_DOFS,
    VERTICAL_DOFS,
    BandedStiffness,
    Mesh,
    point_operator,
)
from fmus.bridge.modes import Modes
from fmus.bridge.params import COMPONENT, NDOF_NODE, TX, TY, TZ, BridgeParams, V, W

#: node DOFs of the vertical group, in the order of ``VERTICAL_DOFS`` (w, theta_y, theta_x)
VERTICAL_GROUP = (W, TY, TX)
#: node DOFs of the lateral group, in the order of ``LATERAL_DOFS`` (v, theta_z)
LATERAL_GROUP = (V, TZ)


@dataclass(frozen=True)
class ReducedOperators:
    """Element-indexed tables of one bridge model (shapes on nodes, units SI).

    ``flex_*``, ``mid_static_*`` and ``reaction_*`` are None for imported modes (no stiffness:
    static values come from the modal sum and reactions are not available). ``correction`` is
    whether the dynamic response carries the mode-acceleration static correction.
    """

    node_x: np.ndarray  # (n_nodes,) m
    omega2: np.ndarray  # (n_modes,) rad^2/s^2
    phi_v: np.ndarray  # (n_elem, 6, n_modes)
    phi_l: np.ndarray  # (n_elem, 4, n_modes)
    correction: bool
    flex_v: np.ndarray | None  # (3 n_nodes, 3 n_nodes) m/N, m/(N m), ...
    flex_l: np.ndarray | None  # (2 n_nodes, 2 n_nodes)
    band_v: np.ndarray | None  # (bandwidth + 1, n_free) upper Cholesky factor, LAPACK storage
    band_l: np.ndarray | None
    free_v: np.ndarray | None  # (3 n_nodes,) row of each group DOF in band_v, -1 restrained
    free_l: np.ndarray | None  # (2 n_nodes,)
    mid_x: np.ndarray  # (n_spans,) m
    mid_phi_w: np.ndarray  # (n_spans, n_modes)
    mid_phi_v: np.ndarray  # (n_spans, n_modes)
    mid_static_w: np.ndarray | None  # (n_spans, 3 n_nodes) m/N on the vertical group
    mid_static_v: np.ndarray | None  # (n_spans, 2 n_nodes)
    support_z: np.ndarray  # (n_z,) indices of the supports restrained vertically
    reaction_q: np.ndarray | None  # (n_z, n_modes) K_z Phi
    reaction_qdd: np.ndarray | None  # (n_z, n_modes) M_z Phi
    reaction_static: np.ndarray | None  # (n_z, 3 n_nodes): K_z K^-1 - E_z
    reaction_load: np.ndarray | None  # (n_z, 3 n_nodes): correction * K_z K^-1 - E_z

    @property
    def n_modes(self) -> int:
        return len(self.omega2)

    @property
    def n_spans(self) -> int:
        return len(self.mid_x)


def group_dofs(n_nodes: int, group: tuple[int, ...]) -> np.ndarray:
    """Full-DOF numbers of a DOF group, node by node: [6n + d for n, for d in group]."""
    return (NDOF_NODE * np.arange(n_nodes)[:, None] + np.array(group)).ravel()


def element_rows(table: np.ndarray, n_elem: int, per_node: int) -> np.ndarray:
    """(n_elem, 2 per_node, ...) rows ``per_node*e .. per_node*e + 2 per_node - 1`` of ``table``."""
    idx = per_node * np.arange(n_elem)[:, None] + np.arange(2 * per_node)
    return np.ascontiguousarray(table[idx])


def group_factor(mesh: Mesh, dofs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Banded Cholesky factor of the stiffness on one DOF group's free DOFs, and the row of
    each group DOF in it (-1 where restrained)."""
    restrained = np.isin(dofs, mesh.restrained)
    free = np.flatnonzero(~restrained)
    stiffness = BandedStiffness(mesh.K[dofs][:, dofs].tocsr(), free)
    rows = np.full(len(dofs), -1, dtype=np.int64)
    rows[free] = np.arange(len(free))
    return np.ascontiguousarray(stiffness.factor), rows


def reduced_operators(
    params: BridgeParams, node_x: np.ndarray, modes: Modes, mesh: Mesh | None
) -> ReducedOperators:
    """Build the tables of a model with nodes ``node_x`` (FE mesh, or imported stations)."""
    n_nodes, n_elem = len(node_x), len(node_x) - 1
    phi = modes.shapes
    vdofs, ldofs = group_dofs(n_nodes, VERTICAL_GROUP), group_dofs(n_nodes, LATERAL_GROUP)
    # the groups' element DOFs must be the element-local VERTICAL_DOFS / LATERAL_DOFS
    assert np.array_equal(vdofs[:6], VERTICAL_DOFS) and np.array_equal(ldofs[:4], LATERAL_DOFS)
    phi_v = element_rows(phi[vdofs], n_elem, 3)
    phi_l = element_rows(phi[ldofs], n_elem, 2)
    spans = np.array(params.spans)
    mid_x = params.support_x[:-1] + spans / 2
    mid = point_operator(node_x, mid_x, np.zeros(len(spans)))
    has_z = np.array(["z" in code for code in params.support_codes()])
    common = dict(
        node_x=np.asarray(node_x, dtype=float),
        omega2=modes.omega**2,
        phi_v=phi_v,
        phi_l=phi_l,
        mid_x=mid_x,
        mid_phi_w=mid.read(phi, "w"),
        mid_phi_v=mid.read(phi, "v"),
        support_z=np.flatnonzero(has_z),
    )
    if mesh is None:
        return ReducedOperators(
            correction=False, flex_v=None, flex_l=None, band_v=None, band_l=None, free_v=None,
            free_l=None, mid_static_w=None, mid_static_v=None,
            reaction_q=None, reaction_qdd=None, reaction_static=None, reaction_load=None,
            **common,
        )  # fmt: skip
    stiffness = BandedStiffness(mesh.K, mesh.free)
    unit_v = np.zeros((mesh.n_dof, len(vdofs)))
    unit_v[vdofs, np.arange(len(vdofs))] = 1.0
    unit_l = np.zeros((mesh.n_dof, len(ldofs)))
    unit_l[ldofs, np.arange(len(ldofs))] = 1.0
    solved_v, solved_l = stiffness.solve(unit_v), stiffness.solve(unit_l)
    coupling = max(np.abs(solved_v[ldofs]).max(), np.abs(solved_l[vdofs]).max())
    if coupling > 1e-12 * max(np.abs(solved_v).max(), np.abs(solved_l).max()):
        raise ValueError(f"{COMPONENT}: the FE model couples vertical and lateral DOFs")
    flex_v, flex_l = solved_v[vdofs], solved_l[ldofs]
    band_v, free_v = group_factor(mesh, vdofs)
    band_l, free_l = group_factor(mesh, ldofs)
    e = mid.element
    mid_static_w = np.einsum("kj,kjn->kn", mid.w, element_rows(flex_v, n_elem, 3)[e])
    mid_static_v = np.einsum("kj,kjn->kn", mid.v, element_rows(flex_l, n_elem, 2)[e])
    z_dofs = NDOF_NODE * mesh.support_nodes[has_z] + W
    k_z = mesh.K[z_dofs]
    correction = bool(params.static_correction)
    load_rows = np.zeros((len(z_dofs), len(vdofs)))  # E_z: the loads at the support DOFs
    load_rows[np.arange(len(z_dofs)), 3 * mesh.support_nodes[has_z]] = 1.0
    static_rows = np.asarray(k_z @ solved_v)
    return ReducedOperators(
        correction=correction,
        flex_v=flex_v,
        flex_l=flex_l,
        band_v=band_v,
        band_l=band_l,
        free_v=free_v,
        free_l=free_l,
        mid_static_w=mid_static_w,
        mid_static_v=mid_static_v,
        reaction_q=np.asarray(k_z @ phi),
        reaction_qdd=np.asarray(mesh.M[z_dofs] @ phi),
        reaction_static=static_rows - load_rows,
        reaction_load=(static_rows if correction else 0.0) - load_rows,
        **common,
    )
