"""Moving constant axle loads: the classical moving-force model, without vehicle dynamics.

Owns the physics of the MovingLoad FMU, used for Frýba's moving-force benchmark and as the
"no interaction" reference in comparisons. Axle i is ``offset_i`` m behind the front axle
(offset_1 is normally 0) and presses the deck with the constant load ``P_i`` N (+ down)
while the vehicle is active; the surface inputs are accepted but do not change the loads.
The adapter's outputs also run compiled (``moving_load_kernel.c``), the same numbers.
"""

from __future__ import annotations

import numpy as np

from fmus.vehicles.contact import VehicleInputs, check_parameters
from fmus.vehicles.moving_load_kernel import MovingLoadKernel


class MovingLoadModel:
    """n constant point loads moving with the vehicle.

    Parameters
    ----------
    loads : array_like
        Axle loads P_i, N (> 0 each).
    offsets : array_like
        Distances of the axles behind the front axle, m (>= 0 each).
    component : str
        Name used in error messages.
    compiled : bool
        Give the adapter the compiled outputs when they are available.
    """

    def __init__(
        self,
        loads: np.ndarray,
        offsets: np.ndarray,
        component: str = "MovingLoad",
        compiled: bool = True,
    ) -> None:
        loads = np.asarray(loads, dtype=float)
        offsets = np.asarray(offsets, dtype=float)
        if loads.shape != offsets.shape or loads.ndim != 1 or loads.size == 0:
            raise ValueError(
                f"{component}: {loads.size} axle loads but {offsets.size} offsets given"
            )
        check_parameters(
            component,
            positive={f"axle[{i + 1}].P": p for i, p in enumerate(loads)},
            non_negative={f"axle[{i + 1}].offset": d for i, d in enumerate(offsets)},
        )
        self.loads = loads
        self.wheel_offsets = offsets
        self.wheel_lateral = np.zeros_like(offsets)
        self.n_wheels = loads.size
        self.active = False
        kernel = MovingLoadKernel(self) if compiled else None
        self.kernel_reason = "compiled=False" if kernel is None else kernel.reason
        self.kernel = kernel if kernel is not None and kernel.available else None

    def activate(self, inputs: VehicleInputs) -> None:
        """On the road: the loads apply from now on."""
        self.active = True

    def deactivate(self) -> None:
        """Off the road: zero loads."""
        self.active = False

    def step(self, dt: float, inputs: VehicleInputs) -> None:
        """Nothing evolves: the loads are constant."""

    def contact_forces(self, inputs: VehicleInputs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Fz, Fy, Fx), N, on the deck: (P_i, 0, 0) while active, zeros otherwise."""
        z = np.zeros(self.n_wheels)
        return (self.loads.copy() if self.active else z.copy()), z.copy(), z

    def contact_points(self, inputs: VehicleInputs) -> tuple[np.ndarray, np.ndarray]:
        """Road coordinates (x, y), m, of the axles (on the lane centre)."""
        return inputs.x - self.wheel_offsets, np.full(self.n_wheels, inputs.y)

    def get_state(self) -> dict:
        """Everything that evolves, for FMU get/set state."""
        return {"active": self.active}

    def set_state(self, state: dict) -> None:
        """Restore what ``get_state`` returned."""
        self.active = bool(state["active"])
