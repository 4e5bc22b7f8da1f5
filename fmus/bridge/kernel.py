"""The compiled step of ``BridgeModel``: ctypes binding of bridge_kernel.c.

``BridgeKernel(model)`` points the C struct at the model's operator tables and state arrays
(all numpy, owned by the model, updated in place), so that ``advance`` and ``read`` cost one
C call each. The numpy methods of ``model.py`` stay the definition; this class only calls
the same arithmetic compiled (fmus/common/kernel.py says where the library comes from).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from fmus.bridge.params import COMPONENT, check_finite_inputs
from fmus.common import kernel as compiled

SOURCE = Path(__file__).with_name("bridge_kernel.c")
#: what ``bridge_advance`` returns for a step whose propagator the model has not made yet
NEW_STEP = 2
_P = ctypes.c_void_p


class _Nodal(ctypes.Structure):
    """``nodal_t``: the loads of one load buffer gathered on the nodes they load."""

    _fields_ = [
        ("stamp", ctypes.c_long),
        ("count", ctypes.c_long),
        *((name, _P) for name in ("nodes", "slot", "fv", "fl", "elem")),
        ("on", ctypes.c_long),
        ("field_stamp_v", ctypes.c_long),
        ("field_stamp_l", ctypes.c_long),
        ("field_v", _P),
        ("field_l", _P),
    ]


class _Bridge(ctypes.Structure):
    _fields_ = [
        *((name, ctypes.c_int) for name in
          ("n_nodes", "n_modes", "n_spans", "n_z", "correction", "has_flex")),
        *((name, _P) for name in (
            "node_x", "omega2", "damping", "phi_v", "phi_l", "flex_v", "flex_l")),
        *((name, ctypes.c_int) for name in ("kd_v", "kd_l", "n_free_v", "n_free_l")),
        *((name, _P) for name in (
            "band_rows_v", "band_cols_v", "band_rows_l", "band_cols_l", "free_v", "free_l",
            "mid_phi_w", "mid_phi_v", "mid_static_w",
            "mid_static_v", "support_z",
            "reaction_q", "reaction_qdd", "reaction_load", "propagator", "step_dt",
            "q", "qd", "qdd", "f", "f_prev",
            "clock", "w_mid", "v_mid", "a_mid", "w_mid_static", "Rz", "loads", "index")),
        ("cap", ctypes.c_long),
        *((name, _P) for name in ("nodal", "work", "node_read", "node_values", "reads")),
    ]  # fmt: skip


class _Call(ctypes.Structure):
    """``bridge_call_t``: an FMU's step and read on its own arrays, one argument each."""

    _fields_ = [
        ("bridge", _P),
        ("n", ctypes.c_int),
        ("ld", ctypes.c_int),
        ("loads", _P),
        ("dt", ctypes.c_double),
        ("n_points", ctypes.c_int),
        *((name, _P) for name in ("x", "y", "w", "dwdt", "dwdx", "v")),
    ]


