"""The traffic's vehicles on the road: each one's own dynamics and the loads its wheels put down.

Owns the equivalent dynamic wheel loads of the WheelLoads FMU: one vehicle model per traffic
slot (a heavy truck the 18-DOF ``Truck18Model``, a light truck and a car a ``QuarterCarModel``;
fmus/vehicles), driven along the road of the case (``fmus.road.RoadModel``: the year's
roughness, the replicate's phases) at the slot's own positions and speeds. So each vehicle's
dynamic load follows its own speed history and the road it really drives, lift-off and every
other nonlinearity included, and no table is scaled or blended.

The deck under the wheels is ``deck`` (per wheel: w, dw/dt, dw/dx, v, as the vehicle models
take them; docs/conventions.md): zero, a rigid deck, gives the one-way equivalent dynamic wheel
loads of the EDWL method; fed back from the bridge (the bridge's slot outputs at the wheels),
the vehicles ride the moving deck and the coupling is two-way (docs/traffic_on_bridge.md
measures what the one-way loads miss). Deck values are held to first order from the instant
they were set: ``deck_age`` seconds before the start of the coming step, w carried forward
by (dw/dt + v·dw/dx)·τ.

A slot that becomes active puts its vehicle on the road in static equilibrium on the surface
under its wheels (as a vehicle FMU does); an inactive slot's wheels are parked off the deck
with zero loads. Over a communication step [t, t + h] a vehicle moves from its position at t
to the slot's position at t + h in sub-steps of at most ``substep`` seconds, each with the road
under its wheels at the sub-step's start held to first order (the vehicle models' input
timing); the loads at t + h are those of the state reached, on the road there.

Signs and units as in fmus/vehicles: x along the road (m), y lateral (m, + left), Fz the load
on the deck (N, + down), Fy the lateral force on the deck (N, + y).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from fmus.road.model import RoadModel
from fmus.vehicles.contact import VehicleInputs
from fmus.vehicles.quarter_car import LIGHT_TRUCK, QuarterCarModel, QuarterCarParams
from fmus.vehicles.truck18_model import Truck18Model, Truck18Params
from fmus.wheelloads.fleet_kernel import FleetKernel

#: traffic type -> its name and the vehicle model that drives it
TYPE_NAMES = {1: "heavy", 2: "light", 3: "car"}
MODELS = {1: "truck18", 2: "quarter_car", 3: "quarter_car"}


def truck_seed(seed: int, slot: int) -> int:
    """The S-path seed of the truck in traffic slot ``slot`` (1-based), from the fleet's
    ``seed``: distinct per slot, and an FMI Integer (31 bits), as the Truck18 FMU takes it."""
    return (int(seed) * 1_000_003 + int(slot)) % (1 << 31)


@dataclass(frozen=True)
class FleetConfig:
    """Everything that defines a fleet (SI units).

    Attributes
    ----------
    slot_types : tuple of int
        The type of each traffic slot, 1 heavy, 2 light, 3 car (slots 1..N).
    parameters : dict
        Per type, the parameters of its model (``Truck18Params`` or ``QuarterCarParams``
        fields); missing ones keep the defaults: the paper's truck, light truck
        (``LIGHT_TRUCK``) and sedan (tables 3 and 4).
    seed : int
        The trucks' S paths: slot k's truck draws from ``truck_seed(seed, k)``.
    substep : float
        Longest integration step of a vehicle, s (> 0).
    park_x : float
        Where the wheels of an empty slot are put, m (off every deck).
    dynamics : bool
        Drive each vehicle's dynamics; False: every wheel carries its static load at its
        nominal place (the front axle's x minus its offset, the lane centre plus its lateral
        offset), as the static response Rs wants.
    """

    slot_types: tuple[int, ...]
    parameters: dict[int, dict[str, Any]] = field(default_factory=dict)
    seed: int = 1
    substep: float = 1e-3
    park_x: float = -1000.0
    dynamics: bool = True

    def check(self, component: str = "WheelLoads") -> None:
        bad = [t for t in self.slot_types if t not in MODELS]
        if bad:
            raise ValueError(f"{component}: slot type {bad[0]!r} is not 1, 2 or 3")
        if not (math.isfinite(self.substep) and self.substep > 0):
            raise ValueError(f"{component}: parameter substep = {self.substep!r} s must be > 0")
        if not math.isfinite(self.park_x):
            raise ValueError(f"{component}: parameter park_x = {self.park_x!r} is not finite")


def vehicle_model(
    vtype: int, parameters: dict[str, Any], seed: int, component: str, compiled: bool = True
) -> Any:
    """The model of a vehicle of traffic type ``vtype`` (ValueError on a bad parameter)."""
    if MODELS[vtype] == "truck18":
        values = {**parameters, "seed": int(seed)}
        return Truck18Model(Truck18Params(**values), f"{component} heavy", compiled=compiled)
    name = TYPE_NAMES[vtype]
    defaults = asdict(LIGHT_TRUCK) if vtype == 2 else {}  # the car's are QuarterCarParams'
    params = QuarterCarParams(**{**defaults, **parameters})
    return QuarterCarModel(params, f"{component} {name}", compiled=compiled)


class Fleet:
    """The vehicles of the traffic slots on one road, and the loads of their wheels.

    Parameters
    ----------
    config : FleetConfig
        Slots, vehicle parameters, seeds, sub-step.
    road : RoadModel or None
        The road they drive; None: a smooth, level road.
    component : str
        Name in error messages.
    compiled : bool
        Step with the compiled kernel (fleet_kernel.c) when every part has one.

    Attributes
    ----------
    wheel_x, wheel_y, fz, fy : ndarray (n_wheels,)
        Per wheel (slots in order, each slot's wheels contiguous): the contact point (m) and
        the loads on the deck (N) after the last ``step`` (or ``place``).
    fz_static : ndarray (n_wheels,)
        The static part of Fz: the vehicle's weight on each wheel while its slot is active.
    """

    def __init__(
        self,
        config: FleetConfig,
        road: RoadModel | None,
        component: str = "WheelLoads",
        compiled: bool = True,
    ) -> None:
        config.check(component)
        self.config = config
        self.road = road
        self.component = component
        self.models = [
            vehicle_model(
                t, config.parameters.get(t, {}), truck_seed(config.seed, k + 1), component, compiled
            )
            for k, t in enumerate(config.slot_types)
        ]
        counts = [m.n_wheels for m in self.models]
        self.first_wheel = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int)
        self.n_wheels = int(sum(counts))
        n = self.n_wheels
        self.wheel_x = np.full(n, config.park_x)
        self.wheel_y = np.zeros(n)
        self.fz, self.fy, self.fz_static = np.zeros(n), np.zeros(n), np.zeros(n)
        # the deck under each wheel (rows w, dw/dt, dw/dx, v) and how old it is, s
        self.deck = np.zeros((4, n))
        self.deck_age = 0.0
        self._deck_seen = np.zeros((4, n))  # the deck values deck_age is counted from
        self._deck_differs = np.zeros((4, n), dtype=bool)  # scratch of deck_changed
        self._x = np.zeros(len(self.models))  # each slot's front axle at the last step, m
        self._active = np.zeros(len(self.models), dtype=bool)  # the vehicles on the road
        # the slots active now and those stepping (on the road before and after), with the
        # int8 views the kernel reads (of _active too): buffers, so that no step makes arrays
        # for the kernel
        self._now = np.zeros(len(self.models), dtype=bool)
        self._stepping = np.zeros(len(self.models), dtype=bool)
        self._now8, self._stepping8 = self._now.view(np.int8), self._stepping.view(np.int8)
        self._active8 = self._active.view(np.int8)
        # wheel-steps in the air and wheel-steps counted, while a wheel is on count_on (m)
        self.counts = np.zeros(2, dtype=np.int64)
        self.count_on: tuple[float, float] = (0.0, math.inf)
        # each wheel's slot and nominal geometry (the static loads' placement)
        self.wheel_slot = np.repeat(np.arange(len(self.models)), counts)
        self._offset = np.concatenate([m.wheel_offsets for m in self.models])
        self._lateral = np.concatenate([m.wheel_lateral for m in self.models])
        self._static = np.concatenate([static_loads(m) for m in self.models])
        kernel = FleetKernel(self) if compiled and config.dynamics else None
        self.kernel_reason = "compiled=False" if kernel is None else kernel.reason
        self.kernel = kernel if kernel is not None and kernel.available else None

    def use_outputs(self, *arrays: np.ndarray) -> None:
        """Write (wheel_x, wheel_y, fz, fy, fz_static) into these arrays from now on (an
        FMU's own output arrays, so that nothing is copied per step)."""
        names = ("wheel_x", "wheel_y", "fz", "fy", "fz_static")
        for name, array in zip(names, arrays, strict=True):
            if array.shape != (self.n_wheels,) or array.dtype != float:
                raise ValueError(f"{self.component}: output array {name} has the wrong shape")
            array[:] = getattr(self, name)
            setattr(self, name, array)
        if self.kernel is not None:
            self.kernel.bind_outputs()

    def use_deck(self, deck: np.ndarray) -> None:
        """Read the deck under the wheels from ``deck`` (4, n_wheels) from now on (an FMU's
        input array): rows w (m, + up), dw/dt (m/s), dw/dx (1), v (m, + left)."""
        if deck.shape != (4, self.n_wheels) or deck.dtype != float:
            raise ValueError(f"{self.component}: deck input array has the wrong shape")
        deck[:] = self.deck
        self.deck = deck
        if self.kernel is not None:
            self.kernel.bind_outputs()

    def deck_changed(self) -> bool:
        """Whether the deck values differ from those ``deck_age`` counts from; if so, they are
        taken as the deck now (age 0)."""
        if self.kernel is not None:
            changed = self.kernel.deck_changed()  # the same comparison and copy, in C
        else:
            # a != b and any, into a buffer: array_equal's checks cost more than the comparison
            changed = bool(np.not_equal(self.deck, self._deck_seen, out=self._deck_differs).any())
            if changed:
                self._deck_seen[:] = self.deck
        if changed:
            self.deck_age = 0.0
        return changed

    @property
    def lift_off_steps(self) -> int:
        """Wheel-steps in the air (Fz = 0) while on ``count_on``."""
        return int(self.counts[0])

    @property
    def wheel_steps(self) -> int:
        """Wheel-steps counted (on ``count_on``)."""
        return int(self.counts[1])

    # ------------------------------------------------------------------ the road
    def surface(self, xs: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Road elevation (m) and slope (1) at contact points; zeros on a smooth road."""
        if self.road is None:
            return np.zeros(len(xs)), np.zeros(len(xs))
        return self.road.query(np.asarray(xs, dtype=float), np.asarray(ys, dtype=float))

    def _inputs(self, k: int, x: float, v: float, y: float, tau: float) -> VehicleInputs:
        """Slot k's vehicle's inputs at front-axle position x: the road under its wheels, and
        the deck under them carried forward over tau seconds."""
        model = self.models[k]
        w = slice(self.first_wheel[k], self.first_wheel[k] + model.n_wheels)
        deck_w, dwdt, dwdx, deck_v = (row[w] for row in self.deck)
        inputs = VehicleInputs(
            x, v, y, None, None, deck_w + (dwdt + v * dwdx) * tau, dwdt.copy(), dwdx.copy(),
            deck_v.copy(),
        )  # fmt: skip
        inputs.road_r, inputs.road_drdx = self.surface(*model.contact_points(inputs))
        return inputs

    # ------------------------------------------------------------------ stepping
    def place(self, active: np.ndarray, x: np.ndarray, v: np.ndarray, y: np.ndarray) -> None:
        """Put the vehicles of active slots on the road at rest in equilibrium (t = 0)."""
        active = self._active_now(active)
        self.deck_changed()
        for k in range(len(self.models)):
            if active[k] and self.config.dynamics:
                self._activate(k, float(x[k]), float(v[k]), float(y[k]))
            self._x[k] = x[k]
        self._active[:] = active
        self._write(x, v, y)

    def _activate(self, k: int, x: float, v: float, y: float) -> None:
        # the wheel positions depend on the state (the truck's wheel x): place it twice
        for _ in range(2):
            inputs = self._inputs(k, x, v, y, self.deck_age)
            inputs.check(self.component)
            self.models[k].activate(inputs)

    def step(
        self, dt: float, active: np.ndarray, x: np.ndarray, v: np.ndarray, y: np.ndarray
    ) -> None:
        """Advance every vehicle over dt to the slots' state at the end of the step."""
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"{self.component}: step size dt = {dt!r} s must be > 0")
        n_sub = max(1, math.ceil(dt / self.config.substep - 1e-9))
        active = self._active_now(active)
        if not self.config.dynamics:
            self._x[:], self._active[:] = x, active
            self._write(x, v, y)
            return
        self.deck_changed()
        stepping = self._stepping  # the slots that drive: on the road before and after
        if self.kernel is not None:
            changes = self.kernel.activity()
        else:
            np.logical_and(active, self._active, out=stepping)
            changes = 1  # the loop below finds them
        if changes:
            for k in np.flatnonzero(active != self._active):  # arrivals and departures
                if active[k]:
                    self._activate(k, float(x[k]), float(v[k]), float(y[k]))
                else:
                    self.models[k].deactivate()
            self._active[:] = active
        if self.kernel is not None:
            bad = self.kernel.step(x, v, y, dt / n_sub, n_sub)
            if bad:
                self._python_step(stepping, x, v, y, dt, n_sub, only=bad - 1)  # names it
        else:
            self._python_step(stepping, x, v, y, dt, n_sub)
        self._x[:] = x
        self.deck_age += dt
        self._write(x, v, y)

    def refresh(self, active: np.ndarray, x: np.ndarray, v: np.ndarray, y: np.ndarray) -> bool:
        """Redo the loads if the deck has been set anew since the last step (a feed-through:
        the loads now are on the deck now); wheel-steps are not counted again."""
        if not self.config.dynamics or not self.deck_changed():
            return False
        self._active_now(active)
        self._write(x, v, y, count=False)
        return True

    def _active_now(self, active: np.ndarray) -> np.ndarray:
        """``active`` (any numbers: nonzero is active) as the slots active now, a bool buffer
        that ``_write`` reads (and the kernel, through its int8 view)."""
        np.copyto(self._now, active, casting="unsafe")
        return self._now

    def _python_step(self, stepping: np.ndarray, x: np.ndarray, v: np.ndarray, y: np.ndarray,
                     dt: float, n_sub: int, only: int | None = None) -> None:  # fmt: skip
        """The sub-steps of the slots with ``stepping`` (or of slot ``only``), in Python."""
        slots = np.flatnonzero(stepping) if only is None else [only]
        h = dt / n_sub
        for k in slots:
            model, x0, xk = self.models[k], float(self._x[k]), float(x[k])
            for j in range(n_sub):
                xj, tau = x0 + (xk - x0) * j / n_sub, self.deck_age + j * h
                inputs = self._inputs(k, xj, float(v[k]), float(y[k]), tau)
                inputs.check(self.component)
                model.step(h, inputs)

    def _write(self, x: np.ndarray, v: np.ndarray, y: np.ndarray, count: bool = True) -> None:
        """The wheels' contact points and loads now (the slots active now, their state on the
        road at x, the deck carried forward over deck_age); wheel-steps on count_on are
        counted if ``count``."""
        active = self._now
        if not self.config.dynamics:
            self._write_static(active, x, y)
            return
        if self.kernel is not None and not self.kernel.write(x, v, y, count):
            return
        lo, hi = self.count_on
        for k, model in enumerate(self.models):
            w = slice(self.first_wheel[k], self.first_wheel[k] + model.n_wheels)
            if not active[k]:
                self.wheel_x[w], self.wheel_y[w] = self.config.park_x, 0.0
                self.fz[w], self.fy[w], self.fz_static[w] = 0.0, 0.0, 0.0
                continue
            inputs = self._inputs(k, float(x[k]), float(v[k]), float(y[k]), self.deck_age)
            inputs.check(self.component)
            xs, ys = model.contact_points(inputs)
            fz, fy, _ = model.contact_forces(inputs)
            self.wheel_x[w], self.wheel_y[w] = xs, ys
            self.fz[w], self.fy[w] = fz, fy
            self.fz_static[w] = static_loads(model)
            if count:
                on = (xs >= lo) & (xs <= hi)
                self.counts += (int((on & (fz <= 0.0)).sum()), int(on.sum()))

    def _write_static(self, active: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        on = active[self.wheel_slot]
        self.wheel_x[:] = np.where(on, x[self.wheel_slot] - self._offset, self.config.park_x)
        self.wheel_y[:] = np.where(on, y[self.wheel_slot] + self._lateral, 0.0)
        self.fz_static[:] = np.where(on, self._static, 0.0)
        self.fz[:] = self.fz_static
        self.fy[:] = 0.0

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict[str, Any]:
        return {
            "models": [m.get_state() for m in self.models],
            "x": self._x.copy(),
            "active": self._active.copy(),
            "counts": self.counts.copy(),
            "deck_age": self.deck_age,
            "deck_seen": self._deck_seen.copy(),
            "outputs": [a.copy() for a in (self.wheel_x, self.wheel_y, self.fz, self.fy,
                                           self.fz_static)],
        }  # fmt: skip

    def set_state(self, state: dict[str, Any]) -> None:
        for model, s in zip(self.models, state["models"], strict=True):
            model.set_state(s)
        self._x[:] = state["x"]
        self._active[:] = state["active"]
        self.counts[:] = state["counts"]
        self.deck_age = state["deck_age"]
        self._deck_seen[:] = state["deck_seen"]
        for a, saved in zip((self.wheel_x, self.wheel_y, self.fz, self.fy, self.fz_static),
                            state["outputs"], strict=True):  # fmt: skip
            a[:] = saved


def static_loads(model: Any) -> np.ndarray:
    """The static wheel loads of a vehicle model, N (+ down)."""
    if isinstance(model, Truck18Model):
        return model.static_load
    return np.array([model.t0])
