"""The compiled road query: ctypes binding of road_kernel.c.

``RoadKernel(model)`` points a C ``road_profile_t`` at the model's tables (the interval cubics,
the sorted line positions), all numpy arrays owned by the model; ``bind`` names fixed query
arrays once, so that the Road FMU's step is one C call with one argument. The numpy code of
``RoadModel.query`` stays the definition; this file only calls the same arithmetic compiled
(fmus/common/kernel.py says where the library comes from). road_kernel.c's header describes
the C API, for kernels that query the road for many wheels at once.
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

import numpy as np

from fmus.common import kernel as compiled

SOURCE = Path(__file__).with_name("road_kernel.c")
_P = ctypes.c_void_p
_I = ctypes.c_int64


class _Profile(ctypes.Structure):
    _fields_ = [
        ("n_lines", _I),
        ("n_cells", _I),
        ("x0", ctypes.c_double),
        ("dx", ctypes.c_double),
        ("cubics", _P),
        ("y_sorted", _P),
        ("inverse_gaps", _P),
        ("order", _P),
        ("nearest", _I),
    ]


class _Points(ctypes.Structure):
    _fields_ = [("profile", _P), ("n", _I), ("x", _P), ("y", _P), ("r", _P), ("drdx", _P)]


class BoundQuery:
    """``road_points`` on fixed arrays: ``call(arg)`` is the query, its result the count of
    points off the road (negative: a point is not finite). The arrays must stay alive and in
    place (the Road FMU's variables are)."""

    def __init__(self, kernel: RoadKernel, arrays: tuple[np.ndarray, ...]) -> None:
        for a in arrays:
            if a.dtype != np.float64 or not a.flags.c_contiguous or a.shape != arrays[0].shape:
                raise ValueError("Road: bound arrays must be C-contiguous floats of one shape")
        self.arrays = arrays  # kept alive with the struct that points at them
        x, y, r, drdx = (a.ctypes.data for a in arrays)
        self.struct = _Points(kernel.profile_address, arrays[0].size, x, y, r, drdx)
        self.kernel = kernel  # and the profile it points at
        self.call = kernel.points
        self.arg = ctypes.addressof(self.struct)


class RoadKernel(compiled.Binding):
    """The compiled query of one model's profile; ``available`` False without it."""

    def __init__(self, model: Any) -> None:
        # model: the RoadModel it steps (its module imports this one: no type here)
        super().__init__(SOURCE)
        if not self.available:
            return
        n_lines, n_points = model.r.shape
        self._keep = [
            np.ascontiguousarray(model._cubics(), dtype=float),
            np.ascontiguousarray(model._y_sorted, dtype=float),
            np.ascontiguousarray(model._inverse_gaps, dtype=float),
            np.ascontiguousarray(model._order, dtype=np.int64),
        ]
        cubics, y_sorted, inverse_gaps, order = (a.ctypes.data for a in self._keep)
        self.profile = _Profile(
            n_lines,
            n_points - 1,
            model.x0,
            model.dx,
            cubics,
            y_sorted,
            inverse_gaps,
            order,
            int(model.config.lateral == "nearest"),
        )
        self.profile_address = ctypes.addressof(self.profile)
        self.query_address = ctypes.cast(self.library.lib["road_query"], _P).value
        self._query = self.library.function("road_query", [_P, _I, _P, _P, _P, _P], _I)
        self.points = self.library.function("road_points", [_P], _I)

    def query(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """(r m, dr/dx 1, points off the road) at points (x, y) m of one shape; the count is
        negative (-1 - k) if point k is not finite (r and dr/dx are then not computed)."""
        xs = np.ascontiguousarray(x, dtype=float)
        ys = np.ascontiguousarray(y, dtype=float)
        r, drdx = np.empty_like(xs), np.empty_like(xs)
        n = self._query(self.profile_address, xs.size, xs.ctypes.data, ys.ctypes.data,
                        r.ctypes.data, drdx.ctypes.data)  # fmt: skip
        return r, drdx, int(n)

    def bind(self, x: np.ndarray, y: np.ndarray, r: np.ndarray, drdx: np.ndarray) -> BoundQuery:
        """The query of the fixed arrays x, y (m) into r (m), drdx (1)."""
        return BoundQuery(self, (x, y, r, drdx))
