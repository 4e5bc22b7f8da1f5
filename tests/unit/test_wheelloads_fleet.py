"""The traffic's vehicles on the road (fmus/wheelloads/fleet.py).

References: static equilibrium (a smooth level road: every wheel carries its static load, the
lever-arm split of tests/unit/test_vehicle_truck18.py); the vehicle models stepped by hand on
the same road (the fleet adds only the slot bookkeeping and the sub-steps); conservation (the
loads of a vehicle average its weight over a crossing of a rough road).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fmus.road.parameters import ROAD_PARAMETERS, road_model
from fmus.vehicles.contact import VehicleInputs
from fmus.wheelloads.fleet import Fleet, FleetConfig, static_loads, truck_seed, vehicle_model

G = 9.81
REPO = Path(__file__).resolve().parents[2]


def rough_road(road_class: int, seed: int = 3):
    values = {name: default for name, default, *_ in ROAD_PARAMETERS}
    values.update(roughness_mode=3, class_given=road_class, seed=seed, x_min=-300.0,
                  x_max=700.0)  # fmt: skip
    return road_model(values)[0]


def drive(fleet: Fleet, speeds: np.ndarray, x0: np.ndarray, steps: int, dt: float = 5e-3):
    """Every slot active at constant speed from x0; the wheels' Fz after each step."""
    active = np.ones(len(speeds), bool)
    y = np.where(np.arange(len(speeds)) % 2 == 0, -1.875, 1.875)
    fleet.place(active, x0, speeds, y)
    history = []
    for k in range(1, steps + 1):
        fleet.step(dt, active, x0 + speeds * k * dt, speeds, y)
        history.append(fleet.fz.copy())
    return np.array(history)


def test_on_a_smooth_road_every_wheel_carries_its_static_load():
    straight = {"A_s_min": 0.0, "A_s_max": 0.0}  # no S path: no sway between the wheels
    fleet = Fleet(FleetConfig(slot_types=(1, 2, 3), parameters={1: straight}), road=None)
    fz = drive(fleet, np.array([25.0, 20.0, 30.0]), np.array([0.0, 50.0, 100.0]), steps=200)
    np.testing.assert_allclose(fz[-1], fleet.fz_static, rtol=1e-9)
    truck = fleet.models[0]
    assert fleet.fz_static[:4].sum() == pytest.approx(
        (truck.p.m_t + truck.p.m_axle_front + truck.p.m_axle_rear) * G, rel=1e-12
    )


def test_an_empty_slot_parks_its_wheels_with_no_load():
    fleet = Fleet(FleetConfig(slot_types=(2, 3), park_x=-999.0), road=rough_road(3))
    active = np.array([True, False])
    fleet.place(active, np.array([10.0, 0.0]), np.array([20.0, 0.0]), np.zeros(2))
    fleet.step(1e-3, active, np.array([10.02, 0.0]), np.array([20.0, 0.0]), np.zeros(2))
    assert fleet.fz[1] == 0.0 and fleet.wheel_x[1] == -999.0 and fleet.fz[0] > 0
    fleet.step(1e-3, ~active, np.array([0.0, 5.0]), np.array([0.0, 20.0]), np.zeros(2))
    assert fleet.fz[0] == 0.0 and fleet.fz[1] == pytest.approx(fleet.fz_static[1], rel=0.05)


@pytest.mark.parametrize("vtype", [1, 3])
def test_a_slot_steps_its_vehicle_as_the_model_stepped_by_hand(vtype):
    road = rough_road(4)
    fleet = Fleet(FleetConfig(slot_types=(vtype,), seed=5, substep=1e-3), road=road)
    by_hand = vehicle_model(vtype, {}, truck_seed(5, 1), "hand")
    v, y, dt = 27.0, -1.875, 2e-3
    drive(fleet, np.array([v]), np.array([0.0]), steps=0)

    def inputs(x):
        i = VehicleInputs.flat(by_hand.n_wheels, x, v, y)
        i.road_r, i.road_drdx = road.query(*by_hand.contact_points(i))
        return i

    for _ in range(2):
        by_hand.activate(inputs(0.0))
    for k in range(1, 301):
        fleet.step(dt, np.array([True]), np.array([v * k * dt]), np.array([v]), np.array([y]))
        for j in range(2):  # the fleet's two sub-steps of 1 ms
            by_hand.step(1e-3, inputs(v * ((k - 1) * dt + j * 1e-3)))
        fz, _, _ = by_hand.contact_forces(inputs(v * k * dt))
        np.testing.assert_allclose(fleet.fz, fz, rtol=1e-12)  # positions differ in the last bit


