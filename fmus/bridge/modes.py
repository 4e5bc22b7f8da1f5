"""The bridge's modes: the lowest eigenpairs of the FE model, their kinds and damping ratios.

Owns ``Modes`` (mass-normalised shapes on the full nodal DOF vector, frequencies, damping,
dominant kind) and ``solve_modes``, which solves the uncoupled DOF groups of a straight spine
beam (axial, lateral, vertical, torsion) as separate dense eigenproblems.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.sparse.csgraph import connected_components

from fmus.bridge.fe import Mesh
from fmus.bridge.params import COMPONENT, KINDS, NDOF_NODE, TX, TY, TZ, BridgeParams, U, V, W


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
