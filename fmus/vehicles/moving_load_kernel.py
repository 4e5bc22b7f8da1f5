"""The compiled outputs of ``MovingLoadModel``: ctypes binding of moving_load_kernel.c.

``MovingLoadKernel(model)`` points the C parameter struct at the model's loads and offsets;
``bind`` gives the adapter one call struct over its own input and output arrays
(fmus/vehicles/kernel_call.py). The numpy methods of moving_load.py stay the definition.
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

import numpy as np

from fmus.vehicles.kernel_call import VehicleBinding, address

SOURCE = Path(__file__).with_name("moving_load_kernel.c")
_P = ctypes.c_void_p


class _Params(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int), ("loads", _P), ("offsets", _P)]


class MovingLoadKernel(VehicleBinding):
    """The compiled outputs of one model; ``available`` False (and ``reason``) without."""

    prefix, label = "ml", "MovingLoad"

    def __init__(self, model: Any) -> None:
        # model: the MovingLoadModel it steps (its module imports this one: no type here)
        n = model.n_wheels
        super().__init__(SOURCE, model, 3 + 6 * n, 5 * n + 1)
        if not self.available:
            return
        self._keep = [np.ascontiguousarray(model.loads), np.ascontiguousarray(model.wheel_offsets)]
        self.params = _Params(model.n_wheels, *(address(a) for a in self._keep))
        self.n = n

    def use(self, dt: float, v: float) -> None:
        """Nothing depends on the step or the speed."""

    def call_pointers(self) -> dict[str, int | None]:
        return {"params": ctypes.addressof(self.params), "maps": None, "state": None}
