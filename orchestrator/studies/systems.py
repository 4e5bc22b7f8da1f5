"""The systems of this project, composed from our FMUs: verification cases and traffic runs.

A system is written as an SSD under ssp/ (users run and edit it) by a function here; the tests
call the same functions, so what is shipped is what is checked. The wiring follows
docs/conventions.md; a vehicle is connected as its interface contract says
(``orchestrator.validate.CONTRACT``, what ``vbi validate --role vehicle`` checks):

    Traffic --(slot: active, x, v, y)--> vehicle --(wheel: x, y)--> Road --(r, dr/dx)--> vehicle
    vehicle --(wheel: x, y, Fz, Fy)--> Bridge --(w, dw/dt, dw/dx, v)--> vehicle
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fmus.traffic.model import TrafficConfig, TrafficModel, slot_demand
from fmus.wheelloads.fleet import Fleet, FleetConfig, truck_seed
from orchestrator.compose import SystemBuilder
from orchestrator.contract import CONTRACT, Need
from orchestrator.errors import VbiError
from orchestrator.studies.catalogue import (
    ADAPTERS,
    BRIDGE,
    FIVE_SPANS,
    ROAD,
    SLOT_KEYS,
    TRAFFIC,
    TYPE_NAMES,
    TYPE_OF_MODEL,
    TYPES,
    VERIFICATION_DIR,
    WHEELLOADS,
    WHEELS,
    ssv,
    vehicle_parameters,
)
from orchestrator.studies.grid import PATHS


def wire_vehicle(
    b: SystemBuilder, vehicle: str, slot: int, points: Sequence[int], peers: dict[str, str]
) -> None:
    """Connect a vehicle FMU to the others as the vehicle contract says.

    ``slot`` is its traffic slot, ``points`` the bridge slot and road point of each of its
    wheels, ``peers`` the instance of each role present (``{"traffic": "traffic", "bridge":
    "bridge", "road": "road"}``; a role left out is not wired). Per wheel, each peer in turn:
    the vehicle's outputs to it, then its outputs to the vehicle.
    """
    scalars, fields, _ = CONTRACT["vehicle"]

    def wire(need: Need, mine: str, index: int, roles: dict[str, str]) -> None:
        for peer in need.wired:
            role, var = peer.split(".", 1)
            if role in roles:
                theirs = f"{roles[role]}.{var.format(index)}"
                b.connect(*((theirs, mine) if need.causality == "input" else (mine, theirs)))

    for need in scalars:
        wire(need, f"{vehicle}.{need.name}", slot, peers)
    for wheel, point in enumerate(points, start=1):
        for role, instance in peers.items():
            for causality in ("output", "input"):
                for need in (n for n in fields if n.causality == causality):
                    wire(need, f"{vehicle}.{need.name.format(wheel)}", point, {role: instance})


@dataclass
class Vehicle:
    """One vehicle of a convoy: its model, parameters, lane, speed (m/s), start x (m)."""

    model: str  # moving_load | quarter_car | truck18
    parameters: dict[str, Any] = field(default_factory=dict)
    lane: int = 1
    speed: float = 20.0
    x0: float = -50.0
    vtype: int | None = None  # traffic type 1 heavy, 2 light, 3 car (default by model)
    n_axles: int = 1  # moving_load only

    @property
    def n_wheels(self) -> int:
        return self.n_axles if self.model == "moving_load" else WHEELS[self.model]


def convoy_system(
    name: str,
    vehicles: list[Vehicle],
    stop: float,
    step: float = 1e-3,
    spans: Sequence[float] | None = None,
    bridge_parameters: dict[str, Any] | None = None,
    road_parameters: dict[str, Any] | None = None,
    zone: tuple[float, float] | None = None,
    deck: bool = True,
) -> SystemBuilder:
    """Listed vehicles at constant speeds over a bridge, optionally on a rough road.

    Each vehicle gets its own traffic slot (the convoy scenario of the Traffic FMU), its own
    vehicle FMU instance, and one bridge slot (and road point) per wheel. ``deck=False`` leaves
    the Bridge FMU out: the vehicles drive over a rigid deck (their deck inputs stay zero).
    """
    spans = list(spans or FIVE_SPANS)
    length = sum(spans)
    start = min(v.x0 for v in vehicles) if zone is None else zone[0]
    end = length + 30.0 if zone is None else zone[1]
    types = [v.vtype or TYPE_OF_MODEL[v.model] for v in vehicles]
    counts = {t: types.count(t) for t in TYPES}
    # the Traffic FMU numbers slots by type (heavy, light, car); map each vehicle to its slot
    slot_of, next_slot = [], {1: 1, 2: 1 + counts[1], 3: 1 + counts[1] + counts[2]}
    for t in types:
        slot_of.append(next_slot[t])
        next_slot[t] += 1
    n_wheels = sum(v.n_wheels for v in vehicles)
    convoy = [(t, v.lane, v.speed, v.x0) for t, v in zip(types, vehicles, strict=True)]
    b = SystemBuilder(name, stop, step)
    b.add(
        "traffic",
        TRAFFIC,
        {
            "scenario": "convoy",
            "convoy": _convoy_text(convoy),
            "bridge_length": length,
            "zone_start": start,
            "zone_end": end,
        },
        {k: counts[t] for k, t in zip(SLOT_KEYS, TYPES, strict=True)},
        role="traffic",
    )
    # Document order sets the Gauss–Seidel order inside the vehicle–bridge loop: vehicles
    # first (they hold the deck motion of t to first order over the step), then the road and
    # the bridge (it applies the loads of t+h at the end of its step). docs/master.md.
    for k, veh in enumerate(vehicles, start=1):
        structure = {"n_axles": veh.n_axles} if veh.model == "moving_load" else None
        b.add(f"vehicle{k}", ADAPTERS[veh.model], veh.parameters, structure, role="vehicle")
    peers = {"traffic": "traffic"}
    if deck:
        peers["bridge"] = "bridge"
    if road_parameters is not None:
        b.add("road", ROAD, dict(road_parameters), {"n_points": n_wheels}, role="road")
        peers["road"] = "road"
    if deck:
        bridge_structure = {"n_slots": n_wheels, "spans": spans}
        b.add("bridge", BRIDGE, dict(bridge_parameters or {}), bridge_structure, role="bridge")
    point = 1
    for k, (veh, slot) in enumerate(zip(vehicles, slot_of, strict=True), start=1):
        wire_vehicle(b, f"vehicle{k}", slot, range(point, point + veh.n_wheels), peers)
        point += veh.n_wheels
    return b


def _convoy_text(convoy: Sequence[tuple[int, int, float, float]]) -> str:
    """The Traffic FMU's ``convoy`` parameter: ``type:lane:speed:x0`` per vehicle."""
    return ";".join(f"{t}:{lane}:{v!r}:{x0!r}" for t, lane, v, x0 in convoy)


