"""What the three vehicle kernels share on the Python side: the adapter's bound call.

A vehicle adapter keeps its inputs in one float array laid out as the kernel's ``*_inputs``
struct (x, v, y, then per wheel road_r, road_drdx, deck_w, deck_dwdt, deck_dwdx, deck_v) and
its outputs in one array laid out as ``*_outputs``; ``BoundCall`` points a C ``*_call``
struct at them and at the model's parameters and state once, so that a step or an output
refresh costs one C call with one pointer argument (ctypes converts each argument anew on
every call: a float costs about 0.2 us, a struct field set from Python about 0.05 us).
"""

from __future__ import annotations

import ctypes
from typing import Any

import numpy as np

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
