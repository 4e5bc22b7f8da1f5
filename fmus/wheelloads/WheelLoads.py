"""FMU adapter of fmus/wheelloads/fleet.py: the wheel loads of the traffic on the deck.

Given the Traffic FMU's slots (active, x, v, y), outputs every wheel's contact point and its
load on the deck: each vehicle's own dynamics on the FMU's road (``vehicles`` true), or its
static wheel loads at its nominal wheel positions (``vehicles`` false: the loads of the static
response Rs). The deck under each wheel (inputs ``wheel[i].deck_w``, ``deck_dwdt``,
``deck_dwdx``, ``deck_v``, as a vehicle FMU's) is what the vehicles ride: left unconnected
(zero, a rigid deck) the loads are the one-way equivalent dynamic wheel loads; connected to
the Bridge FMU's slot outputs the coupling is two-way. The road is the Road FMU's (the same
parameters, prefixed ``road.``), the vehicles the Truck18 and QuarterCar FMUs' (prefixed
``heavy.``, ``light.``, ``car.``).

Structural parameters (resources/structure.json): ``n_slots_heavy``, ``n_slots_light``,
``n_slots_car``, exactly as the Traffic FMU's. The variables are listed in
docs/traffic_on_bridge.md and docs/interfaces.md.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pythonfmu.enums import Fmi2Status

from fmus.common.slave import VbiSlave
from fmus.road.parameters import ROAD_PARAMETERS, declare_road_parameters, road_model
from fmus.vehicles.quarter_car import LIGHT_TRUCK
from fmus.vehicles.QuarterCar import PARAMETERS as QUARTER_CAR
from fmus.vehicles.Truck18 import PARAMETERS as TRUCK18
from fmus.wheelloads.fleet import TYPE_NAMES, Fleet, FleetConfig

DEFAULT_SLOTS = {"n_slots_heavy": 14, "n_slots_light": 20, "n_slots_car": 30}
#: traffic type -> the prefix of its vehicles' parameters and their table (default, unit, text)
VEHICLES = {
    1: (TYPE_NAMES[1], {k: v for k, v in TRUCK18.items() if k != "seed"}),
    2: (TYPE_NAMES[2], {k: (getattr(LIGHT_TRUCK, k), *v[1:]) for k, v in QUARTER_CAR.items()}),
    3: (TYPE_NAMES[3], QUARTER_CAR),
}


class WheelLoads(VbiSlave):
    """Wheel loads of the vehicles in traffic slots: their own dynamics, or static."""

    description = (
        "Wheel loads of the traffic on the deck: each vehicle's own dynamics on the road "
        "riding the deck fed back under its wheels (fully coupled), or a rigid deck when the "
        "deck inputs are left unconnected (equivalent dynamic wheel loads), or static loads"
    )
    author = "vbi-cosim"
    state_attributes = ("fleet_state",)

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)
        n = [int(self.structure.get(k, d)) for k, d in DEFAULT_SLOTS.items()]
        for (key, _), value in zip(DEFAULT_SLOTS.items(), n, strict=True):
            if value < 0:
                raise ValueError(f"WheelLoads: structure {key} = {value} must be >= 0")
        self.slot_types = tuple(t for t, count in zip((1, 2, 3), n, strict=True)
                                for _ in range(count))  # fmt: skip
        p = self.add_parameter
        p("vehicles", True, "Each vehicle's own dynamics on the road (false: static loads)",
          type_=bool)  # fmt: skip
        p("seed", 1, "Seed of the trucks' S paths (each slot's truck its own, fleet.truck_seed)",
          type_=int)  # fmt: skip
        p("substep", 1e-3, "Longest integration step of a vehicle", "s")
        p("park_x", -1000.0, "Position of the wheels of an empty slot (off the deck)", "m")
        p("count_from", 0.0, "Start of the stretch where wheels are counted (lift-off)", "m")
        p("count_to", 350.0, "End of the stretch where wheels are counted (lift-off)", "m")
        declare_road_parameters(self, "road.")
        for prefix, table in VEHICLES.values():
            for name, (default, unit, text) in table.items():
                type_ = int if isinstance(default, int) else float
                p(f"{prefix}.{name}", default, f"{prefix}: {text}", unit, type_=type_)

        n_all = len(self.slot_types)
        self.active = self.add_input_array(
            "slot[{}].active", n_all, None, "Slot holds a vehicle", start=False, type_=bool
        )
        self.x = self.add_input_array("slot[{}].x", n_all, "m", "Front-axle position")
        self.v = self.add_input_array("slot[{}].v", n_all, "m/s", "Speed (>= 0)")
        self.y = self.add_input_array("slot[{}].y", n_all, "m", "Lateral lane-centre position")
        n_w = sum(4 if t == 1 else 1 for t in self.slot_types)
        self.deck = np.zeros((4, n_w))  # the rows of one array: the fleet reads it in place
        deck = (("deck_w", "m", "Deck displacement under the wheel, + up"),
                ("deck_dwdt", "m/s", "Deck velocity dw/dt at fixed x under the wheel"),
                ("deck_dwdx", "1", "Deck slope dw/dx under the wheel"),
                ("deck_v", "m", "Deck lateral displacement under the wheel, + left"))  # fmt: skip
        for row, (name, unit, text) in enumerate(deck):
            self.add_input_array(f"wheel[{{}}].{name}", n_w, unit, text, storage=self.deck[row])
        inputs = ["active", "x", "v", "y"]
        loaded = inputs + ["deck_w", "deck_dwdt", "deck_dwdx", "deck_v"]
        o = self.add_output_array
        self.wx = o("wheel[{}].x", n_w, "m", "Contact point along the road", depends_on=inputs)
        self.wy = o("wheel[{}].y", n_w, "m", "Contact point, lateral (+ left)", depends_on=inputs)
        self.fz = o("wheel[{}].Fz", n_w, "N", "Load on the deck, + down", depends_on=loaded)
        self.fy = o("wheel[{}].Fy", n_w, "N", "Lateral force on the deck, + y", depends_on=loaded)
        self.fz_static = o("wheel[{}].Fz_static", n_w, "N", "Static part of Fz", depends_on=inputs)
        self.add_scalar(
            "n_active", "output", 0, "Active slots now", type_=int, depends_on=["active"]
        )
        self.add_scalar("lift_off_steps", "output", 0,
                        "Wheel-steps with no load (in the air) on the counted stretch",
                        type_=int)  # fmt: skip
        self.add_scalar("wheel_steps", "output", 0, "Wheel-steps on the counted stretch",
                        type_=int)  # fmt: skip
        self.fleet: Fleet | None = None
        self._stepped = False  # until the first step, the vehicles follow the inputs set

    # ------------------------------------------------------------------ physics
    def initialize(self) -> None:
        parameters = {
            t: {name: getattr(self, f"{prefix}_{name}") for name in table}
            for t, (prefix, table) in VEHICLES.items()
        }
        road = None
        if self.vehicles:
            values = {name: getattr(self, f"road_{name}") for name, *_ in ROAD_PARAMETERS}
            road, _ = road_model(values, resources=self.resources, component="WheelLoads: road")
        config = FleetConfig(
            slot_types=self.slot_types, parameters=parameters, seed=int(self.seed),
            substep=float(self.substep), park_x=float(self.park_x), dynamics=bool(self.vehicles),
        )  # fmt: skip
        self.fleet = Fleet(config, road)
        self.fleet.count_on = (float(self.count_from), float(self.count_to))
        self.fleet.use_outputs(self.wx, self.wy, self.fz, self.fy, self.fz_static)
        self.fleet.use_deck(self.deck)
        if self.vehicles and self.fleet.kernel is None:
            self.log(f"WheelLoads: the Python fleet runs: {self.fleet.kernel_reason}",
                     Fmi2Status.ok)  # fmt: skip
        self.update_outputs()

    def update_outputs(self) -> None:
        # Until the first step, the vehicles are placed in equilibrium where the slots say
        # (the master sets the traffic's first values after initialisation); afterwards the
        # outputs are those of the last step, on the deck set since (a feed-through).
        if self.fleet is None:
            return
        if self._stepped:
            self.fleet.refresh(np.asarray(self.active, dtype=bool), self.x, self.v, self.y)
            return
        self.fleet.place(np.asarray(self.active, dtype=bool), self.x, self.v, self.y)
        self._publish()

    def advance(self, current_time: float, step_size: float) -> None:
        self.fleet.step(step_size, np.asarray(self.active, dtype=bool), self.x, self.v, self.y)
        self._stepped = True
        self._publish()

    def _publish(self) -> None:
        self.n_active = int(np.count_nonzero(self.active))
        self.lift_off_steps, self.wheel_steps = self.fleet.lift_off_steps, self.fleet.wheel_steps

    # ------------------------------------------------------------------ FMU state
    @property
    def fleet_state(self) -> dict[str, Any] | None:
        """The vehicles' states, saved and restored by get/set FMU state."""
        if self.fleet is None:
            return None
        return {"fleet": self.fleet.get_state(), "stepped": self._stepped}

    @fleet_state.setter
    def fleet_state(self, state: dict[str, Any] | None) -> None:
        if state is not None and self.fleet is not None:
            self.fleet.set_state(state["fleet"])
            self._stepped = state["stepped"]