# ------------------------------------------------------------------------ verification cases
FRYBA_LOAD = 100_000.0  # N; the DAF does not depend on it


def fryba_system(alpha: float = 0.5, n_modes: int = 0) -> SystemBuilder:
    """A constant force crossing the 25 m Biggs beam at speed parameter alpha = v/(2 f1 L).

    Undamped, as in Frýba's series. The run stops when the force leaves the span, so the
    recorded maximum is the maximum while the load is on the span (the benchmark's definition).
    """
    params = ssv("bridge_single_25m")
    length = 25.0
    ei, m = params["E"] * params["Iy"], params["m"]
    f1 = (math.pi / length) ** 2 * math.sqrt(ei / m) / (2 * math.pi)
    speed = alpha * 2 * f1 * length
    params.update({"zeta": 0.0})
    if n_modes:
        params["n_modes_max"] = n_modes
    vehicle = Vehicle("moving_load", {"axle[1].P": FRYBA_LOAD}, speed=speed, x0=0.0)
    return convoy_system(
        "fryba_moving_force",
        [vehicle],
        stop=length / speed,
        step=min(1e-3, length / speed / 2000),
        spans=[length],
        bridge_parameters=params,
        zone=(0.0, length + 1.0),
    )


def crawl_system(speed: float = 1.0, step: float = 0.02) -> SystemBuilder:
    """One 100 kN force crawling over the 5-span bridge (dynamic response = static)."""
    vehicle = Vehicle("moving_load", {"axle[1].P": FRYBA_LOAD}, speed=speed, x0=0.0)
    length = sum(FIVE_SPANS)
    return convoy_system(
        "crawl_static",
        [vehicle],
        stop=length / speed,
        step=step,
        bridge_parameters=ssv("bridge_5span"),
        zone=(0.0, length + 1.0),
    )