def test_over_a_rough_crossing_the_loads_average_the_weight():
    fleet = Fleet(FleetConfig(slot_types=(1, 2, 3)), road=rough_road(4))
    fz = drive(fleet, np.array([25.0, 22.0, 30.0]), np.array([0.0, 0.0, 0.0]), steps=3000)
    dynamic = fz - fleet.fz_static
    assert np.abs(dynamic).max() > 0.05 * fleet.fz_static.max()  # the road excites them
    per_vehicle = [dynamic[:, :4].sum(axis=1), dynamic[:, 4], dynamic[:, 5]]
    for d, weight in zip(per_vehicle, (fleet.fz_static[:4].sum(), *fleet.fz_static[4:]),
                         strict=True):  # fmt: skip
        assert abs(d.mean()) < 0.01 * weight


def test_trucks_in_different_slots_draw_their_own_s_paths_reproducibly():
    a = Fleet(FleetConfig(slot_types=(1, 1), seed=9), road=None)
    b = Fleet(FleetConfig(slot_types=(1, 1), seed=9), road=None)
    paths = [(m.s_amplitude, m.s_wavelength, m.s_phase) for m in a.models]
    assert paths[0] != paths[1]
    assert paths == [(m.s_amplitude, m.s_wavelength, m.s_phase) for m in b.models]
    assert static_loads(a.models[0]).shape == (4,)


def test_the_default_vehicles_are_the_shipped_parameter_sets():
    from orchestrator.ssp import read_ssv  # the tests read the SSV files the systems use

    fleet = Fleet(FleetConfig(slot_types=(1, 2, 3)), road=None)
    for model, name in zip(fleet.models, ("truck18", "light_truck", "sedan"), strict=True):
        shipped = read_ssv(REPO / "ssp" / "params" / f"{name}.ssv")
        shipped.pop("seed", None)  # the fleet seeds each slot's truck itself
        assert {k: getattr(model.p, k) for k in shipped} == shipped


def test_a_bad_configuration_is_named():
    with pytest.raises(ValueError, match="slot type 4 is not 1, 2 or 3"):
        Fleet(FleetConfig(slot_types=(4,)), road=None)
    with pytest.raises(ValueError, match="substep = 0"):
        Fleet(FleetConfig(slot_types=(2,), substep=0.0), road=None)
    with pytest.raises(ValueError, match="ms = -1"):
        Fleet(FleetConfig(slot_types=(3,), parameters={3: {"ms": -1.0}}), road=None)


def test_the_compiled_fleet_equals_the_python_one():
    road = rough_road(5, seed=11)  # class E: lift-off and the tyres' nonlinearities at work
    config = FleetConfig(slot_types=(1, 1, 2, 3, 3), seed=4, substep=1e-3)
    compiled, python = Fleet(config, road), Fleet(config, road, compiled=False)
    assert compiled.kernel is not None, compiled.kernel_reason
    assert python.kernel is None
    rng = np.random.default_rng(2)
    speeds = np.array([24.0, 31.0, 18.0, 33.0, 27.0])
    y = np.array([-1.875, 1.875, -1.875, 1.875, -1.875])
    active = np.array([True, True, True, False, True])
    x = np.array([0.0, 10.0, 20.0, 0.0, 30.0])
    for fleet in (compiled, python):
        fleet.count_on = (0.0, 400.0)
        fleet.place(active, x, speeds, y)
    for k in range(1, 601):
        if k == 200:
            active = np.array([True, True, False, True, True])  # one leaves, one arrives
        v = speeds * (1.0 + 0.2 * np.sin(0.01 * k + rng.uniform(0, 0.1, 5)))  # its own history
        x = x + v * 5e-3
        for fleet in (compiled, python):
            fleet.step(5e-3, active, x, v, y)
        for name in ("wheel_x", "wheel_y", "fz", "fy", "fz_static"):
            a, b = getattr(compiled, name), getattr(python, name)
            np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-9 * max(1.0, np.abs(b).max()))
    assert compiled.lift_off_steps == python.lift_off_steps > 0
    assert compiled.wheel_steps == python.wheel_steps > 0


