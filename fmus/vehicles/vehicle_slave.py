"""VehicleSlave: what the three vehicle FMUs (QuarterCar, Truck18, MovingLoad) share.

Owns the vehicle interface of docs/conventions.md (inputs x, v, y, active and per wheel
road_r, road_drdx, deck_w, deck_dwdt, deck_dwdx, deck_v; outputs per wheel x, y, Fz, Fy, Fx),
activation and deactivation, and the timing of the inputs. An adapter derives from it, builds
its physics in ``make_model`` and adds its own outputs in ``extra_outputs``.

Timing: the inputs are taken as values at the instant they were set, and held to first order
until they are set again: after a step of dt without new inputs, the vehicle is at
x + v·dt and the surface under a wheel at u + (du/dt)·dt. So the per-wheel positions and forces,
which depend directly on the inputs (feed-through, declared in ModelStructure), are always
consistent with the FMU's current time, whether the master sets new inputs before reading them
(Gauss–Seidel) or not (Jacobi).

After a rollback (set FMU state) the inputs a master sets before the next step are the
previous pass's values at the *end* of that step: that is how an iterating master repeats a
step (docs/master.md, ``--iterations``). The surface is then carried *back* over the step with
its rates (u(t) = u(t+h) − (du/dt)·h), so that the repeated step starts from the surface at t
and ends on the values given, instead of running a step ahead of the deck.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fmus.common.slave import VbiSlave
from fmus.vehicles.contact import VehicleInputs

_SURFACE = ["x", "v", "y", "active", "road_r", "road_drdx", "deck_w", "deck_dwdt", "deck_dwdx"]


class VehicleSlave(VbiSlave):
    """Base adapter of a vehicle FMU; subclasses implement ``make_model``."""

    state_attributes = ("vehicle_state", "_age", "_x_step", "_ahead", "_fresh")

    def declare_interface(self, n_wheels: int) -> None:
        """Declare the inputs and outputs every vehicle FMU has (docs/conventions.md)."""
        self.n_wheels = n_wheels
        self.model: Any = None
        self._age = 0.0  # s since the inputs were last set
        self._x_step: float | None = None  # length of the first step after that set
        self._ahead = False  # the set inputs belong to the end of the first step after it
        self._rolled_back = False  # the FMU state was set and no step taken since
        self._fresh = False  # activated at this instant, not stepped yet
        self.add_scalar("x", "input", 0.0, "Position of the front axle along the road", "m")
        self.add_scalar("v", "input", 0.0, "Forward speed", "m/s")
        self.add_scalar("y", "input", 0.0, "Lateral position of the lane centre followed", "m")
        self.add_scalar("active", "input", False, "On the road (else zero loads)", type_=bool)
        n = n_wheels
        self.road_r = self.add_input_array("wheel[{}].road_r", n, "m", "Road elevation, + up")
        self.road_drdx = self.add_input_array("wheel[{}].road_drdx", n, "1", "Road slope dr/dx")
        self.deck_w = self.add_input_array("wheel[{}].deck_w", n, "m", "Deck displacement, + up")
        self.deck_dwdt = self.add_input_array(
            "wheel[{}].deck_dwdt", n, "m/s", "Deck velocity dw/dt at fixed x"
        )
        self.deck_dwdx = self.add_input_array("wheel[{}].deck_dwdx", n, "1", "Deck slope dw/dx")
        self.deck_v = self.add_input_array(
            "wheel[{}].deck_v", n, "m", "Deck lateral displacement, + left"
        )
        self.out_x = self.add_output_array(
            "wheel[{}].x", n, "m", "Contact point along the road", depends_on=["x", "v"]
        )
        self.out_y = self.add_output_array(
            "wheel[{}].y", n, "m", "Contact point, lateral (+ left)", depends_on=["x", "v", "y"]
        )
        self.fz = self.add_output_array(
            "wheel[{}].Fz", n, "N", "Load on the deck, + down", depends_on=_SURFACE
        )
        self.fy = self.add_output_array(
            "wheel[{}].Fy", n, "N", "Lateral force on the deck, + left", depends_on=_SURFACE
        )
        self.fx = self.add_output_array(
            "wheel[{}].Fx", n, "N", "Longitudinal force on the deck, + forward",
            depends_on=_SURFACE,
        )  # fmt: skip

    # ------------------------------------------------------------------ hooks
    def make_model(self) -> Any:
        """Build the physics from the parameters (raise ValueError on a bad one)."""
        raise NotImplementedError

    def extra_outputs(self, inputs: VehicleInputs) -> None:
        """Write the adapter's own outputs (body acceleration, deflections); default none."""

    # ------------------------------------------------------------------ state for rollback
    @property
    def vehicle_state(self) -> dict | None:
        return None if self.model is None else self.model.get_state()

    @vehicle_state.setter
    def vehicle_state(self, state: dict | None) -> None:
        if state is not None and self.model is not None:
            self.model.set_state(state)

    # ------------------------------------------------------------------ input timing
    def inputs_set(self) -> None:
        self._age, self._x_step = 0.0, None
        self._ahead = self._rolled_back

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        super()._set_fmu_state(state)
        self._rolled_back = True  # the next inputs are a repeated step's end values

    def current_inputs(self) -> VehicleInputs:
        """The inputs carried forward to now (first-order hold over ``self._age`` s).

        The surface (road and deck) is carried forward with its rates from when it was set.
        The position ``x`` comes from the traffic model, which a Gauss–Seidel master steps
        before the vehicle, so a freshly set ``x`` already belongs to the end of the coming
        step; it is carried forward at ``v`` only over later steps without a new value
        (docs/master.md). Inputs set after a rollback belong to the end of the coming step,
        the surface included: during that step it is carried back from there.
        """
        v = float(self.v)
        lead = self._x_step or 0.0  # the set x (and, ahead, the surface) belong this far on
        age = self._age - lead if self._ahead else self._age
        if age == 0.0:
            return VehicleInputs(
                float(self.x), v, float(self.y), self.road_r, self.road_drdx, self.deck_w,
                self.deck_dwdt, self.deck_dwdx, self.deck_v,
            )  # fmt: skip
        x_age = max(0.0, self._age - lead)
        return VehicleInputs(
            float(self.x) + v * x_age, v, float(self.y),
            self.road_r + v * self.road_drdx * age, self.road_drdx,
            self.deck_w + (self.deck_dwdt + v * self.deck_dwdx) * age,
            self.deck_dwdt, self.deck_dwdx, self.deck_v,
        )  # fmt: skip

    # ------------------------------------------------------------------ life cycle
    def initialize(self) -> None:
        self.model = self.make_model()
        self.update_outputs()

    def _sync_activation(self, inputs: VehicleInputs) -> None:
        """Follow the ``active`` input; an activation is redone until the first step.

        A Gauss–Seidel master reads the wheel positions (to query the road) before it sets
        the road elevations, so the equilibrium found at the first read may be on stale
        surface inputs: until the vehicle has stepped, it is placed again on every refresh.
        """
        if bool(self.active) and (self._fresh or not self.model.active):
            inputs.check(type(self).__name__)
            self.model.activate(inputs)
            self._fresh = True
        elif not bool(self.active) and self.model.active:
            self.model.deactivate()
            self._fresh = False

    def update_outputs(self) -> None:
        if self.model is None:
            return
        inputs = self.current_inputs()
        self._sync_activation(inputs)
        if self.model.active:
            inputs.check(type(self).__name__)
        xs, ys = self.model.contact_points(inputs)
        fz, fy, fx = self.model.contact_forces(inputs)
        self.out_x[:], self.out_y[:] = xs, ys
        self.fz[:], self.fy[:], self.fx[:] = fz, fy, fx
        self.extra_outputs(inputs)

    def advance(self, current_time: float, step_size: float) -> None:
        if self._ahead and self._x_step is None:
            self._x_step = step_size  # the step the inputs set after a rollback close
        self._rolled_back = False
        inputs = self.current_inputs()
        self._sync_activation(inputs)
        if self.model.active:
            inputs.check(type(self).__name__)
            self.model.step(step_size, inputs)
        self._fresh = False
        if self._x_step is None:
            self._x_step = step_size  # the step the set x closes (see current_inputs)
        self._age += step_size
        # outputs are refreshed lazily (VbiSlave calls update_outputs before they are read)

    def declare_parameters(self, table: dict[str, tuple[Any, str | None, str]]) -> None:
        """Declare parameters from {name: (default, unit, description)}; ints stay Integer."""
        for name, (default, unit, description) in table.items():
            type_ = int if isinstance(default, int | np.integer) else float
            self.add_parameter(name, default, description, unit, type_=type_)
