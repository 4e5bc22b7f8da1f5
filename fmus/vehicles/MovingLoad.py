"""FMU adapter of fmus/vehicles/moving_load.py: constant axle loads, no dynamics.

The number of axles is structural: ``resources/structure.json`` key ``n_axles`` (default 1).
Axle i has parameters ``axle[i].P`` (N, + down) and ``axle[i].offset`` (m behind the front
axle, >= 0). Each axle is one "wheel" of the vehicle interface, on the lane centre.
"""

from __future__ import annotations

import numpy as np

from fmus.vehicles.moving_load import MovingLoadModel
from fmus.vehicles.vehicle_slave import VehicleSlave

DEFAULT_LOAD = 100_000.0  # N per axle
DEFAULT_SPACING = 4.0  # m between consecutive axles


class MovingLoad(VehicleSlave):
    """n constant point loads moving with the vehicle (the classical moving-force model)."""

    description = "Moving constant axle loads (moving-force model, no vehicle dynamics)"
    author = "vbi-cosim"

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)
        n = int(self.structure.get("n_axles", 1))
        if n < 1:
            raise ValueError(f"MovingLoad: structure n_axles = {n} must be >= 1")
        self.n_axles = n
        for i in range(1, n + 1):
            self.add_parameter(f"axle[{i}].P", DEFAULT_LOAD, f"Load of axle {i}, + down", "N")
            self.add_parameter(
                f"axle[{i}].offset", DEFAULT_SPACING * (i - 1),
                f"Distance of axle {i} behind the front axle", "m",
            )  # fmt: skip
        self.declare_interface(n, n_extra=1)  # the outputs of moving_load_kernel.c
        self.add_scalar(
            "total_load", "output", 0.0, "Sum of the loads on the deck", "N",
            depends_on=["active"], storage=self.output_storage(),
        )  # fmt: skip

    def make_model(self) -> MovingLoadModel:
        loads = np.array([getattr(self, f"axle[{i}]_P") for i in range(1, self.n_axles + 1)])
        offsets = np.array([getattr(self, f"axle[{i}]_offset") for i in range(1, self.n_axles + 1)])
        return MovingLoadModel(loads, offsets, component="MovingLoad", compiled=self.compiled())

    def extra_outputs(self, inputs: object) -> None:
        self._out[-1] = self.fz.sum()