def by_rows_and_columns(band: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An upper Cholesky factor U in LAPACK band storage (``band[kd + i - j, j] = U[i, j]``)
    as two (n, kd + 1) tables: row j holds U[j, j .. j + kd] (zeros past the end), column j
    U[j - kd .. j, j] (the diagonal last; what lies before row 0 is never read); both with
    1 / U[j, j] in place of U[j, j], so that a sweep multiplies where it would divide."""
    kd = band.shape[0] - 1
    rows = np.zeros((band.shape[1], kd + 1))
    for k in range(kd + 1):  # U[j, j + k] = band[kd - k, j + k]
        rows[: band.shape[1] - k, k] = band[kd - k, k:]
    cols = np.ascontiguousarray(band.T)
    rows[:, 0] = cols[:, kd] = 1.0 / band[kd]
    return rows, cols


def _address(array: np.ndarray | None) -> int | None:
    return None if array is None else array.ctypes.data


class BridgeKernel(compiled.Binding):
    """The compiled ``advance`` and ``read`` of one model; ``available`` False without it."""

    def __init__(self, model: Any) -> None:
        # model: the BridgeModel it steps (its module imports this one: no type here)
        super().__init__(SOURCE)
        if not self.available:
            return
        self.model = model
        ops = model.ops
        self._keep: list[np.ndarray] = []  # arrays the struct points at, kept alive here

        def own(a: Any, dtype: Any = float) -> int | None:
            if a is None:
                return None
            arr = np.ascontiguousarray(a, dtype=dtype)
            self._keep.append(arr)
            return arr.ctypes.data

        s = self.struct = _Bridge()
        s.n_nodes, s.n_modes, s.n_spans = len(ops.node_x), ops.n_modes, ops.n_spans
        s.n_z, s.correction = len(ops.support_z), int(ops.correction)
        s.has_flex = int(ops.flex_v is not None)
        for name in ("node_x", "omega2", "phi_v", "phi_l", "flex_v", "flex_l", "mid_phi_w",
                     "mid_phi_v", "mid_static_w", "mid_static_v", "reaction_q",
                     "reaction_qdd", "reaction_load"):  # fmt: skip
            setattr(s, name, own(getattr(ops, name)))
        s.damping = own(model._damping)
        if ops.band_v is not None:
            s.band_rows_v, s.band_cols_v = (own(a) for a in by_rows_and_columns(ops.band_v))
            s.band_rows_l, s.band_cols_l = (own(a) for a in by_rows_and_columns(ops.band_l))
            s.free_v, s.free_l = own(ops.free_v, np.int64), own(ops.free_l, np.int64)
            s.kd_v, s.kd_l = ops.band_v.shape[0] - 1, ops.band_l.shape[0] - 1
            s.n_free_v, s.n_free_l = ops.band_v.shape[1], ops.band_l.shape[1]
        s.support_z = own(ops.support_z, np.int64)
        for name in ("q", "qd", "qdd", "f", "f_prev", "clock"):
            setattr(s, name, _address(getattr(model, name)))  # in place: never rebound
        s.propagator, s.step_dt = _address(model.propagator), _address(model.step_dt)
        self.bind_outputs()
        s.work = own(np.zeros(4 * ops.n_modes))
        s.index = _address(model._index)
        # per load buffer: its loads gathered on the nodes (stamp -1: nothing yet)
        n_nodes = len(ops.node_x)
        self.nodal = (_Nodal * 2)()
        for g in self.nodal:
            g.stamp = g.field_stamp_v = g.field_stamp_l = -1
            g.nodes, g.slot = own(np.zeros(n_nodes, np.int64)), own(np.full(n_nodes, -1))
            g.fv, g.fl = own(np.zeros(3 * n_nodes)), own(np.zeros(2 * n_nodes))
            g.field_v, g.field_l = (
                own(np.zeros(max(s.n_free_v, 1))),
                own(np.zeros(max(s.n_free_l, 1))),
            )
        s.nodal = ctypes.addressof(self.nodal)
        # per node of a read: the read it was computed for, and its values
        s.node_read, s.node_values = own(np.zeros(n_nodes, np.int64)), own(np.zeros(16 * n_nodes))
        s.reads = own(np.zeros(1, np.int64))
        self._struct = ctypes.addressof(s)
        self._advance = self.library.function(
            "bridge_advance", [_P, ctypes.c_int, _P, ctypes.c_int, ctypes.c_double], ctypes.c_int
        )
        self._read = self.library.function("bridge_read", [_P, ctypes.c_int, *[_P] * 6])
        self._call_advance = self.library.function("bridge_call_advance", [_P], ctypes.c_int)
        self._call_read = self.library.function("bridge_call_read", [_P])
        self.capacity = -1
        self.bind_buffers()

    def bind_outputs(self) -> None:
        """Point the struct at the model's span and support output arrays."""
        for name in ("w_mid", "v_mid", "a_mid", "w_mid_static", "Rz"):
            setattr(self.struct, name, _address(getattr(self.model, name)))

    def bind_buffers(self) -> None:
        """Point the struct at the model's load buffers and scratch as large."""
        buffers = self.model._buffers
        cap = buffers.shape[2]
        s = self.struct
        s.loads = buffers.ctypes.data
        if cap == self.capacity:
            return
        self.capacity = s.cap = cap
        # each load's element, a hint for locating it at the next step (any start will do)
        self._elements = [np.zeros(max(cap, 1), np.int64) for _ in range(2)]
        for g, elements in zip(self.nodal, self._elements, strict=True):
            g.elem = elements.ctypes.data

    def bind(
        self, loads: np.ndarray, reads: tuple[np.ndarray, ...]
    ) -> tuple[Callable[[float], None], Callable[[], None]]:
        """(advance(dt), read()): ``advance`` on ``loads`` (4, n) and ``read`` of ``reads`` (the
        points x, y and the outputs w, dwdt, dwdx, v), an FMU's arrays, stepped and read every
        step: one C call of one argument each (arguments cost a microsecond apiece to convert).
        The arrays must stay in place; the model's buffers must hold n loads (``reserve``)."""
        x, y = reads[:2]
        if loads.shape[0] != 4 or not loads.flags.c_contiguous or loads.dtype != float:
            raise ValueError("Bridge kernel: loads must be a C-contiguous (4, n) float array")
        if loads.shape[1] > self.capacity:
            raise ValueError("Bridge kernel: reserve the loads' capacity before binding")
        call = _Call(self._struct, loads.shape[1], loads.shape[1], loads.ctypes.data, 0.0,
                     x.size, *(a.ctypes.data for a in reads))  # fmt: skip
        keep = (call, loads, reads)  # the closures keep the struct and its arrays alive
        ref = ctypes.addressof(call)
        advance, read = self._call_advance, self._call_read

        use_step = self.model.use_step

        def step(dt: float) -> None:
            if dt != call.dt:
                if not (math.isfinite(dt) and dt > 0):
                    raise ValueError(f"{COMPONENT}: step size dt = {dt!r} s must be > 0")
                call.dt = dt
            failed = advance(ref)
            if failed == NEW_STEP:  # nothing changed: the step again with its propagator
                use_step(dt)
                failed = advance(ref)
            if failed:
                check_finite_inputs(keep[1])  # nothing changed: the step did not happen

        def read_points() -> None:
            read(ref)

        return step, read_points

    def advance(self, loads: np.ndarray, dt: float) -> None:
        """``BridgeModel.advance_loads`` on ``loads`` (4, n <= capacity), C-contiguous."""
        n = loads.shape[1]
        failed = self._advance(self._struct, n, loads.ctypes.data, n, dt)
        if failed == NEW_STEP:
            self.model.use_step(dt)
            failed = self._advance(self._struct, n, loads.ctypes.data, n, dt)
        if failed:
            check_finite_inputs(loads)  # nothing changed: the step did not happen

    def read(self, x: np.ndarray, y: np.ndarray, *out: np.ndarray) -> None:
        """``BridgeModel.read`` at points (x, y) into the arrays (w, dwdt, dwdx, v), all
        C-contiguous floats of one length."""
        self._read(self._struct, x.size, x.ctypes.data, y.ctypes.data,
                   *(o.ctypes.data for o in out))  # fmt: skip
