"""VbiSlave: the base class of every FMU in this project, a thin layer over pythonfmu's Fmi2Slave.

It owns what the component adapters should not each write again:

- declaring a variable with causality, unit, description and ``initial`` in one call
  (pythonfmu 0.7 has no units: ``to_xml`` adds the ``unit`` attributes and UnitDefinitions);
- arrays of variables (``wheel[1].Fz`` ... ``wheel[n].Fz``) backed by one numpy array each,
  with batch ``get_real``/``set_real`` that touch numpy, not one Python getter per variable,
  and a table of where they live for the pyshim, which then moves them in C
  (fmus/common/direct_io.py);
- the output dependencies written into ModelStructure, so a master can tell a direct
  feed-through output (depends on inputs now) from one that only changes in ``do_step``;
- structural parameters (number of wheels, slots, points) read from
  ``resources/structure.json``, which ``orchestrator.build`` writes when it builds the FMU;
- FMU state get/set for a master's rollback: a deep copy of the attributes named in
  ``state_attributes`` and of every variable;
- parameter checks and failures: an exception raised in ``initialize``, ``advance`` or
  ``update_outputs`` becomes an FMI error whose log message is the exception text (see the
  note at ``exit_initialization_mode`` on why nothing is re-raised into pythonfmu).

Usage in an adapter::

    class Road(VbiSlave):
        description = "Road roughness ..."

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            n = int(self.structure.get("n_points", 8))
            self.add_parameter("seed", 1, "Random seed of the phases", type_=int)
            self.x = self.add_input_array("point[{}].x", n, "m", "Query point along the road")
            self.r = self.add_output_array("point[{}].r", n, "m", "Elevation", depends_on=["x"])

        def initialize(self):       # parameters are set: build the physics, check them
            self.model = RoadModel(seed=self.seed, ...)

        def update_outputs(self):   # called before outputs are read, if inputs changed
            self.r[:] = self.model.elevation(self.x)

        def advance(self, t, dt):   # one communication step
            ...
"""

from __future__ import annotations

import copy
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real, String

from fmus.common import direct_io

# SI base-unit exponents (kg, m, s, rad) of every unit our FMUs declare; "factor" converts a
# value in the unit to SI (FMI BaseUnit semantics: value_SI = factor * value).
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "m": {"m": 1},
    "m2": {"m": 2},
    "m3": {"m": 3},
    "m4": {"m": 4},
    "s": {"s": 1},
    "a": {"s": 1, "factor": 31557600.0},  # year (Julian), for service-year parameters
    "1/a": {"s": -1, "factor": 1 / 31557600.0},
    "Hz": {"s": -1},
    "kg": {"kg": 1},
    "kg/m": {"kg": 1, "m": -1},
    "kg/m3": {"kg": 1, "m": -3},
    "kg.m2": {"kg": 1, "m": 2},
    "kg.m2/m": {"kg": 1, "m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N/rad": {"kg": 1, "m": 1, "s": -2, "rad": -1},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "m/km": {"factor": 1e-3},  # IRI: metres of rise per kilometre
    "1/m": {"m": -1},
    "1/s": {"s": -1},
    "veh/km": {"m": -1, "factor": 1e-3},
    "veh/h": {"s": -1, "factor": 1 / 3600},
}

_CAUSALITY = {
    "parameter": Fmi2Causality.parameter,
    "input": Fmi2Causality.input,
    "output": Fmi2Causality.output,
    "local": Fmi2Causality.local,
    "calculatedParameter": Fmi2Causality.calculatedParameter,
}
_TYPES = {float: Real, int: Integer, bool: Boolean, str: String}
#: numpy dtype of a batch get of each FMI type (``VbiSlave._get``)
_DTYPES = {Real: float, Integer: np.int64, Boolean: bool}
_DIRTY, _EPOCH = 0, 1  # the entries of VbiSlave._flags


class _FmuFailure(Exception):
    """Raised by ``VbiSlave.fail`` and caught by the callback guards: never reaches C."""


