"""The state round trip every vehicle model's tests make (quarter car, truck).

A master that iterates rolls a step back with ``set_state`` of what ``get_state`` saved
before it: the repeated step must be the first one bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from fmus.vehicles.contact import VehicleInputs


def assert_step_repeats_after_set_state(
    model: Any, inputs: VehicleInputs, dt: float, observed: Callable[[Any], np.ndarray]
) -> None:
    """Save ``model``'s state, step it ``dt`` s on ``inputs``, restore the state and step
    again: ``observed(model)`` (its state vector) must be equal after both steps."""
    saved = model.get_state()
    model.step(dt, inputs)
    first = observed(model).copy()
    model.set_state(saved)
    model.step(dt, inputs)
    np.testing.assert_array_equal(observed(model), first)