def yang_yau_system(step: float = 1e-3, speed_kmh: float = 100.0) -> SystemBuilder:
    """The Biggs / Yang & Yau sprung mass crossing the 25 m beam at 100 km/h, undamped beam."""
    params = ssv("bridge_single_25m")
    params.update({"zeta": 0.0})
    speed = speed_kmh / 3.6
    vehicle = Vehicle("quarter_car", ssv("yang_yau_sprung_mass"), speed=speed, x0=0.0)
    return convoy_system(
        "sprung_mass_yang_yau",
        [vehicle],
        stop=25.0 / speed,
        step=step,
        spans=[25.0],
        bridge_parameters=params,
        zone=(0.0, 26.0),
    )


def write_verification_systems(folder: Path = VERIFICATION_DIR) -> list[Path]:
    """Write the shipped verification SSDs into ``folder``."""
    return [
        fryba_system(0.5).write(folder / "fryba_moving_force.ssd"),
        crawl_system().write(folder / "crawl_static.ssd"),
        yang_yau_system().write(folder / "sprung_mass_yang_yau.ssd"),
    ]


# ------------------------------------------------------------------------ traffic on the bridge
# Stochastic traffic on the 5-span bridge, three ways (docs/traffic_on_bridge.md):
#   coupled:  Traffic -> one vehicle FMU per slot <-> Road, Bridge (every vehicle dynamic, the
#             deck's motion fed back to the vehicles)
#   fleet:    Traffic -> WheelLoads (each vehicle's own dynamics on the road of the case) <->
#             Bridge (the deck's motion under each wheel fed back): the same coupling as
#             coupled, every vehicle in one FMU
#   edwl:     as fleet without the feedback (the deck rigid to the vehicles: the one-way
#             equivalent dynamic wheel loads)
# All also feed the static wheel loads (a WheelLoads with static loads only, or the EDWL
# one's Fz_static outputs) to a second Bridge ``bridge_static`` (one mode: only its exact
# static solution is used) whose span[j].w_mid_static is Rs(t), the static response.
#: modelled zone: vehicles start 150 m before the deck (4 s at the top speed) and leave it
#: when a truck's rear axle is 5 m past the end; the CA itself runs the whole 2362.5 m ring
TRAFFIC_ZONE = (-150.0, 360.0)


def traffic_record_patterns() -> list[str]:
    """What a traffic run records: Rd(t) of every span (w_mid, v_mid) and Rs(t)."""
    return [
        "bridge.span[*].w_mid",
        "bridge.span[*].v_mid",
        "bridge_static.span[*].w_mid_static",
    ]


def traffic_parameters(
    rho: float,
    seed: int,
    zone: tuple[float, float] = TRAFFIC_ZONE,
    traffic_set: str = "traffic_paper",
) -> dict:
    """Traffic FMU parameters of a CA run: occupancy rho, seed, the modelled zone, and the
    automaton's rules from ``ssp/params/<traffic_set>.ssv`` (``traffic_paper``: calibrated to
    the paper's table 1; ``traffic_uncalibrated``: the FMU's built-in defaults; docs/traffic.md).
    """
    return {
        **ssv(traffic_set),
        "scenario": "ca",
        "occupancy": float(rho),
        "seed": int(seed),
        "zone_start": float(zone[0]),
        "zone_end": float(zone[1]),
    }


def traffic_slots(parameters: dict[str, Any], stop: float, sample: float = 0.01) -> dict:
    """Slots per type for a run of ``stop`` s: the most vehicles of each type in the zone.

    ``fmus.traffic.model.slot_demand`` samples the run every ``sample`` s; one slot more per
    type (and 10 %) covers a vehicle entering in the step another leaves (a slot let go is
    free only from the next update) and the instants between samples.
    """
    cfg = TrafficConfig.from_parameters(dict(parameters))
    most = slot_demand(cfg, stop, sample)
    return {k: n + 1 + math.ceil(0.1 * n) for k, n in zip(SLOT_KEYS, most, strict=True)}


