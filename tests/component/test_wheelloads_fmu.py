"""The built WheelLoads FMU through fmpy: the fleet's numbers, its feed-through, its errors.

- Variables: names, causality, units, counts from the structure; ModelStructure: the wheels'
  contact points depend on the slot inputs, their loads on the deck under them as well.
- Stepped through fmpy on a rough road, under a moving deck set between the steps as a master
  sets the bridge's outputs, every output equals fmus/wheelloads/fleet.py stepped by hand in
  the same order (the FMU adds the FMI adapter only); the same in static mode
  (``vehicles`` false: the nominal wheel positions and the weights).
- A saved FMU state, restored, repeats the steps exactly (the master's iterated steps).
- A parameter changes a vehicle's static load; a NaN input fails the step with a one-line
  FMI error.
"""

from __future__ import annotations

import numpy as np
import pytest

from fmus.road.parameters import ROAD_PARAMETERS, road_model
from fmus.wheelloads.fleet import Fleet, FleetConfig
from orchestrator.errors import VbiError
from orchestrator.fmu import FmuDescription, FmuInstance

G = 9.81
SLOTS = {"n_slots_heavy": 2, "n_slots_light": 1, "n_slots_car": 2}
TYPES = (1, 1, 2, 3, 3)
N_SLOTS, N_WHEELS = 5, 2 * 4 + 1 + 2
ROAD = {"seed": 4, "roughness_mode": 3, "class_given": 4}  # class D: lively loads
FIELDS = ("x", "y", "Fz", "Fy", "Fz_static")
DECK = ("w", "dwdt", "dwdx", "v")
DT = 5e-3


@pytest.fixture(scope="module")
def fmu(fmu_builder):
    return FmuDescription(fmu_builder("fmus/wheelloads/WheelLoads.py", structure=SLOTS))


class WheelLoads:
    """One initialised instance of the FMU with by-name helpers."""

    def __init__(self, description: FmuDescription, **params):
        self.fmu = FmuInstance("wl", description)
        self.fmu.setup(0.0, None)
        for key, value in params.items():
            self.fmu.set_start_value(key, value)
        self.fmu.exit_initialization()
        self.t = 0.0

    def set_slots(self, active, x, v, y):
        for k in range(N_SLOTS):
            self.fmu.set_start_value(f"slot[{k + 1}].active", bool(active[k]))
            for name, values in (("x", x), ("v", v), ("y", y)):
                self.fmu.set_start_value(f"slot[{k + 1}].{name}", float(values[k]))

    def set_deck(self, deck):
        for row, name in enumerate(DECK):
            for j in range(N_WHEELS):
                self.fmu.set_start_value(f"wheel[{j + 1}].deck_{name}", float(deck[row, j]))

    def wheels(self, field):
        return np.array([self.fmu.get_value(f"wheel[{j}].{field}")
                         for j in range(1, N_WHEELS + 1)])  # fmt: skip

    def step(self):
        self.fmu.do_step(self.t, DT)
        self.t += DT

    def close(self):
        self.fmu.terminate_and_free()


def fleet_of(vehicles: bool) -> Fleet:
    """The fleet the FMU runs, made by hand: the FMU's default vehicles, its road."""
    values = {name: default for name, default, *_ in ROAD_PARAMETERS}
    road = road_model({**values, **ROAD})[0] if vehicles else None
    return Fleet(FleetConfig(slot_types=TYPES, dynamics=vehicles), road)


def slot_states(n_steps: int):
    """Slot inputs at each communication point: two lanes, varying speeds, one vehicle that
    leaves (slot 2 at step 60) and one that arrives (slot 5 at step 30)."""
    v0 = np.array([25.0, 31.0, 18.0, 33.0, 27.0])
    y = np.array([-1.875, 1.875, 1.0, -1.875, 1.875])
    x = np.array([12.5, 40.0, 55.3, -1.0, 20.0])
    for n in range(n_steps + 1):
        active = np.array([True, n < 60, True, True, n >= 30])
        v = v0 * (1.0 + 0.1 * np.sin(0.05 * n + np.arange(N_SLOTS)))
        yield active, x.copy(), v, y
        x = x + v * DT


def moving_deck(wheel_x: np.ndarray, t: float) -> np.ndarray:
    """A deck wave under the wheels (rows w, dw/dt, dw/dx, v), as a bridge's outputs."""
    k, omega, a = 2 * np.pi / 30.0, 2 * np.pi * 1.2, 3e-3
    phase = k * wheel_x - omega * t
    return np.array([-a * (1 + np.sin(phase)), -a * omega * -np.cos(phase),
                     -a * k * np.cos(phase), 1e-4 * np.sin(phase)])  # fmt: skip


