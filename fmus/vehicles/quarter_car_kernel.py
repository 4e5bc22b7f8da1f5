"""The compiled step of ``QuarterCarModel``: ctypes binding of quarter_car_kernel.c.

``QuarterCarKernel(model)`` points the C structs at the model's parameters, its exact maps
for the step size (``QuarterCarModel.maps``, scipy expm) and its state array (updated in
place). ``step_inputs`` runs ``QuarterCarModel.step`` on a ``VehicleInputs`` through C (the
model's public path); ``bind`` gives the adapter one call struct over its own input and
output arrays (fmus/vehicles/kernel_call.py). The numpy methods of quarter_car.py stay the
definition (fmus/common/kernel.py says where the library comes from).
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

import numpy as np

from fmus.vehicles.contact import VehicleInputs
from fmus.vehicles.kernel_call import VehicleBinding, address

SOURCE = Path(__file__).with_name("quarter_car_kernel.c")
_P = ctypes.c_void_p
_D = ctypes.c_double
#: qc_inputs: x, v, y, then road_r, road_drdx, deck_w, deck_dwdt, deck_dwdx, deck_v
N_INPUTS = 9
#: qc_outputs: wheel x, y, Fz, Fy, Fx, then body_z, body_az, susp_ext, tyre_comp
N_OUTPUTS = 9


class _Params(ctypes.Structure):
    _fields_ = [(name, _D) for name in ("ms", "mu", "ks", "cs", "kt", "ct", "t0")]


class _Maps(ctypes.Structure):
    _fields_ = [("dt", _D), ("maps", _P)]


def pack_inputs(inputs: VehicleInputs, out: np.ndarray) -> np.ndarray:
    """``inputs`` (VehicleInputs) in the layout of ``qc_inputs`` / ``t18_inputs``."""
    n = inputs.road_r.size
    out[0], out[1], out[2] = inputs.x, inputs.v, inputs.y
    rows = (inputs.road_r, inputs.road_drdx, inputs.deck_w, inputs.deck_dwdt, inputs.deck_dwdx,
            inputs.deck_v)  # fmt: skip
    for k, row in enumerate(rows):
        out[3 + k * n : 3 + (k + 1) * n] = row
    return out


class QuarterCarKernel(VehicleBinding):
    """The compiled ``step`` of one model; ``available`` False (and ``reason``) without it."""

    prefix, label = "qc", "QuarterCar"

    def __init__(self, model: Any) -> None:
        # model: the QuarterCarModel it steps (its module imports this one: no type here)
        super().__init__(SOURCE, model, N_INPUTS, N_OUTPUTS)
        if not self.available:
            return
        p = model.p
        self.params = _Params(p.ms, p.mu, p.ks, p.cs, p.kt, p.ct, model.t0)
        self.maps = _Maps(0.0, None)
        self.dt = 0.0  # the step the maps are for (0: none yet)
        self._maps_array: np.ndarray | None = None
        self._scratch = np.zeros(N_INPUTS)
        self._state = address(model.state)
        self._step = self.library.function("qc_step", [_P, _P, _P, _P, _D], ctypes.c_int)

    def use(self, dt: float, v: float = 0.0) -> None:
        """Point the maps at those of the step ``dt`` s (computed once per step size); the
        quarter car's maps do not depend on the speed ``v``."""
        if dt != self.dt:
            self._maps_array = self.model.maps(dt)
            self.maps.maps = address(self._maps_array)
            self.maps.dt = self.dt = dt

    def step_inputs(self, inputs: VehicleInputs, dt: float) -> None:
        """``QuarterCarModel.step(dt, inputs)`` in C."""
        self.use(dt)
        scratch = pack_inputs(inputs, self._scratch)
        if self._step(ctypes.byref(self.params), ctypes.byref(self.maps), self._state,
                      scratch.ctypes.data, 0.0):  # fmt: skip
            # a non-finite input: what the numpy step gives (the adapters check before)
            u0, udot, _ = inputs.surface()
            m = self.model
            m.state[:] = m.integrate(m.state, float(u0[0]), float(udot[0]), dt)

    def call_pointers(self) -> dict[str, int | None]:
        return {"params": ctypes.addressof(self.params), "maps": ctypes.addressof(self.maps),
                "state": self._state}  # fmt: skip
