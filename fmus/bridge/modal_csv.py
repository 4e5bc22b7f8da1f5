"""Imported modal data: frequencies and deck mode shapes from another FE tool, as CSV.

This file owns the CSV format and its checks, and turns the table into the ``Modes`` that
``BridgeModel`` steps (docs/bridge.md, "Imported modal data").

Format: one row per mode and deck station, a header line, ``#`` comment lines allowed::

    mode,frequency,x,w,v,theta_x[,modal_mass]
    1,1.2345,0.0,0.0,0.0,0.0
    1,1.2345,2.5,1.1e-4,0.0,0.0
    ...

``frequency`` in Hz, ``x`` in m from the first abutment (stations from 0 to the deck length,
strictly increasing, the same for every mode), ``w`` (vertical, +z), ``v`` (lateral, +y) and
``theta_x`` (torsion, right-handed about +x) at the deck centreline. Shapes are mass-normalised
(units 1/sqrt(kg), rad/sqrt(kg)) unless a ``modal_mass`` column (kg) is given, in which case
they are divided by sqrt(modal_mass). Between stations, w and v follow a cubic spline (which
also gives dw/dx) and theta_x is linear.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from fmus.bridge.modes import Modes, damping_ratios
from fmus.bridge.params import COMPONENT, KINDS, NDOF_NODE, TX, TY, TZ, BridgeParams, V, W

REQUIRED = ("mode", "frequency", "x", "w", "v", "theta_x")


@dataclass
class ImportedModes:
    """Modal data read from a CSV, sorted by frequency.

    Attributes
    ----------
    x : ndarray (n_stations,)
        Deck stations, m.
    freq_hz : ndarray (n_modes,)
        Frequencies, Hz.
    w, v, theta_x : ndarray (n_stations, n_modes)
        Mass-normalised shapes at the stations.
    """

    x: np.ndarray
    freq_hz: np.ndarray
    w: np.ndarray
    v: np.ndarray
    theta_x: np.ndarray

    def to_modes(self, p: BridgeParams) -> Modes:
        """The ``Modes`` on a pseudo-mesh whose nodes are the stations (6 DOFs per node)."""
        keep = np.ones(len(self.freq_hz), dtype=bool)
        if p.f_cut > 0:
            keep &= self.freq_hz < p.f_cut
        idx = np.flatnonzero(keep)
        if p.n_modes_max:
            idx = idx[: p.n_modes_max]
        if idx.size == 0:
            raise ValueError(
                f"{COMPONENT}: parameter f_cut = {p.f_cut:g} Hz keeps none of the imported "
                f"modes (the first is at {self.freq_hz[0]:.4g} Hz)"
            )
        n_st = len(self.x)
        shapes = np.zeros((NDOF_NODE * n_st, idx.size))
        w_spline = CubicSpline(self.x, self.w[:, idx], axis=0)
        v_spline = CubicSpline(self.x, self.v[:, idx], axis=0)
        shapes[W::NDOF_NODE] = self.w[:, idx]
        shapes[TY::NDOF_NODE] = -w_spline(self.x, 1)  # theta_y = -dw/dx
        shapes[V::NDOF_NODE] = self.v[:, idx]
        shapes[TZ::NDOF_NODE] = v_spline(self.x, 1)
        shapes[TX::NDOF_NODE] = self.theta_x[:, idx]
        # kinetic-energy split with the parameters' mass, lumped at the stations (trapezoid)
        dx = np.diff(self.x)
        weight = np.concatenate([[0.0], dx]) / 2 + np.concatenate([dx, [0.0]]) / 2
        parts = {
            "axial": np.zeros(idx.size),
            "lateral": p.m * weight @ self.v[:, idx] ** 2,
            "vertical": p.m * weight @ self.w[:, idx] ** 2,
            "torsional": p.Im * weight @ self.theta_x[:, idx] ** 2,
        }
        energy = np.stack([parts[k] for k in KINDS], axis=1)
        energy /= np.where(energy.sum(axis=1, keepdims=True) > 0, energy.sum(1, keepdims=True), 1)
        kind = tuple(KINDS[i] for i in np.argmax(energy, axis=1))
        freq = self.freq_hz[idx]
        return Modes(freq, damping_ratios(p, freq), kind, energy, shapes)


def read_modal_csv(path: str | Path, length: float) -> ImportedModes:
    """Read and check a modal CSV for a deck of ``length`` m; ValueError on any defect."""
    path = Path(path)
    where = f"{COMPONENT}: modal_csv {str(path)!r}"
    if not path.is_file():
        raise ValueError(f"{where}: file not found")
    with path.open(newline="") as fh:
        numbered = [(n + 1, r) for n, r in enumerate(csv.reader(fh))]
    numbered = [(n, r) for n, r in numbered if r and not r[0].lstrip().startswith("#")]
    if not numbered:
        raise ValueError(f"{where}: file is empty")
    header = [h.strip().lower() for h in numbered[0][1]]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise ValueError(f"{where}: header lacks column(s) {', '.join(missing)}")
    cols = list(REQUIRED) + (["modal_mass"] if "modal_mass" in header else [])
    pos = [header.index(c) for c in cols]
    table = np.empty((len(numbered) - 1, len(cols)))
    for i, (line, row) in enumerate(numbered[1:]):
        if len(row) != len(header):
            raise ValueError(f"{where}: line {line} has {len(row)} fields, header {len(header)}")
        for j, (c, p) in enumerate(zip(cols, pos, strict=True)):
            try:
                table[i, j] = float(row[p])
            except ValueError:
                raise ValueError(f"{where}: line {line} {c} = {row[p]!r} is not a number") from None
            if not math.isfinite(table[i, j]):
                raise ValueError(f"{where}: line {line} {c} = {row[p]!r} is not finite")
    if len(table) == 0:
        raise ValueError(f"{where}: no data rows")
    mode_ids = np.unique(table[:, 0])
    stations = None
    freqs, shapes = [], []
    for mode in mode_ids:
        block = table[table[:, 0] == mode]
        x = block[:, 2]
        if stations is None:
            stations = x
            if len(x) < 3:
                raise ValueError(f"{where}: mode {mode:g} has {len(x)} stations; need >= 3")
            if np.any(np.diff(x) <= 0):
                raise ValueError(f"{where}: mode {mode:g} stations x are not strictly increasing")
            tol = 1e-6 * length
            if abs(x[0]) > tol or abs(x[-1] - length) > tol:
                raise ValueError(
                    f"{where}: stations span [{x[0]:g}, {x[-1]:g}] m, the deck [0, {length:g}] m"
                )
        elif len(x) != len(stations) or np.any(np.abs(x - stations) > 1e-9 * length):
            raise ValueError(
                f"{where}: mode {mode:g} has {len(x)} stations that differ from the "
                f"{len(stations)} of mode {mode_ids[0]:g}; every mode needs the same stations"
            )
        f = block[:, 1]
        if np.any(f != f[0]) or f[0] <= 0:
            raise ValueError(
                f"{where}: mode {mode:g} frequency must be one positive value, got {f[0]:g}"
            )
        scale = 1.0
        if len(cols) == 7:
            mm = block[:, 6]
            if np.any(mm != mm[0]) or mm[0] <= 0:
                raise ValueError(f"{where}: mode {mode:g} modal_mass must be one positive value")
            scale = 1 / math.sqrt(mm[0])
        freqs.append(f[0])
        shapes.append(block[:, 3:6] * scale)
    order = np.argsort(freqs, kind="stable")
    stack = np.stack([shapes[i] for i in order], axis=2)  # (n_st, 3, n_modes)
    return ImportedModes(
        x=stations,
        freq_hz=np.array(freqs)[order],
        w=stack[:, 0, :],
        v=stack[:, 1, :],
        theta_x=stack[:, 2, :],
    )


def write_modal_csv(path: str | Path, x: np.ndarray, freq_hz: np.ndarray, w: np.ndarray,
                    v: np.ndarray, theta_x: np.ndarray) -> None:  # fmt: skip
    """Write modal data in the format above (mass-normalised shapes, no modal_mass)."""
    with Path(path).open("w", newline="") as fh:
        out = csv.writer(fh)
        out.writerow(REQUIRED)
        for j, f in enumerate(freq_hz):
            for i, xi in enumerate(x):
                out.writerow([j + 1, repr(float(f)), repr(float(xi)), repr(float(w[i, j])),
                              repr(float(v[i, j])), repr(float(theta_x[i, j]))])  # fmt: skip