def test_variables_units_counts_and_dependencies(fmu):
    md = fmu.model_description
    by_name = {v.name: v for v in md.modelVariables}
    assert sum(n.startswith("slot[") and n.endswith(".x") for n in by_name) == N_SLOTS
    assert f"wheel[{N_WHEELS}].Fz" in by_name and f"wheel[{N_WHEELS + 1}].Fz" not in by_name
    for name, causality, unit in (
        ("slot[1].x", "input", "m"), ("slot[5].v", "input", "m/s"),
        ("wheel[11].Fz", "output", "N"), ("wheel[3].y", "output", "m"),
        ("wheel[2].deck_w", "input", "m"), ("wheel[2].deck_dwdt", "input", "m/s"),
        ("wheel[2].deck_dwdx", "input", "1"), ("road.phi_n0_given", "parameter", "m3"),
        ("heavy.m_t", "parameter", "kg"), ("car.ms", "parameter", "kg"),
        ("substep", "parameter", "s"),
    ):  # fmt: skip
        assert by_name[name].causality == causality and by_name[name].unit == unit, name
    assert by_name["slot[2].active"].type == "Boolean"
    slot_inputs = {n for n, v in by_name.items() if v.causality == "input" and n.startswith("slot")}
    deck = ("deck_w", "deck_dwdt", "deck_dwdx", "deck_v")
    deck_inputs = {n for n, v in by_name.items()
                   if v.causality == "input" and n.split(".")[-1] in deck}  # fmt: skip
    for unknown in md.outputs:
        name, deps = unknown.variable.name, {d.name for d in unknown.dependencies}
        if name.endswith((".x", ".y", ".Fz_static")):
            assert deps == slot_inputs, name
        elif name.endswith((".Fz", ".Fy")):
            assert deps == slot_inputs | deck_inputs, name  # feed-through of the deck


@pytest.mark.parametrize("vehicles", [True, False])
def test_the_fmu_steps_as_the_fleet_stepped_by_hand(fmu, vehicles):
    road = {f"road.{k}": v for k, v in ROAD.items()}
    inst = WheelLoads(fmu, vehicles=vehicles, count_from=0.0, count_to=350.0, **road)
    fleet = fleet_of(vehicles)
    fleet.count_on = (0.0, 350.0)
    try:
        states = slot_states(120)
        active, x, v, y = next(states)
        # a master's initial exchange: the slots set, the loads read, the deck under the
        # wheels set, the loads read again (before its first step the FMU places the
        # vehicles anew on every read)
        inst.set_slots(active, x, v, y)
        fleet.place(active, x, v, y)
        np.testing.assert_allclose(inst.wheels("x"), fleet.wheel_x, rtol=1e-12)
        deck = moving_deck(fleet.wheel_x, 0.0)
        inst.set_deck(deck)
        fleet.deck[:] = deck
        fleet.place(active, x, v, y)
        np.testing.assert_allclose(inst.wheels("Fz"), fleet.fz, rtol=1e-12)
        for n, (active, x, v, y) in enumerate(states, start=1):
            inst.set_slots(active, x, v, y)
            inst.step()
            fleet.step(DT, active, x, v, y)
            deck = moving_deck(fleet.wheel_x, n * DT)  # the bridge's outputs at t + h
            inst.set_deck(deck)
            fleet.deck[:] = deck
            fleet.refresh(active, x, v, y)
            for field, ours in zip(FIELDS, (fleet.wheel_x, fleet.wheel_y, fleet.fz, fleet.fy,
                                            fleet.fz_static), strict=True):  # fmt: skip
                np.testing.assert_allclose(inst.wheels(field), ours, rtol=1e-12, atol=1e-9,
                                           err_msg=f"{field} after step {n}")  # fmt: skip
        assert inst.fmu.get_value("n_active") == int(active.sum())
        assert inst.fmu.get_value("wheel_steps") == fleet.wheel_steps
        assert inst.fmu.get_value("lift_off_steps") == fleet.lift_off_steps
        dynamic = np.abs(inst.wheels("Fz") - inst.wheels("Fz_static")).max()
        if vehicles:  # the road and the deck move the loads: the comparison is not trivial
            assert dynamic > 0.05 * inst.wheels("Fz_static").max()
            assert fleet.wheel_steps > 0  # wheels on the counted stretch, steps counted
        else:  # static loads at the nominal places: the weights, whatever the deck
            assert dynamic == 0.0
            truck = fleet.models[0].p
            weight = (truck.m_t + truck.m_axle_front + truck.m_axle_rear) * G
            assert inst.wheels("Fz")[:4].sum() == pytest.approx(weight, rel=1e-12)
    finally:
        inst.close()


def test_a_restored_state_repeats_the_steps(fmu):
    inst = WheelLoads(fmu, **{f"road.{k}": v for k, v in ROAD.items()})
    try:
        states = list(slot_states(40))
        inst.set_slots(*states[0])
        for state in states[1:20]:
            inst.set_slots(*state)
            inst.step()
        saved, t_saved = inst.fmu.get_state(), inst.t
        first = []
        for state in states[20:]:
            inst.set_slots(*state)
            inst.step()
            first.append(inst.wheels("Fz"))
        inst.fmu.set_state(saved)
        inst.t = t_saved
        for state, expected in zip(states[20:], first, strict=True):
            inst.set_slots(*state)
            inst.step()
            np.testing.assert_array_equal(inst.wheels("Fz"), expected)
        inst.fmu.free_state(saved)
    finally:
        inst.close()


def test_a_parameter_changes_a_static_load(fmu):
    inst = WheelLoads(fmu, **{"car.ms": 1500.0, "car.mu": 50.0, "vehicles": False})
    try:
        inst.set_slots(*next(slot_states(0)))
        assert inst.wheels("Fz_static")[9] == pytest.approx(1550.0 * G, rel=1e-12)
        assert inst.wheels("Fz_static")[10] == 0.0  # slot 5 is empty at first
    finally:
        inst.close()


def test_nan_input_fails_the_step_in_one_line(fmu):
    inst = WheelLoads(fmu)
    try:
        active, x, v, y = next(slot_states(0))
        inst.set_slots(active, x, v, y)
        inst.step()
        x[2] = np.nan
        inst.set_slots(active, x, v, y)
        with pytest.raises(VbiError, match=r"doStep failed at t=0.005 s\b.*x = nan") as error:
            inst.step()
        assert len(str(error.value).splitlines()) == 1
    finally:
        inst.close()