def traffic_system(
    name: str,
    *,
    rho: float,
    seed: int,
    path: str,
    road: dict[str, Any],
    stop: float,
    step: float,
    n_slots: dict[str, int] | None = None,
    tyre_seed: int = 1,
    zone: tuple[float, float] = TRAFFIC_ZONE,
    bridge_parameters: dict[str, Any] | None = None,
    traffic_overrides: dict[str, Any] | None = None,
    traffic_set: str = "traffic_paper",
) -> SystemBuilder:
    """Stochastic two-lane traffic (CA, occupancy ``rho``, ``seed``) on the 5-span bridge.

    Parameters
    ----------
    path : "coupled" | "fleet" | "edwl"
        Every vehicle its own FMU through road and bridge; or the WheelLoads FMU driving each
        vehicle on the road, its loads put on the bridge and the deck's motion fed back to
        it (fleet) or not (edwl: one-way).
    road : dict
        Road FMU parameters: the road both paths drive.
    stop, step : float
        Experiment stop time and communication step, s.
    n_slots : dict or None
        ``n_slots_heavy``, ``n_slots_light``, ``n_slots_car``; None: sized by
        ``traffic_slots`` for this run.
    tyre_seed : int
        The trucks' S paths: slot k's truck draws from ``fleet.truck_seed(tyre_seed, k)`` on
        both paths, so both see the same trucks.
    traffic_overrides : dict or None
        Further Traffic FMU parameters (e.g. ``{"p_slow": 0.0}``: no random slowing, so free
        traffic keeps its speed).
    traffic_set : str
        The automaton's parameter set, ``traffic_parameters``.
    """
    traffic = {**traffic_parameters(rho, seed, zone, traffic_set), **(traffic_overrides or {})}
    slots = dict(n_slots) if n_slots is not None else traffic_slots(traffic, stop)
    return _traffic_bridge_system(name, traffic, slots, path=path, road=road, stop=stop,
                                  step=step, tyre_seed=tyre_seed,
                                  bridge_parameters=bridge_parameters)  # fmt: skip


def convoy_traffic_system(
    name: str,
    convoy: list[tuple[int, int, float, float]],
    *,
    path: str,
    road: dict[str, Any],
    stop: float,
    step: float,
    zone: tuple[float, float] = TRAFFIC_ZONE,
    tyre_seed: int = 1,
    bridge_parameters: dict[str, Any] | None = None,
    spans: Sequence[float] | None = None,
) -> SystemBuilder:
    """Listed vehicles (type, lane, speed m/s, x0 m) through the traffic-bridge wiring.

    The same system as ``traffic_system`` with the Traffic FMU's convoy scenario: one slot
    per listed vehicle (slots numbered by type, in list order within a type).
    """
    traffic = {
        "scenario": "convoy",
        "convoy": _convoy_text(convoy),
        "bridge_length": sum(spans or FIVE_SPANS),
        "zone_start": float(zone[0]),
        "zone_end": float(zone[1]),
    }
    types = [int(c[0]) for c in convoy]
    slots = {k: types.count(t) for k, t in zip(SLOT_KEYS, TYPES, strict=True)}
    return _traffic_bridge_system(name, traffic, slots, path=path, road=road, stop=stop,
                                  step=step, tyre_seed=tyre_seed,
                                  bridge_parameters=bridge_parameters, spans=spans)  # fmt: skip