class _ArrayField:
    """One indexed family of variables, e.g. ``point[1..n].r``, stored in one numpy array."""

    def __init__(self, values: np.ndarray, causality: str) -> None:
        self.values = values
        self.causality = causality
        self.lazy: _LazyOutputs | None = None


class _LazyOutputs:
    """Output arrays computed together, only when read, once per step or change of inputs."""

    def __init__(self, compute: Any) -> None:
        self.compute = compute
        # [the slave's epoch they were computed in]: a list, or a view of the array the
        # pyshim's direct get reads (fmus/common/direct_io.py)
        self.cell: Any = [-1]


class _Plan:
    """How to move the values of one list of value references (cached per list).

    ``runs`` are (array, start, stop, first position) slices of array fields in the order of
    the list, consecutive fields that lie next to each other in one buffer merged into one;
    ``scalars`` (position, variable) the rest; ``lazy`` the groups of lazily computed outputs
    the list touches.
    """

    def __init__(self, runs: list, scalars: list, lazy: tuple, n: int) -> None:
        self.runs = runs
        self.scalars = scalars
        self.lazy = lazy
        self.n = n
        # the common case: one contiguous slice of one array
        self.single = runs[0][:3] if len(runs) == 1 and not scalars and runs[0][3] == 0 else None
        # several slices of one buffer and nothing else: one fancy-index gather or scatter
        self.gather: tuple[np.ndarray, np.ndarray] | None = None
        if len(runs) > 1 and not scalars and all(r[0] is runs[0][0] for r in runs):
            index = np.concatenate([np.arange(a, b) for _, a, b, _ in runs])
            self.gather = (runs[0][0], index)


def _in_buffer(values: np.ndarray, flats: dict[int, np.ndarray]) -> tuple[np.ndarray, int]:
    """(the flat 1-D view of the buffer ``values`` lies in, index of ``values[0]`` there).

    A field whose storage is a row of a 2-D array (``add_array(..., storage=)``) lies in that
    array's buffer; fields that follow each other there can be moved as one slice. ``flats``
    keeps one view per buffer, so that runs of one buffer share the view object.
    """
    root = values
    while isinstance(root.base, np.ndarray):
        root = root.base
    if values.ndim != 1 or values.strides[0] != values.itemsize or not root.flags.c_contiguous:
        return values, 0
    flat = flats.get(id(root))  # the roots stay alive while flats is in use: ids are unique
    if flat is None:
        flat = flats[id(root)] = root.reshape(-1)
    return flat, (values.ctypes.data - flat.ctypes.data) // values.itemsize


