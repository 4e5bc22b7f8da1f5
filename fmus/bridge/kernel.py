"""The compiled step of ``BridgeModel``: ctypes binding of bridge_kernel.c.

``BridgeKernel(model)`` points the C struct at the model's operator tables and state arrays
(all numpy, owned by the model, updated in place), so that ``advance`` and ``read`` cost one
C call each. The numpy methods of ``model.py`` stay the definition; this class only calls
the same arithmetic compiled (fmus/common/kernel.py says where the library comes from).
"""

from __future__ import annotations

import ctypes
import operator
from pathlib import Path
from typing import Any

import numpy as np

from fmus.bridge.params import check_finite_inputs
from fmus.common import kernel as compiled

SOURCE = Path(__file__).with_name("bridge_kernel.c")
_P = ctypes.c_void_p


class _Bridge(ctypes.Structure):
    _fields_ = [
        *((name, ctypes.c_int) for name in
          ("n_nodes", "n_modes", "n_spans", "n_z", "correction", "has_flex")),
        *((name, _P) for name in (
            "node_x", "omega2", "damping", "phi_v", "phi_l", "flex_v", "flex_l")),
        *((name, ctypes.c_int) for name in ("kd_v", "kd_l", "n_free_v", "n_free_l")),
        *((name, _P) for name in (
            "band_v", "band_l", "free_v", "free_l", "mid_phi_w", "mid_phi_v", "mid_static_w",
            "mid_static_v", "support_z",
            "reaction_q", "reaction_qdd", "reaction_load", "q", "qd", "qdd", "f", "f_prev",
            "clock", "w_mid", "v_mid", "a_mid", "w_mid_static", "Rz", "loads", "index")),
        ("cap", ctypes.c_long),
        *((name, _P) for name in
          ("elem_a", "elem_b", "bv_a", "bl_a", "bv_b", "bl_b", "work", "field")),
    ]  # fmt: skip


def _address(array: np.ndarray | None) -> int | None:
    return None if array is None else array.ctypes.data


class BridgeKernel:
    """The compiled ``advance`` and ``read`` of one model; ``available`` False without it."""

    def __init__(self, model: Any) -> None:
        # model: the BridgeModel it steps (its module imports this one: no type here)
        self.library = compiled.load(SOURCE)
        self.available = self.library.available
        self.reason = self.library.reason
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
            s.band_v, s.band_l = own(ops.band_v), own(ops.band_l)
            s.free_v, s.free_l = own(ops.free_v, np.int64), own(ops.free_l, np.int64)
            s.kd_v, s.kd_l = ops.band_v.shape[0] - 1, ops.band_l.shape[0] - 1
            s.n_free_v, s.n_free_l = ops.band_v.shape[1], ops.band_l.shape[1]
            s.field = own(np.zeros(2 * s.n_free_v + s.n_free_l))
        s.support_z = own(ops.support_z, np.int64)
        for name in ("q", "qd", "qdd", "f", "f_prev", "clock"):
            setattr(s, name, _address(getattr(model, name)))  # in place: never rebound
        self.bind_outputs()
        s.work = own(np.zeros(4 * ops.n_modes))
        s.index = _address(model._index)
        self._struct = ctypes.addressof(s)
        self._advance = self.library.function(
            "bridge_advance", [_P, ctypes.c_int, _P, ctypes.c_int, ctypes.c_double], ctypes.c_int
        )
        self._read = self.library.function("bridge_read", [_P, ctypes.c_int, *[_P] * 6])
        self.capacity = -1
        self.bind_buffers()
        self._bound_loads: np.ndarray | None = None
        self._bound_reads: tuple[np.ndarray, ...] = ()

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
        n = max(cap, 1)
        self._scratch = [np.zeros(n, np.int64), np.zeros(n, np.int64)]
        self._scratch += [np.zeros(6 * n), np.zeros(4 * n), np.zeros(6 * n), np.zeros(4 * n)]
        s.elem_a, s.elem_b, s.bv_a, s.bl_a, s.bv_b, s.bl_b = (a.ctypes.data for a in self._scratch)

    def bind(self, loads: np.ndarray, reads: tuple[np.ndarray, ...]) -> None:
        """Remember the addresses of an FMU's arrays, stepped and read every step (an
        address costs a microsecond to ask numpy for): ``loads`` (4, n); ``reads`` the
        points x, y and the outputs w, dwdt, dwdx, v."""
        self._bound_loads, self._loads_address = loads, loads.ctypes.data
        self._bound_reads = reads
        self._read_args = (reads[0].size, *(a.ctypes.data for a in reads))

    def advance(self, loads: np.ndarray, dt: float) -> None:
        """``BridgeModel.advance_loads`` on ``loads`` (4, n <= capacity), C-contiguous."""
        n = loads.shape[1]
        address = self._loads_address if loads is self._bound_loads else loads.ctypes.data
        if self._advance(self._struct, n, address, n, dt):
            check_finite_inputs(loads)  # nothing changed: the step did not happen

    def read(self, x: np.ndarray, y: np.ndarray, *out: np.ndarray) -> None:
        """``BridgeModel.read`` at points (x, y) into the arrays (w, dwdt, dwdx, v), all
        C-contiguous floats of one length."""
        bound = self._bound_reads
        if bound and x is bound[0] and y is bound[1] and all(map(operator.is_, out, bound[2:])):
            self._read(self._struct, *self._read_args)
            return
        self._read(self._struct, x.size, x.ctypes.data, y.ctypes.data,
                   *(o.ctypes.data for o in out))  # fmt: skip