def _traffic_bridge_system(
    name: str,
    traffic: dict[str, Any],
    n_slots: dict[str, int],
    *,
    path: str,
    road: dict[str, Any],
    stop: float,
    step: float,
    tyre_seed: int,
    bridge_parameters: dict[str, Any] | None,
    spans: Sequence[float] | None = None,
) -> SystemBuilder:
    if path not in PATHS:
        raise VbiError(f"traffic system {name}: path = {path!r} must be one of {PATHS}")
    spans = list(spans or FIVE_SPANS)
    bridge = dict(ssv("bridge_5span") if bridge_parameters is None else bridge_parameters)
    slots = {k: int(n_slots.get(k, 0)) for k in SLOT_KEYS}
    types = [t for t, k in zip(TYPES, SLOT_KEYS, strict=True) for _ in range(slots[k])]
    n_wheels = sum(WHEELS[TYPES[t].model] for t in types)
    if n_wheels == 0:
        raise VbiError(f"traffic system {name}: no slots ({slots})")

    b = SystemBuilder(name, stop, step)
    traffic = {"bridge_length": sum(spans), **traffic}
    b.add("traffic", TRAFFIC, traffic, slots, role="traffic")
    bridge_structure = {"n_slots": n_wheels, "spans": spans}
    # both bridges start in static equilibrium under the t = 0 loads (_initial_deck_loads)
    start = _initial_deck_loads(_traffic_start(traffic, slots), types)
    static_bridge = {**bridge, **start, "n_modes_max": 1}
    bridge = {**bridge, **start}
    wheelloads = wheelloads_parameters(road, tyre_seed, spans, vehicles=path != "coupled")
    if path == "coupled":
        # document order = Gauss-Seidel order in the loop: vehicles, road, bridge (as in
        # convoy_system)
        for k, t in enumerate(types, start=1):
            params = vehicle_parameters(t)
            if TYPES[t].model == "truck18":
                params["seed"] = truck_seed(tyre_seed, k)
            b.add(f"vehicle{k}", ADAPTERS[TYPES[t].model], params, role="vehicle")
        b.add("road", ROAD, dict(road), {"n_points": n_wheels}, role="road")
        b.add("bridge", BRIDGE, bridge, bridge_structure, role="bridge")
        peers = {"traffic": "traffic", "bridge": "bridge", "road": "road"}
        point = 1
        for k, t in enumerate(types, start=1):
            n = WHEELS[TYPES[t].model]
            wire_vehicle(b, f"vehicle{k}", k, range(point, point + n), peers)
            point += n
        b.add("wheelloads", WHEELLOADS, wheelloads, slots)
    else:
        b.add("wheelloads", WHEELLOADS, wheelloads, slots)
        b.add("bridge", BRIDGE, bridge, bridge_structure, role="bridge")
    for k in range(1, len(types) + 1):
        for var in ("active", "x", "v", "y"):
            b.connect(f"traffic.slot[{k}].{var}", f"wheelloads.slot[{k}].{var}")
    b.add("bridge_static", BRIDGE, static_bridge, bridge_structure, role="bridge")
    for j in range(1, n_wheels + 1):
        w = f"wheelloads.wheel[{j}]"
        b.connect(f"{w}.x", f"bridge_static.slot[{j}].x")
        b.connect(f"{w}.y", f"bridge_static.slot[{j}].y")
        b.connect(f"{w}.Fz_static", f"bridge_static.slot[{j}].Fz")
        if path != "coupled":
            for var in ("x", "y", "Fz", "Fy"):
                b.connect(f"{w}.{var}", f"bridge.slot[{j}].{var}")
        if path == "fleet":
            for var in ("w", "dwdt", "dwdx", "v"):
                b.connect(f"bridge.slot[{j}].{var}", f"{w}.deck_{var}")
    return b


def wheelloads_parameters(
    road: dict[str, Any], tyre_seed: int, spans: Sequence[float], vehicles: bool = True
) -> dict[str, Any]:
    """The WheelLoads FMU's parameters: the road (``road.*``), each type's vehicle parameter
    set (``heavy.*``, ``light.*``, ``car.*``), the trucks' seed, the deck (where lift-off is
    counted); ``vehicles`` False: static loads only (no road needed)."""
    out: dict[str, Any] = {"vehicles": bool(vehicles), "seed": int(tyre_seed),
                           "count_from": 0.0, "count_to": float(sum(spans))}  # fmt: skip
    if vehicles:
        out.update({f"road.{k}": v for k, v in road.items()})
    for t in TYPES:
        params = vehicle_parameters(t)
        params.pop("seed", None)  # the FMU seeds each slot's truck
        out.update({f"{TYPE_NAMES[t]}.{k}": v for k, v in params.items()})
    return out


def _traffic_start(traffic: dict[str, Any], slots: dict[str, int]) -> TrafficModel:
    """The Traffic FMU's model at t = 0 (the same config, so the same vehicles in the slots)."""
    cfg = TrafficConfig.from_parameters(dict(traffic))
    return TrafficModel(cfg, tuple(int(slots[k]) for k in SLOT_KEYS))


def _initial_deck_loads(start: TrafficModel, types: list[int]) -> dict[str, Any]:
    """Start values that put a bridge in static equilibrium under the t = 0 loads.

    The CA starts with vehicles already on the deck; a deck at rest under suddenly applied
    loads would overshoot (up to twice the static deflection) and ring for tens of seconds at
    2 % damping. The master sets coupled inputs only after initialisation, so the t = 0 wheel
    positions and static loads are computed here, by the fleet the WheelLoads FMU runs (its
    static loads: every vehicle starts in static equilibrium), bound as the bridge's input
    start values, with ``start_static``.
    """
    fleet = Fleet(FleetConfig(slot_types=tuple(types), dynamics=False), road=None)
    fleet.place(start.active, start.x, start.v, start.y)
    values: dict[str, Any] = {"start_static": True}
    for j in range(fleet.n_wheels):
        values[f"slot[{j + 1}].x"] = float(fleet.wheel_x[j])
        values[f"slot[{j + 1}].y"] = float(fleet.wheel_y[j])
        values[f"slot[{j + 1}].Fz"] = float(fleet.fz_static[j])
        values[f"slot[{j + 1}].Fy"] = 0.0
    return values
