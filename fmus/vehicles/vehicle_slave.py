"""VehicleSlave: what the three vehicle FMUs (QuarterCar, Truck18, MovingLoad) share.

Owns the vehicle interface of docs/conventions.md (inputs x, v, y, active and per wheel
road_r, road_drdx, deck_w, deck_dwdt, deck_dwdx, deck_v; outputs per wheel x, y, Fz, Fy, Fx),
activation and deactivation, and the timing of the inputs. An adapter derives from it, builds
its physics in ``make_model``, declares its own outputs with ``output_storage`` and writes
them in ``extra_outputs`` (the numpy path).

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

Two paths, the same numbers: with the model's compiled kernel (``model.kernel``), the inputs
live in one array laid out as the kernel's input struct, the outputs in another, and a step
or an output refresh is one C call on them (``kernel_call.BoundCall``); without it (no
compiler, ``VBI_KERNELS=0``, or ``"compiled": false`` in resources/structure.json), the numpy
models run on ``VehicleInputs`` built by ``current_inputs``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pythonfmu.enums import Fmi2Status

from fmus.common.slave import VbiSlave
from fmus.vehicles.activation import Activation
from fmus.vehicles.contact import MOTION_INPUTS, SURFACE_INPUTS, WHEEL_OUTPUTS, VehicleInputs

#: what a wheel's forces depend on now (feed-through): every input
_SURFACE = [*MOTION_INPUTS, "active", *SURFACE_INPUTS]
#: the wheel outputs' attributes (out_x, ..., fx: arrays of n values) and what they depend on
_WHEEL_OUTPUTS = {
    "x": ("out_x", ["x", "v"]),
    "y": ("out_y", ["x", "v", "y"]),
    "Fz": ("fz", _SURFACE),
    "Fy": ("fy", _SURFACE),
    "Fx": ("fx", _SURFACE),
}


class VehicleSlave(VbiSlave):
    """Base adapter of a vehicle FMU; subclasses implement ``make_model``."""

    state_attributes = (
        "vehicle_state",
        "_age",
        "_x_step",
        "_ahead",
        "activation",
    )

    def declare_interface(self, n_wheels: int, n_extra: int = 0) -> None:
        """Declare the inputs and outputs every vehicle FMU has (docs/conventions.md).

        ``n_extra`` values of the output array follow the wheel outputs, for the adapter's
        own outputs (``output_storage``), in the order of the kernel's output struct.
        """
        self.n_wheels = n = n_wheels
        self.model: Any = None
        self._call: Any = None  # the kernel's bound call, or None: the numpy path
        self._age = 0.0  # s since the inputs were last set
        self._x_step: float | None = None  # length of the first step after that set
        self._ahead = False  # the set inputs belong to the end of the first step after it
        self._rolled_back = False  # the FMU state was set and no step taken since
        self.activation = Activation()  # when the model is put on the road
        # inputs: x, v, y, then the wheel rows (the kernel's *_inputs struct)
        self._in = np.zeros(3 + 6 * n)
        for k, (name, (unit, text)) in enumerate(MOTION_INPUTS.items()):
            self.add_scalar(name, "input", 0.0, text, unit, storage=self._in[k : k + 1])
        # in an array of its own, as every input: the pyshim moves it with the others
        self._active_in = np.zeros(1, dtype=bool)
        self.add_scalar("active", "input", False, "On the road (else zero loads)", type_=bool,
                        storage=self._active_in)  # fmt: skip
        # self.road_r, ..., self.deck_v: the arrays of n values under the wheels
        for k, (name, (unit, text)) in enumerate(SURFACE_INPUTS.items()):
            row = self._in[3 + k * n : 3 + (k + 1) * n]
            setattr(self, name, self.add_input_array(f"wheel[{{}}].{name}", n, unit, text,
                                                     storage=row))  # fmt: skip
        # outputs: per wheel x, y, Fz, Fy, Fx, then the adapter's (the kernel's *_outputs)
        self._out = np.zeros(5 * n + n_extra)
        self._extra_used = 5 * n
        for k, (name, (unit, text)) in enumerate(WHEEL_OUTPUTS.items()):
            attribute, depends_on = _WHEEL_OUTPUTS[name]
            array = self.add_output_array(f"wheel[{{}}].{name}", n, unit, text,
                                          depends_on=depends_on,
                                          storage=self._out[k * n : (k + 1) * n])  # fmt: skip
            setattr(self, attribute, array)

    def output_storage(self, size: int = 1) -> np.ndarray:
        """The next ``size`` values of the output array, for an adapter output's storage."""
        start = self._extra_used
        if start + size > self._out.size:
            raise ValueError(f"{type(self).__name__}: more outputs than declare_interface said")
        self._extra_used += size
        return self._out[start : start + size]

    # ------------------------------------------------------------------ hooks
    def make_model(self) -> Any:
        """Build the physics from the parameters (raise ValueError on a bad one)."""
        raise NotImplementedError

    def extra_outputs(self, inputs: VehicleInputs) -> None:
        """Write the adapter's own outputs (body acceleration, deflections) on the numpy
        path; the kernel writes them itself. Default: none."""

    @property
    def active(self) -> bool:
        """The ``active`` input: the vehicle is on the road."""
        return bool(self._active_in[0])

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

    def _ages(self) -> tuple[float, float]:
        """(s since the surface inputs' instant, s since the position's; see current_inputs)."""
        lead = self._x_step or 0.0  # the set x (and, ahead, the surface) belong this far on
        return (self._age - lead if self._ahead else self._age), max(0.0, self._age - lead)

    def current_inputs(self) -> VehicleInputs:
        """The inputs carried forward to now (first-order hold over ``self._age`` s).

        The surface (road and deck) is carried forward with its rates from when it was set.
        The position ``x`` comes from the traffic model, which a Gauss–Seidel master steps
        before the vehicle, so a freshly set ``x`` already belongs to the end of the coming
        step; it is carried forward at ``v`` only over later steps without a new value
        (docs/master.md). Inputs set after a rollback belong to the end of the coming step,
        the surface included: during that step it is carried back from there.
        """
        x, v, y = (float(a) for a in self._in[:3])
        age, x_age = self._ages()
        if age == 0.0:
            return VehicleInputs(
                x, v, y, self.road_r, self.road_drdx, self.deck_w,
                self.deck_dwdt, self.deck_dwdx, self.deck_v,
            )  # fmt: skip
        return VehicleInputs(
            x + v * x_age, v, y,
            self.road_r + v * self.road_drdx * age, self.road_drdx,
            self.deck_w + (self.deck_dwdt + v * self.deck_dwdx) * age,
            self.deck_dwdt, self.deck_dwdx, self.deck_v,
        )  # fmt: skip

    # ------------------------------------------------------------------ life cycle
    def initialize(self) -> None:
        self.model = self.make_model()
        kernel = getattr(self.model, "kernel", None)
        self._call = None if kernel is None else kernel.bind(self._in, self._out)
        if self._call is None:
            reason = getattr(self.model, "kernel_reason", "no compiled kernel")
            self.log(f"{type(self).__name__}: the numpy step runs: {reason}", Fmi2Status.ok)
        self.update_outputs()

    def compiled(self) -> bool:
        """Whether this build may use the compiled kernel (``"compiled"`` in structure.json)."""
        return bool(self.structure.get("compiled", True))

    def _sync_activation(self) -> None:
        """Follow the ``active`` input (``Activation.sync``: placed again until the first step;
        activated during the run, a first step that only places it)."""
        self.activation.sync(self.active, self.model, self.current_inputs, type(self).__name__)

    def _bad_input(self) -> None:
        """Raise the ValueError naming the input the kernel found not finite (or v < 0)."""
        self.current_inputs().check(type(self).__name__)
        raise ValueError(f"{type(self).__name__}: an input is not finite")  # not reached

    def update_outputs(self) -> None:
        model = self.model
        if model is None:
            return
        if self.activation.fresh or self.active != model.active:
            self._sync_activation()
        call = self._call
        if call is not None:
            s, lead = call.struct, self._x_step or 0.0  # the ages of _ages, inline: hot path
            s.age = self._age - lead if self._ahead else self._age
            s.x_age = self._age - lead if self._age > lead else 0.0
            s.active = model.active
            if call.forces(call.ref):
                self._bad_input()
            return
        inputs = self.current_inputs()
        if model.active:
            inputs.check(type(self).__name__)
        xs, ys = model.contact_points(inputs)
        fz, fy, fx = model.contact_forces(inputs)
        self.out_x[:], self.out_y[:] = xs, ys
        self.fz[:], self.fy[:], self.fx[:] = fz, fy, fx
        self.extra_outputs(inputs)

    def advance(self, current_time: float, step_size: float) -> None:
        if self._ahead and self._x_step is None:
            self._x_step = step_size  # the step the inputs set after a rollback close
        self._rolled_back = False
        model = self.model
        activation = self.activation
        if activation.fresh or self.active != model.active:
            self._sync_activation()
        if activation.integrates():  # not the step that only places a vehicle just activated
            if model.active:
                call = self._call
                if call is not None:
                    model.kernel.use(step_size, self._in[1])  # propagators of step and speed
                    s, lead = call.struct, self._x_step or 0.0  # _ages, inline
                    s.age = self._age - lead if self._ahead else self._age
                    s.x_age = self._age - lead if self._age > lead else 0.0
                    if call.step(call.ref):
                        self._bad_input()
                else:
                    inputs = self.current_inputs()
                    inputs.check(type(self).__name__)
                    model.step(step_size, inputs)
        if self._x_step is None:
            self._x_step = step_size  # the step the set x closes (see current_inputs)
        self._age += step_size
        # outputs are refreshed lazily (VbiSlave calls update_outputs before they are read)

    def declare_parameters(self, table: dict[str, tuple[Any, str | None, str]]) -> None:
        """Declare parameters from {name: (default, unit, description)}; ints stay Integer."""
        for name, (default, unit, description) in table.items():
            type_ = int if isinstance(default, int | np.integer) else float
            self.add_parameter(name, default, description, unit, type_=type_)
