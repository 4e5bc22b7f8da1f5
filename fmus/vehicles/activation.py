"""When a vehicle FMU puts its model on the road: the activation timing of every vehicle adapter.

The FMI 2.0 vehicles (``vehicle_slave.VehicleSlave``) and the FMI 3.0 quarter car
(fmus/vehicles_fmi3) follow one rule (docs/vehicles.md, "Activation"):

- an activated vehicle is placed in static equilibrium on the surface inputs it holds, and
  placed again at every refresh of its outputs until it has stepped: a Gauss–Seidel master
  reads the wheel positions (to query the road) before it sets the road under them;
- a vehicle activated during the run holds the surface of the place it was parked at (the road
  under its new wheels can only come after it has told where they are, whatever the master):
  its first step places it and integrates nothing, and it is placed again, on the surface of
  its new place, when the next step starts;
- a deactivated vehicle drops its state (``deactivate``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from fmus.vehicles.contact import VehicleInputs


class Activation:
    """The activation timing of one vehicle FMU (plain attributes: an FMU state copies it).

    Attributes
    ----------
    fresh : bool
        Activated and not stepped yet: placed again at every ``sync``.
    placing : bool
        Activated during the run: the coming step only places the vehicle.
    started : bool
        A step has been taken.
    """

    def __init__(self) -> None:
        self.fresh = False
        self.placing = False
        self.started = False

    def sync(
        self, active: bool, model: Any, inputs: Callable[[], VehicleInputs], component: str
    ) -> None:
        """Follow the ``active`` input: (re)place ``model`` (a vehicle model with ``active``,
        ``activate(inputs)`` and ``deactivate()``) on ``inputs()``, or take it off the road.
        A bad input raises ValueError naming ``component``."""
        if active and (self.fresh or not model.active):
            held = inputs()
            held.check(component)
            if not model.active:
                self.placing = self.started
            model.activate(held)
            self.fresh = True
        elif not active and model.active:
            model.deactivate()
            self.fresh = False

    def integrates(self) -> bool:
        """At a step, after ``sync``: whether the model integrates over it (not on the step
        that only places a vehicle activated during the run)."""
        self.started = True
        if self.placing:
            self.placing = False
            return False
        self.fresh = False
        return True
