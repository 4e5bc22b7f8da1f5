"""What the three vehicle kernels share on the Python side: the binding's start and the
adapter's bound call.

``VehicleBinding`` is the base of ``QuarterCarKernel``, ``Truck18Kernel`` and
``MovingLoadKernel``: the model, the sizes of an adapter's input and output arrays, and
``bind``, which checks them and makes the call struct.

A vehicle adapter keeps its inputs in one float array laid out as the kernel's ``*_inputs``
struct (x, v, y, then per wheel road_r, road_drdx, deck_w, deck_dwdt, deck_dwdx, deck_v) and
its outputs in one array laid out as ``*_outputs``; ``BoundCall`` points a C ``*_call``
struct at them and at the model's parameters and state once, so that a step or an output
refresh costs one C call with one pointer argument (ctypes converts each argument anew on
every call: a float costs about 0.2 us, a struct field set from Python about 0.05 us).
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

import numpy as np

from fmus.common import kernel as compiled

_P = ctypes.c_void_p


class VehicleCall(ctypes.Structure):
    """The ``qc_call`` / ``t18_call`` / ``ml_call`` struct of the C kernels (same layout)."""

    _fields_ = [
        ("params", _P),
        ("maps", _P),
        ("state", _P),
        ("inputs", _P),
        ("outputs", _P),
        ("age", ctypes.c_double),  # s since the surface inputs were valid (< 0: ahead)
        ("x_age", ctypes.c_double),  # s since the position x was valid
        ("active", ctypes.c_int),
    ]


class BoundCall:
    """One adapter's call struct and the C functions ``step`` and ``forces`` taking it.

    ``struct`` fields ``age``, ``x_age`` and ``active`` are written before each call;
    ``step(ref)`` and ``forces(ref)`` return 0, or 1 when an input is not finite (or the
    speed negative): the adapter then names it with the numpy check.
    """

    def __init__(self, library: Any, prefix: str, keep: list, **pointers: int | None) -> None:
        self.struct = VehicleCall(**pointers)
        self.ref = ctypes.byref(self.struct)
        self._keep = keep  # the arrays the struct points at
        self.step = library.function(f"{prefix}_call_step", [_P], ctypes.c_int)
        self.forces = library.function(f"{prefix}_call_forces", [_P], ctypes.c_int)

    def point(self, name: str, address: int | None) -> None:
        """Point the struct's ``name`` (maps, state, ...) somewhere else."""
        setattr(self.struct, name, address)


def address(array: np.ndarray) -> int:
    """The data address of a C-contiguous float array (checked: the kernel reads it raw)."""
    if not (array.flags.c_contiguous and array.dtype == np.float64):
        raise ValueError("a kernel array must be C-contiguous float64")
    return array.ctypes.data


class VehicleBinding(compiled.Binding):
    """The binding of one vehicle model's kernel: ``model``, ``n_inputs`` and ``n_outputs``
    (the sizes of the ``*_inputs`` and ``*_outputs`` arrays of an adapter) and ``bind``.

    A subclass names its C functions' ``prefix`` (``<prefix>_call_step``, ...) and its model
    (``label``, in errors), and gives ``call_pointers``.
    """

    prefix = ""
    label = ""

    def __init__(self, source: str | Path, model: Any, n_inputs: int, n_outputs: int) -> None:
        super().__init__(source)
        self.model = model
        self.n_inputs, self.n_outputs = n_inputs, n_outputs

    def call_pointers(self) -> dict[str, int | None]:
        """The ``params``, ``maps`` and ``state`` addresses of the call struct."""
        raise NotImplementedError

    def bind(self, inputs: np.ndarray, outputs: np.ndarray) -> BoundCall:
        """A call struct over an adapter's ``inputs`` (n_inputs) and ``outputs`` (n_outputs)."""
        if inputs.shape != (self.n_inputs,) or outputs.shape != (self.n_outputs,):
            n_in, n_out = self.n_inputs, self.n_outputs
            raise ValueError(f"{self.label} kernel: {n_in} inputs and {n_out} outputs")
        return BoundCall(self.library, self.prefix, [self, inputs, outputs],
                         **self.call_pointers(), inputs=address(inputs),
                         outputs=address(outputs))  # fmt: skip