class VbiSlave(Fmi2Slave):
    """Base of our FMUs: declared variables with units, numpy arrays, state, checks.

    Subclasses implement ``initialize()`` (build the physics from parameters; raise ValueError
    on bad input), ``advance(t, dt)`` (one communication step: read inputs, step the physics,
    write outputs), and optionally ``update_outputs()`` for outputs that depend directly on
    inputs (feed-through). Do not override ``do_step``: it wraps ``advance`` with the error
    handling and the feed-through bookkeeping.
    """

    #: attribute names deep-copied by get/set FMU state, besides every declared variable
    state_attributes: tuple[str, ...] = ()

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.structure: dict[str, Any] = read_structure(self.resources)
        self._units: dict[int, str] = {}
        self._depends_on: dict[int, list[str] | None] = {}
        self._field_of: dict[int, tuple[_ArrayField, int]] = {}
        self._fields: dict[str, _ArrayField] = {}
        self._plans: dict[tuple[int, ...], _Plan] = {}
        # the plans of the tuples an in-process host passes every step, by the tuple's
        # identity: hashing a tuple of a few hundred references costs microseconds
        self._plans_by_id: dict[int, tuple[tuple[int, ...], _Plan]] = {}
        self._lazy_groups: list[_LazyOutputs] = []
        # [inputs changed since the outputs were updated, the epoch (counts steps and input
        # changes: when lazy outputs must be redone)]: a list, or a view of the array the
        # pyshim's direct get/set reads and writes (fmus/common/direct_io.py)
        self._flags: Any = [1, 0]
        self._name_to_vr: dict[str, int] = {}
        self._error: str | None = None  # set once the FMU has failed; later steps fail too
        # ERROR and FATAL messages logged so far: a C host in this process reads it after
        # each call (orchestrator/compiled_step.py), as it counts an FMU's logger calls
        self.errors_logged = np.zeros(1, dtype=np.int32)
        self._direct = direct_io.attach(self)

    # ----------------------------------------------------------------- declaration helpers
    def _register(
        self,
        name: str,
        causality: str,
        type_: type,
        start: Any,
        unit: str | None,
        description: str,
        getter: Any,
        setter: Any,
        depends_on: list[str] | None = None,
        variability: str | None = None,
    ) -> None:
        if unit is not None and unit not in UNITS:
            raise KeyError(f"{type(self).__name__}: unit {unit!r} of {name} is not in UNITS")
        kwargs: dict[str, Any] = {"causality": _CAUSALITY[causality], "description": description}
        if causality == "parameter":
            kwargs["variability"] = (
                Fmi2Variability.tunable if variability == "tunable" else Fmi2Variability.fixed
            )
        elif type_ is float:
            kwargs["variability"] = Fmi2Variability.continuous
        else:
            kwargs["variability"] = Fmi2Variability.discrete
        if causality == "output":
            kwargs["initial"] = Fmi2Initial.exact
        if causality == "calculatedParameter":
            kwargs["initial"] = Fmi2Initial.calculated
        var = _TYPES[type_](name, start=start, getter=getter, setter=setter, **kwargs)
        self.register_variable(var, nested=False)
        vr = var.value_reference
        self._name_to_vr[name] = vr
        if unit is not None and type_ is float:
            self._units[vr] = unit
        if causality == "output":
            self._depends_on[vr] = depends_on

    def add_parameter(
        self,
        name: str,
        start: Any,
        description: str,
        unit: str | None = None,
        type_: type = float,
        tunable: bool = False,
    ) -> None:
        """Declare a scalar parameter stored as attribute ``self.<name>`` (dots become ``_``)."""
        attr = name.replace(".", "_")
        setattr(self, attr, type_(start))
        self._register(
            name,
            "parameter",
            type_,
            type_(start),
            unit if type_ is float else None,
            description,
            lambda: getattr(self, attr),
            lambda v: setattr(self, attr, type_(v)),
            variability="tunable" if tunable else None,
        )

    def add_scalar(
        self,
        name: str,
        causality: str,
        start: Any,
        description: str,
        unit: str | None = None,
        type_: type = float,
        depends_on: list[str] | None = None,
        storage: np.ndarray | None = None,
    ) -> None:
        """Declare a scalar input or output stored as attribute ``self.<name>``.

        With ``storage`` (one value of the type's dtype, e.g. ``a[3:4]`` of an array a
        compiled kernel reads or writes) the value lives there instead, and batch get/set
        move it with the arrays it lies next to (no attribute).
        """
        if storage is not None:
            self._add_field(name, [name], causality, unit, [description], start, type_,
                            depends_on, storage)  # fmt: skip
            return
        attr = name.replace(".", "_")
        setattr(self, attr, type_(start))

        def setter(v: Any) -> None:
            setattr(self, attr, type_(v))
            self._flags[_DIRTY] = 1

        self._register(
            name,
            causality,
            type_,
            type_(start),
            unit,
            description,
            lambda: getattr(self, attr),
            setter,
            depends_on=depends_on,
        )

    def add_array(
        self,
        pattern: str,
        n: int,
        causality: str,
        unit: str | None,
        description: str,
        start: Any = 0.0,
        type_: type = float,
        depends_on: list[str] | None = None,
        storage: np.ndarray | None = None,
    ) -> np.ndarray:
        """Declare ``pattern.format(i)`` for i = 1..n; return the numpy array behind them.

        ``pattern`` holds one ``{}`` for the 1-based index, e.g. ``"wheel[{}].Fz"``. The
        returned array is the storage: write it in place (``arr[:] = ...``), never rebind it.
        ``storage`` (n values of the type's dtype) is used as that array when given, e.g. a
        row of a 2-D array that a compiled kernel reads in one piece.
        """
        names = [pattern.format(i + 1) for i in range(n)]
        texts = [f"{description} (index {i + 1})" for i in range(n)]
        return self._add_field(pattern, names, causality, unit, texts, start, type_, depends_on,
                               storage)  # fmt: skip

    def _add_field(
        self,
        key: str,
        names: list[str],
        causality: str,
        unit: str | None,
        descriptions: list[str],
        start: Any,
        type_: type,
        depends_on: list[str] | None,
        storage: np.ndarray | None,
    ) -> np.ndarray:
        """Register the variables ``names``, backed by one numpy array (returned)."""
        n = len(names)
        dtype = {float: float, int: np.int64, bool: bool, str: object}[type_]
        if storage is None:
            values = np.full(n, start, dtype=dtype)
        else:
            if storage.shape != (n,) or storage.dtype != dtype:
                raise ValueError(f"{key}: storage must be ({n},) {np.dtype(dtype)}")
            values = storage
            values[:] = start
        field = _ArrayField(values, causality)
        self._fields[key] = field
        for i, name in enumerate(names):

            def getter(i: int = i) -> Any:
                return type_(values[i])

            def setter(v: Any, i: int = i) -> None:
                values[i] = v
                self._flags[_DIRTY] = 1

            self._register(
                name,
                causality,
                type_,
                start,
                unit,
                descriptions[i],
                getter,
                setter,
                depends_on=depends_on,
            )
            self._field_of[self._name_to_vr[name]] = (field, i)
        return values

    def add_input_array(
        self, pattern: str, n: int, unit: str | None, description: str, **kw: Any
    ) -> np.ndarray:
        """Shorthand for ``add_array(..., causality="input")``."""
        return self.add_array(pattern, n, "input", unit, description, **kw)

    def add_output_array(
        self, pattern: str, n: int, unit: str | None, description: str, **kw: Any
    ) -> np.ndarray:
        """Shorthand for ``add_array(..., causality="output")``."""
        return self.add_array(pattern, n, "output", unit, description, **kw)

    def lazy_outputs(self, arrays: list[np.ndarray], compute: Any) -> None:
        """Compute the output arrays ``arrays`` (from ``add_output_array``) only when a master
        reads one of them, by ``compute()``, once after each step or change of inputs."""
        group = _LazyOutputs(compute)
        self._lazy_groups.append(group)
        for field in self._fields.values():
            if any(field.values is a for a in arrays):
                field.lazy = group

    # ----------------------------------------------------------------- hooks for subclasses
    def initialize(self) -> None:
        """Build the physics from the parameters. Raise ValueError with a clear message."""

    def update_outputs(self) -> None:
        """Recompute outputs that depend directly on inputs (feed-through); default: none."""

    def advance(self, current_time: float, step_size: float) -> None:
        """Advance the physics over one communication step; subclasses implement it."""
        raise NotImplementedError

    def inputs_set(self) -> None:
        """Called after a master has set values (inputs); default: nothing."""

    # ----------------------------------------------------------------- FMI life cycle
    # A Python exception must never leave a pythonfmu callback: pythonfmu 0.7's exception path
    # corrupts the interpreter (a later garbage collection crashes the process). So every
    # callback catches, logs the message as an FMI error, and reports failure by its return
    # value: do_step returns False (fmi2Error). exitInitializationMode cannot return an error
    # in pythonfmu; the error is logged there (our master checks the log after the call) and
    # every later doStep fails with the same message (any other master stops there).
    def exit_initialization_mode(self) -> None:
        self._guard(self.initialize)
        self._flags[_DIRTY] = 1
        self._flags[_EPOCH] += 1
        if self._direct is not None:
            self._direct.enable()

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._error is None:
            try:  # _guard, inline: this runs every step
                self.advance(current_time, step_size)
            except Exception as exc:  # noqa: BLE001 - nothing may cross into pythonfmu's C code
                self._failed(exc, current_time)
        else:
            self.log(self._error, Fmi2Status.error, "logStatusError")
        self._flags[_DIRTY] = 1
        self._flags[_EPOCH] += 1
        return self._error is None

    def log(self, msg: str, status: Fmi2Status = Fmi2Status.ok, category: str | None = None,
            debug: Any = None) -> None:  # fmt: skip
        if status in (Fmi2Status.error, Fmi2Status.fatal):
            self.errors_logged[0] += 1
        super().log(msg, status, category, debug)

    def fail(self, message: str) -> None:
        """Stop this FMU with ``message`` (logged as an FMI error); use inside the hooks."""
        raise _FmuFailure(message)

    def _guard(self, func: Any, *args: Any, at: float | None = None) -> None:
        try:
            func(*args)
        except Exception as exc:  # noqa: BLE001 - nothing may cross into pythonfmu's C code
            self._failed(exc, at)

    def _failed(self, exc: Exception, at: float | None = None) -> None:
        """Remember and log the failure ``exc``: this FMU fails from now on."""
        when = f" at t={at:g} s" if at is not None else ""
        text = str(exc) if isinstance(exc, ValueError | _FmuFailure) else repr(exc)
        self._error = f"{type(self).__name__} '{self.instance_name}'{when}: {text}"
        self.log(self._error, Fmi2Status.error, "logStatusError")

    def _refresh(self) -> None:
        if self._flags[_DIRTY] and self._error is None:
            self._flags[_DIRTY] = 0
            try:  # _guard, inline: this runs before every read after a step or a set
                self.update_outputs()
            except Exception as exc:  # noqa: BLE001 - nothing may cross into pythonfmu's C code
                self._failed(exc)

    # ----------------------------------------------------------------- fast batch get/set
    def _plan(self, vrs: tuple[int, ...]) -> _Plan:
        """Runs of consecutive indices of one array field; scalars keep their getters."""
        plan = self._plans.get(vrs)
        if plan is None:
            runs: list[list] = []
            scalars: list[tuple[int, Any]] = []
            lazy: list[_LazyOutputs] = []
            for pos, vr in enumerate(vrs):
                hit = self._field_of.get(vr)
                if hit is None:
                    scalars.append((pos, self.vars[vr]))
                    continue
                field, index = hit
                if field.lazy is not None and field.lazy not in lazy:
                    lazy.append(field.lazy)
                last = runs[-1] if runs else None
                if last and last[0] is field.values and last[2] == index and last[4] == pos:
                    last[2], last[4] = index + 1, pos + 1  # extends the run
                else:
                    runs.append([field.values, index, index + 1, pos, pos + 1])
            plan = _Plan(self._merged(runs), scalars, tuple(lazy), len(vrs))
            self._plans[vrs] = plan
        return plan

    def _plan_of(self, vrs: tuple[int, ...]) -> _Plan:
        """``_plan(vrs)``, looked up by the identity of ``vrs`` (kept alive here)."""
        hit = self._plans_by_id.get(id(vrs))
        if hit is not None and hit[0] is vrs:
            return hit[1]
        if len(self._plans_by_id) > 256:  # tuples made per call: keep the lookup small
            self._plans_by_id.clear()
        plan = self._plan(vrs)
        self._plans_by_id[id(vrs)] = (vrs, plan)
        return plan

    def _merged(self, runs: list[list]) -> list[tuple]:
        """The runs (array, start, stop, pos, pos_end) as slices of the buffers they lie in,
        a run that continues the previous one in its buffer (and in the list) joined to it."""
        flats: dict[int, np.ndarray] = {}
        merged: list[list] = []
        for values, start, stop, pos, pos_end in runs:
            flat, offset = _in_buffer(values, flats)
            last = merged[-1] if merged else None
            if last and last[0] is flat and last[2] == offset + start and last[4] == pos:
                last[2], last[4] = offset + stop, pos_end
            else:
                merged.append([flat, offset + start, offset + stop, pos, pos_end])
        return [tuple(r[:4]) for r in merged]

    def _ready(self, groups: tuple[_LazyOutputs, ...] | list[_LazyOutputs]) -> None:
        """Bring the outputs up to date before a read: the feed-through once inputs changed,
        each lazy group of ``groups`` once per step or change of inputs."""
        if self._flags[_DIRTY]:
            self._refresh()
        epoch = self._flags[_EPOCH]
        for group in groups:
            if group.cell[0] != epoch:
                group.cell[0] = epoch
                self._guard(group.compute)

    def _get(self, vrs: list[int], kind: type) -> list:
        plan = self._plans.get(tuple(vrs)) or self._plan(tuple(vrs))
        if self._flags[_DIRTY] or plan.lazy:  # inline: the call costs, every read
            self._ready(plan.lazy)
        if plan.single is not None:
            values, start, stop = plan.single
            return values[start:stop].tolist()
        if plan.gather is not None:
            values, index = plan.gather
            return values[index].tolist()
        # one slice copy per run of an array field: a traffic step moves thousands of values
        if not plan.runs:  # scalars only: no array
            return [var.getter() for _, var in plan.scalars]
        out = np.empty(plan.n, dtype=_DTYPES[kind])
        for values, start, stop, pos in plan.runs:
            out[pos : pos + stop - start] = values[start:stop]
        for pos, var in plan.scalars:
            out[pos] = var.getter()
        return out.tolist()

    def _set(self, vrs: list[int], values: list) -> None:
        plan = self._plans.get(tuple(vrs)) or self._plan(tuple(vrs))
        if plan.single is not None:
            array, start, stop = plan.single
            array[start:stop] = values
        elif plan.gather is not None:
            array, index = plan.gather
            array[index] = values
        else:
            if plan.runs:
                vals = np.asarray(values)
                for array, start, stop, pos in plan.runs:
                    array[start:stop] = vals[pos : pos + stop - start]
            for pos, var in plan.scalars:
                var.setter(values[pos])
        self._flags[_DIRTY] = 1
        self._flags[_EPOCH] += 1
        self.inputs_set()

    def get_into(self, vrs: tuple[int, ...], out: np.ndarray) -> None:
        """Read the variables ``vrs`` into the numpy array ``out``: ``get_real`` and friends
        for a host in this process (the in-process engine of orchestrator.fmu), no lists."""
        plan = self._plan_of(vrs)
        if self._flags[_DIRTY] or plan.lazy:  # inline: the call costs, every read
            self._ready(plan.lazy)
        for values, start, stop, pos in plan.runs:
            out[pos : pos + stop - start] = values[start:stop]
        for pos, var in plan.scalars:
            out[pos] = var.getter()

    def set_from(self, vrs: tuple[int, ...], values: np.ndarray) -> None:
        """Write the numpy array ``values`` to the variables ``vrs`` (``set_real`` in process)."""
        plan = self._plan_of(vrs)
        for array, start, stop, pos in plan.runs:
            array[start:stop] = values[pos : pos + stop - start]
        for pos, var in plan.scalars:
            var.setter(values[pos].item())
        self._flags[_DIRTY] = 1
        self._flags[_EPOCH] += 1
        self.inputs_set()

    # the pyshim's hooks (fmus/common/direct_io.py): called from C, so they return a status
    def _direct_ready(self) -> int:
        """Before a direct read: the feed-through and every stale lazy group. 0: done."""
        try:
            self._ready(self._lazy_groups)
        except BaseException:  # noqa: BLE001 - nothing may cross into the shim's C code
            return 1
        return 0

    def _direct_inputs_set(self) -> int:
        """After a direct write: ``inputs_set``, with the hooks' error handling. 0: done."""
        self._guard(self.inputs_set)
        return 0

    def _has_feedthrough(self) -> bool:
        return type(self).update_outputs is not VbiSlave.update_outputs

    def _has_inputs_set(self) -> bool:
        return type(self).inputs_set is not VbiSlave.inputs_set

    def get_real(self, vrs: list[int]) -> list[float]:
        return self._get(vrs, Real)

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._get(vrs, Integer)

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._get(vrs, Boolean)

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        self._set(vrs, values)

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set(vrs, values)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set(vrs, values)

    # ----------------------------------------------------------------- FMU state
    def _get_fmu_state(self) -> dict[str, Any]:
        state = {name: copy.deepcopy(getattr(self, name)) for name in self.state_attributes}
        state["__fields__"] = {k: f.values.copy() for k, f in self._fields.items()}
        state["__scalars__"] = {
            vr: var.getter() for vr, var in self.vars.items() if vr not in self._field_of
        }
        return state

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        for name in self.state_attributes:
            setattr(self, name, copy.deepcopy(state[name]))
        for key, values in state["__fields__"].items():
            self._fields[key].values[:] = values
        for vr, value in state["__scalars__"].items():
            var = self.vars[vr]
            if var.setter is not None:
                var.setter(value)
        self._flags[_DIRTY] = 1
        self._flags[_EPOCH] += 1

    # ----------------------------------------------------------------- model description
    def to_xml(self, model_options: dict[str, str] | None = None) -> ET.Element:
        root = super().to_xml(model_options or {})
        used = sorted(set(self._units.values()))
        if used:
            unit_defs = ET.Element("UnitDefinitions")
            for unit in used:
                u = ET.SubElement(unit_defs, "Unit", name=unit)
                ET.SubElement(u, "BaseUnit", {k: repr(v) for k, v in UNITS[unit].items()})
            root.insert(list(root).index(root.find("CoSimulation")) + 1, unit_defs)
        variables = root.find("ModelVariables")
        for vr, element in enumerate(variables):
            if vr in self._units:
                element[0].set("unit", self._units[vr])
        self._write_dependencies(root)
        return root

    def _write_dependencies(self, root: ET.Element) -> None:
        """Outputs list the inputs they depend on directly; "" means none (state only)."""
        index_of_input = {
            var.name: vr + 1
            for vr, var in self.vars.items()
            if var.causality == Fmi2Causality.input
        }
        outputs = root.find("ModelStructure/Outputs")
        if outputs is None:
            return
        for unknown in outputs:
            vr = int(unknown.get("index")) - 1
            depends = self._depends_on.get(vr)
            if not depends:
                unknown.set("dependencies", "")
                continue
            # an entry names an input field by its pattern's last part, e.g. "x" -> point[k].x
            indices = sorted(
                idx
                for name, idx in index_of_input.items()
                if any(name == d or name.endswith("." + d) for d in depends)
            )
            unknown.set("dependencies", " ".join(str(i) for i in indices))
            unknown.set("dependenciesKind", " ".join("dependent" for _ in indices))


def read_structure(resources: str | None) -> dict[str, Any]:
    """Structural parameters of this build: ``resources/structure.json``, or {} if absent."""
    if not resources:
        return {}
    path = Path(resources) / "structure.json"
    if not path.is_file():
        return {}
    return json.loads(path.read_text())


def check_positive(component: str, **values: float) -> None:
    """Raise ValueError naming the first value that is not a finite positive number."""
    for name, value in values.items():
        if not (isinstance(value, int | float | np.floating) and math.isfinite(value)):
            raise ValueError(f"{component}: parameter {name} = {value!r} is not a finite number")
        if value <= 0:
            raise ValueError(f"{component}: parameter {name} = {value!r} must be > 0")


def check_finite(component: str, **values: float) -> None:
    """Raise ValueError naming the first value that is not finite."""
    for name, value in values.items():
        if not math.isfinite(float(value)):
            raise ValueError(f"{component}: parameter {name} = {value!r} is not a finite number")