@pytest.mark.parametrize("vtype", [1, 3])
def test_a_deck_under_the_wheels_is_ridden_as_a_surface_held_to_first_order(vtype):
    # A deck wave given at the wheels at each communication point (as the bridge's slot
    # outputs are) against the vehicle model stepped by hand on a road of that wave, held to
    # first order over the step exactly as the fleet says it holds the deck.
    a, k_wave, v, y, dt = 0.004, 2 * np.pi / 7.0, 25.0, -1.875, 5e-3
    straight = {"A_s_min": 0.0, "A_s_max": 0.0}
    fleet = Fleet(FleetConfig(slot_types=(vtype,), substep=1e-3,
                              parameters={1: straight}), road=None)  # fmt: skip
    by_hand = vehicle_model(vtype, straight if vtype == 1 else {}, truck_seed(1, 1), "hand")

    def wave(x):
        return a * np.sin(k_wave * x), a * k_wave * np.cos(k_wave * x)

    def set_deck(t):  # w (+ up) and its slope at the wheels, a deck that moves as well
        w, dwdx = wave(fleet.wheel_x)
        fleet.deck[0], fleet.deck[1], fleet.deck[2] = w * (1 + t), w, dwdx * (1 + t)
        return fleet.wheel_x.copy()  # where the deck was given

    def hand_inputs(x, xs, t, tau):  # the deck as a road, its own rate as deck_dwdt
        i = VehicleInputs.flat(by_hand.n_wheels, x, v, y)
        w, dwdx = wave(xs)
        i.road_r = w * (1 + t) + (w + v * dwdx * (1 + t)) * tau
        i.road_drdx, i.deck_dwdt = dwdx * (1 + t), w
        return i

    active = np.array([True])
    fleet.place(active, np.array([0.0]), np.array([v]), np.array([y]))
    xs = set_deck(0.0)
    fleet.place(active, np.array([0.0]), np.array([v]), np.array([y]))
    for _ in range(2):
        by_hand.activate(hand_inputs(0.0, xs, 0.0, 0.0))
    for n in range(1, 201):
        t = (n - 1) * dt
        fleet.step(dt, active, np.array([v * n * dt]), np.array([v]), np.array([y]))
        for j in range(5):
            x_j = v * (t + j * 1e-3)
            by_hand.step(1e-3, hand_inputs(x_j, xs, t, j * 1e-3))
        fz, _, _ = by_hand.contact_forces(hand_inputs(v * n * dt, xs, t, dt))
        np.testing.assert_allclose(fleet.fz, fz, rtol=1e-10)
        xs = set_deck(n * dt)
    assert np.abs(fleet.fz - fleet.fz_static).max() > 0.02 * fleet.fz_static.max()


def test_the_compiled_fleet_equals_the_python_one_on_a_moving_deck():
    road = rough_road(4, seed=7)
    config = FleetConfig(slot_types=(1, 2, 3), seed=6, substep=1e-3)
    compiled, python = Fleet(config, road), Fleet(config, road, compiled=False)
    assert compiled.kernel is not None, compiled.kernel_reason
    speeds, y = np.array([26.0, 20.0, 31.0]), np.array([-1.875, 1.875, -1.875])
    active, x = np.ones(3, bool), np.array([0.0, 15.0, 30.0])
    for fleet in (compiled, python):
        fleet.place(active, x, speeds, y)
    for k in range(1, 401):
        x = x + speeds * 5e-3
        phase = np.sin(0.05 * k + np.arange(compiled.n_wheels))
        deck = np.array([-0.01 * (1 + phase), 0.02 * phase, 1e-3 * phase, 1e-4 * phase])
        for fleet in (compiled, python):
            fleet.step(5e-3, active, x, speeds, y)
            fleet.deck[:] = deck  # the bridge's answer at the new positions
            assert fleet.refresh(active, x, speeds, y)  # a feed-through: the loads now
        for name in ("wheel_x", "fz", "fy"):
            a, b = getattr(compiled, name), getattr(python, name)
            np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-9 * max(1.0, np.abs(b).max()))
    assert compiled.wheel_steps == python.wheel_steps
