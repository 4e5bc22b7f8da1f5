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

from fmus.common import kernel as compiled
from fmus.vehicles.kernel_call import BoundCall, address

SOURCE = Path(__file__).with_name("moving_load_kernel.c")
_P = ctypes.c_void_p


class _Params(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int), ("loads", _P), ("offsets", _P)]


class MovingLoadKernel(compiled.Binding):
    """The compiled outputs of one model; ``available`` False (and ``reason``) without."""

    def __init__(self, model: Any) -> None:
        # model: the MovingLoadModel it steps (its module imports this one: no type here)
        super().__init__(SOURCE)
        if not self.available:
            return
        self._keep = [np.ascontiguousarray(model.loads), np.ascontiguousarray(model.wheel_offsets)]
        self.params = _Params(model.n_wheels, *(address(a) for a in self._keep))
        self.n = model.n_wheels
        self.n_inputs, self.n_outputs = 3 + 6 * self.n, 5 * self.n + 1

    def use(self, dt: float, v: float) -> None:
        """Nothing depends on the step or the speed."""

    def bind(self, inputs: np.ndarray, outputs: np.ndarray) -> BoundCall:
        """A call struct over an adapter's ``inputs`` (3 + 6 n) and ``outputs`` (5 n + 1)."""
        if inputs.shape != (self.n_inputs,) or outputs.shape != (self.n_outputs,):
            n_in, n_out = self.n_inputs, self.n_outputs
            raise ValueError(f"MovingLoad kernel: {n_in} inputs and {n_out} outputs")
        return BoundCall(
            self.library, "ml", [self, inputs, outputs], params=ctypes.addressof(self.params),
            maps=None, state=None, inputs=address(inputs), outputs=address(outputs),
        )  # fmt: skip
