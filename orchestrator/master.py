"""The co-simulation master: fixed communication step, Gauss–Seidel or Jacobi, options.

One ``CoSimulation`` owns the FMU instances of a system, the exchange of coupling values between
them, and the stepping loop. The semantics, precisely (docs/master.md has the derivation of the
error orders):

- **Gauss–Seidel** (default): FMUs are stepped one after another in the order of the connection
  graph (``step_order``); an FMU stepped later in a step reads its sources' outputs already at
  t+h, an earlier one reads them at t. Direct feed-through FMUs (outputs that depend on inputs
  now, such as a road answering "elevation at x") come after their sources.
- **Jacobi**: every FMU reads its sources' outputs at t, then all step; afterwards the outputs of
  direct feed-through FMUs are re-evaluated at the new inputs (no time advance), in order.
- **Input extrapolation** (``extrapolation="linear"``): an FMU holds its inputs constant over a
  step, so it is given the value at the step's mid-point: (u(t) + u(t+h))/2 where u(t+h) is
  known, u(t) + (u(t) − u(t−h))/2 where it is not. This raises the coupling error from first to
  second order in h for FMUs that integrate with held inputs.
- **Fixed-point iteration** (``iterations=N``): every FMU's state is saved at t; the step is
  repeated up to N times from the saved state with the inputs of the previous pass at t+h, until
  the coupling values change by less than ``tolerance`` (relative). Needs canGetAndSetFMUstate.

Values are exchanged through numpy views of ctypes buffers prepared once (``orchestrator.fmu``):
one FMI get and one set per FMU and type per step. Every FMI type is exchanged, recorded and
settable: Real, Integer, Boolean, String, and Enumeration (as its Integer value).
The plain Gauss–Seidel step of FMI 2.0 FMUs, and its recorded rows, run in C
(``orchestrator.compiled_step``): the same calls on the same arrays, ``_python_fast_step``
their reference.

**Time.** The run steps from start to stop by whole steps; when stop is not a whole number of
steps from start, a last shorter step lands on stop exactly (as fmpy's ``simulate_fmu`` does),
which every FMU must allow (canHandleVariableCommunicationStepSize), else the run is refused
before it starts. An FMU that ends the simulation (fmi2Discard with fmi2Terminated) ends the
run cleanly (status "terminated"); docs/master.md has what happens with every FMI status.
"""

from __future__ import annotations

import math
import re
import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.checks import check_with_fmus
from orchestrator.compiled_step import CompiledStep, Sampler, clock_id, compiled_step
from orchestrator.errors import VbiError
from orchestrator.fmu import (
    DTYPES,
    AnyBatch,
    FmuDescription,
    FmuInstance,
    FmuTerminated,
    StepDiscarded,
    TextBatch,
    new_batch,
)
from orchestrator.inprocess import InProcessInstance, in_process_capable
from orchestrator.ssp import System, check_system

ALGORITHMS = ("gauss-seidel", "jacobi")
EXTRAPOLATIONS = ("none", "linear")
ENGINES = ("fmi", "in-process")
#: rows of a recording block: samples are copied into one array and handed on per block
BLOCK_ROWS = 1024
#: a stop time within this fraction of a step of a whole number of steps is that number
STEP_TOLERANCE = 1e-6


@dataclass
class MasterOptions:
    """How to step a system. Times in s."""

    step: float = 1e-3
    start: float = 0.0
    stop: float = 1.0
    algorithm: str = "gauss-seidel"
    extrapolation: str = "none"
    iterations: int = 0
    tolerance: float = 1e-9
    order: list[str] | None = None
    engine: str = "fmi"

    def check(self, where: str = "options") -> None:
        """Raise VbiError for a step, interval or algorithm that cannot run."""
        if not (math.isfinite(self.step) and self.step > 0):
            raise VbiError(f"{where}: step = {self.step!r} s must be > 0")
        if not (math.isfinite(self.start) and math.isfinite(self.stop)):
            raise VbiError(f"{where}: start/stop must be finite (got {self.start}, {self.stop})")
        if self.stop <= self.start:
            raise VbiError(
                f"{where}: stop = {self.stop!r} s must be greater than start = {self.start!r} s"
            )
        if self.algorithm not in ALGORITHMS:
            raise VbiError(f"{where}: algorithm {self.algorithm!r} is not one of {ALGORITHMS}")
        if self.extrapolation not in EXTRAPOLATIONS:
            raise VbiError(
                f"{where}: extrapolation {self.extrapolation!r} is not one of {EXTRAPOLATIONS}"
            )
        if self.iterations < 0:
            raise VbiError(f"{where}: iterations = {self.iterations} must be >= 0")
        if self.engine not in ENGINES:
            raise VbiError(f"{where}: engine {self.engine!r} is not one of {ENGINES}")

    def schedule(self) -> tuple[int, float]:
        """(whole steps from start to stop, length of a last shorter step or 0.0).

        ``--stop 0.0015 --step 0.001`` is one whole step and a last one of 0.0005 s; a stop
        within ``STEP_TOLERANCE`` of a step of a whole number of steps is that number.
        """
        ratio = (self.stop - self.start) / self.step
        whole = round(ratio)
        if abs(ratio - whole) <= STEP_TOLERANCE:
            return int(whole), 0.0
        whole = math.floor(ratio)
        return int(whole), self.stop - (self.start + whole * self.step)


class _Node:
    """One instance in the schedule: its batches and where its inputs come from.

    ``outputs[type]`` is the instance's coupling outputs, a slice of the master's shared array
    of that type (``CoSimulation.shared``); ``inputs[type]`` its connected inputs, gathered
    from the shared array at positions ``gather[type]``, then scaled by ``factor`` and
    shifted by ``offset`` (Real only; None when every connection is the identity).
    ``fresh[type]`` marks the inputs whose source comes earlier in the order. ``get[type]``
    and ``put[type]`` are the instance's methods that read its outputs and write its inputs of
    that type (``instance.reader``/``writer``: one for numbers, one for strings).
    """

    def __init__(self, name: str, instance: Any) -> None:
        self.name = name
        self.instance = instance
        self.outputs: dict[str, AnyBatch] = {}
        self.out_names: dict[str, list[str]] = {}
        self.inputs: dict[str, AnyBatch] = {}
        self.get: dict[str, Callable[..., Any]] = {}
        self.put: dict[str, Callable[..., Any]] = {}
        self.gather: dict[str, np.ndarray] = {}
        self.fresh: dict[str, np.ndarray] = {}
        self.factor: np.ndarray | None = None
        self.offset: np.ndarray | None = None
        self.feedthrough = False
        self.sources: set[str] = set()


def parse_assignment(text: str) -> tuple[str, str, str]:
    """``instance.variable=value`` -> (instance, variable, value); VbiError if malformed."""
    if "=" not in text:
        raise VbiError(f"--set {text!r}: expected instance.variable=value")
    target, value = text.split("=", 1)
    if "." not in target:
        raise VbiError(f"--set {text!r}: expected instance.variable=value")
    instance, variable = target.split(".", 1)
    return instance.strip(), variable.strip(), value.strip()


class CoSimulation:
    """Instantiate a system's FMUs, connect them, and step them with ``MasterOptions``.

    Parameters
    ----------
    system : orchestrator.ssp.System
        Components with resolved FMU paths, connections and parameter bindings.
    options : MasterOptions
        Step, interval, algorithm.
    overrides : dict
        {(instance, variable): value} set after the system's own parameter bindings.
    """

    def __init__(
        self,
        system: System,
        options: MasterOptions,
        overrides: dict[tuple[str, str], Any] | None = None,
    ) -> None:
        options.check(str(system.source or system.name))
        self.system = system
        self.options = options
        self.where = str(system.source or system.name)
        self.time = options.start
        self.descriptions = self._load_descriptions()
        check_system(system)
        check_with_fmus(system, self.descriptions, overrides, loops_iterated=options.iterations > 0)
        self._check_connections()
        self.overrides = dict(overrides or {})
        self._check_overrides()
        self._check_last_step()
        self.h = options.step  # the step being taken: options.step but for a last shorter one
        self.order = self.step_order()
        self.nodes: dict[str, _Node] = {}
        self.shared: dict[str, np.ndarray] = {}  # every coupling output, one array per type
        self._seconds: dict[str, float] = {n: 0.0 for n in self.order}  # see ``seconds``
        self.parameters_used: dict[str, Any] = {}
        self._instantiated = False
        self._history = False
        self._fast = False
        self._compiled: CompiledStep | None = None  # the fast step in C (``instantiate``)
        self.compiled_reason = "not instantiated"  # why the step is not compiled ('': it is)
        self.steps_done = 0
        self.unconverged = 0  # iterated steps that ran out of iterations before the tolerance
        #: how the run ended: "ok", "terminated" (an FMU ended it), or "failed"
        self.status = "not run"
        self.terminated: dict[str, Any] | None = None  # who ended the run, and when

    # ------------------------------------------------------------------ checks
    def _load_descriptions(self) -> dict[str, FmuDescription]:
        cache: dict[Path, FmuDescription] = {}
        result = {}
        for name, comp in self.system.components.items():
            if comp.source_path is None:
                raise VbiError(f"{self.where}: component '{name}': FMU {comp.source!r} not found")
            path = Path(comp.source_path)
            if path not in cache:
                try:
                    cache[path] = FmuDescription(path)
                except VbiError as exc:
                    raise VbiError(f"{self.where}: component '{name}': {exc}") from exc
            result[name] = cache[path]
        return result

    def _check_connections(self) -> None:
        """Every connection: known variables, output -> input, same type, same unit."""
        fed: dict[tuple[str, str], str] = {}
        for c in self.system.connections:
            src = self.descriptions[c.start_element].variable(
                c.start_connector, f"{self.where}: connection from {c.start_element}"
            )
            dst = self.descriptions[c.end_element].variable(
                c.end_connector, f"{self.where}: connection to {c.end_element}"
            )
            label = f"{c.start_element}.{c.start_connector} -> {c.end_element}.{c.end_connector}"
            if src.causality not in ("output", "calculatedParameter", "parameter"):
                raise VbiError(
                    f"{self.where}: connection {label}: source is a {src.causality}, not an output"
                )
            if dst.causality != "input":
                raise VbiError(
                    f"{self.where}: connection {label}: destination is a {dst.causality}, "
                    "not an input"
                )
            if src.type != dst.type:
                raise VbiError(
                    f"{self.where}: connection {label}: type {src.type} -> {dst.type} mismatch"
                )
            if src.type != "Real" and (c.factor != 1.0 or c.offset != 0.0):
                raise VbiError(
                    f"{self.where}: connection {label}: a linear transformation (factor "
                    f"{c.factor:g}, offset {c.offset:g}) applies to Real connections only, "
                    f"not {src.type}"
                )
            if src.unit and dst.unit and src.unit != dst.unit and c.factor == 1.0:
                raise VbiError(
                    f"{self.where}: connection {label}: unit {src.unit} -> {dst.unit} mismatch"
                )
            key = (c.end_element, c.end_connector)
            if key in fed:
                raise VbiError(f"{self.where}: input {key[0]}.{key[1]} is fed twice ({fed[key]})")
            fed[key] = label
        for name, desc in self.descriptions.items():
            bound = self.system.components[name].parameters
            for var in desc.variables.values():
                if var.causality == "input" and (name, var.name) not in fed:
                    if var.start is None and var.name not in bound:
                        raise VbiError(
                            f"{self.where}: input {name}.{var.name} is not connected and has "
                            "no start value"
                        )

    def _check_last_step(self) -> None:
        """A last shorter step (stop not a whole number of steps) needs every FMU to allow it."""
        whole, last = self.options.schedule()
        if not last:
            return
        fixed = [n for n, d in self.descriptions.items() if not d.variable_step]
        if fixed:
            o = self.options
            name = fixed[0]
            raise VbiError(
                f"{self.where}: stop time {o.stop:g} s is not a whole number of steps of "
                f"{o.step:g} s from {o.start:g} s ({last:.6g} s more than {whole}), and component "
                f"'{name}' "
                f"({self.descriptions[name].path.name}) cannot take a shorter last step "
                "(canHandleVariableCommunicationStepSize is false): stop at "
                f"{o.start + whole * o.step:g} or {o.start + (whole + 1) * o.step:g} s"
            )

    def _check_overrides(self) -> None:
        for (inst, var), value in self.overrides.items():
            if inst not in self.descriptions:
                raise VbiError(
                    f"--set {inst}.{var}={value}: no component '{inst}' in {self.where} "
                    f"(components: {', '.join(self.descriptions)})"
                )
            v = self.descriptions[inst].variable(var, f"--set {inst}.{var}")
            if v.causality not in ("parameter", "input"):
                raise VbiError(f"--set {inst}.{var}: {var} is a {v.causality}, not settable")
            if v.type in ("Real", "Integer"):
                try:
                    float(v.enumeration_value(value))
                except (TypeError, ValueError):
                    raise VbiError(
                        f"--set {inst}.{var}={value}: {value!r} is not a number ({v.type})"
                    ) from None

    # ------------------------------------------------------------------ order
    def step_order(self) -> list[str]:
        """Components in Gauss–Seidel order: sources first, feed-through after its sources.

        Strongly connected groups (feedback loops) are ordered topologically; inside a loop
        the edges into direct feed-through inputs are kept and the rest follow document
        order.
        """
        names = list(self.system.components)
        if self.options.order:
            unknown = [n for n in self.options.order if n not in names]
            missing = [n for n in names if n not in self.options.order]
            if unknown or missing:
                raise VbiError(
                    f"order: unknown {unknown} / missing {missing} components of {self.where}"
                )
            return list(self.options.order)
        edges = {(c.start_element, c.end_element) for c in self.system.connections}
        edges = {(a, b) for a, b in edges if a != b}
        sccs = _strongly_connected(names, edges)
        comp_of = {n: i for i, scc in enumerate(sccs) for n in scc}
        dag = {(comp_of[a], comp_of[b]) for a, b in edges if comp_of[a] != comp_of[b]}
        scc_order = _topological(
            list(range(len(sccs))), dag, key=lambda i: min(names.index(n) for n in sccs[i])
        )
        through = {name for name in names if self._feeds_through(name)}
        hard = {
            (c.start_element, c.end_element)
            for c in self.system.connections
            if c.end_element in through
        }
        order: list[str] = []
        for i in scc_order:
            members = sorted(sccs[i], key=names.index)
            inner = {(a, b) for a, b in hard if a in members and b in members}
            order.extend(_topological(members, inner, key=names.index, allow_cycles=True))
        return order

    def _feeds_through(self, name: str) -> bool:
        """Whether an output of ``name`` that this system uses depends directly on inputs."""
        used = {c.start_connector for c in self.system.connections if c.start_element == name}
        return bool(used & self.descriptions[name].feedthrough_outputs)

    # ------------------------------------------------------------------ set-up
    def _new_instance(self, name: str) -> Any:
        """An instance of component ``name``; an FMU that cannot be unpacked or instantiated
        is one line naming the system and the component."""
        description = self.descriptions[name]
        try:
            if self.options.engine == "in-process" and in_process_capable(description):
                return InProcessInstance(name, description)
            return FmuInstance(name, description)
        except VbiError as exc:
            if str(exc).startswith(f"instance '{name}'"):
                raise
            raise VbiError(f"{self.where}: component '{name}': {exc}") from exc

    def instantiate(self, recorded: list[tuple[str, str]] | None = None) -> None:
        """Instantiate every FMU, apply parameters, initialise, and wire the batches."""
        try:
            for name in self.order:
                self.nodes[name] = _Node(name, self._new_instance(name))
            self._instantiated = True
            for name in self.order:
                node = self.nodes[name]
                comp = self.system.components[name]
                values = dict(comp.parameters)
                values.update({v: val for (i, v), val in self.overrides.items() if i == name})
                for var, value in values.items():
                    node.instance.set_start_value(var, value, f"{self.where}: {name}")
                    self.parameters_used[f"{name}.{var}"] = value
            for name in self.order:
                self.nodes[name].instance.setup(self.options.start, self.options.stop)
            for name in self.order:
                self.nodes[name].instance.exit_initialization()
            self._wire()
            self._compile()
            self._initial_exchange()
            if self._fast:  # after the exchange: it takes over what the Python calls sent
                clock = clock_id(wallclock.perf_counter)
                made = compiled_step(self._program, clock, self.shared["Real"])
                self._compiled, self.compiled_reason = made
        except BaseException:
            self.close()
            raise

    def _wire(self) -> None:
        """Shared output arrays per type, each node's input batches and their gathers."""
        needed: dict[str, list[str]] = {n: [] for n in self.order}
        for c in self.system.connections:
            if c.start_connector not in needed[c.start_element]:
                needed[c.start_element].append(c.start_connector)
        # every coupling output of every node is a slice of one array per type
        per_type: dict[str, list[tuple[str, list[int], list[str]]]] = {}
        for name in self.order:
            desc = self.descriptions[name]
            by_type: dict[str, list[str]] = {}
            for var in sorted(needed[name], key=lambda v: desc.variables[v].value_reference):
                by_type.setdefault(desc.variables[var].type, []).append(var)
            for vtype, names in by_type.items():
                vrs = [desc.variables[v].value_reference for v in names]
                per_type.setdefault(vtype, []).append((name, vrs, names))
        position: dict[tuple[str, str], tuple[str, int]] = {}  # (node, output) -> (type, index)
        for vtype, entries in per_type.items():
            total = sum(len(vrs) for _, vrs, _ in entries)
            shared = np.zeros(total, dtype=DTYPES[vtype])
            if vtype == "String":
                shared[:] = ""
            self.shared[vtype] = shared
            at = 0
            for name, vrs, names in entries:
                node = self.nodes[name]
                node.outputs[vtype] = new_batch(vtype, vrs, shared[at : at + len(vrs)])
                node.get[vtype] = node.instance.reader(node.outputs[vtype])
                node.out_names[vtype] = names
                for k, var in enumerate(names):
                    position[(name, var)] = (vtype, at + k)
                at += len(vrs)
        index = {n: i for i, n in enumerate(self.order)}
        for name in self.order:
            node = self.nodes[name]
            desc = self.descriptions[name]
            node.feedthrough = self._feeds_through(name)
            inputs = sorted(
                (c for c in self.system.connections if c.end_element == name),
                key=lambda c: desc.variables[c.end_connector].value_reference,
            )
            node.sources = {c.start_element for c in inputs}
            for vtype in DTYPES:
                conns = [c for c in inputs if desc.variables[c.end_connector].type == vtype]
                if not conns:
                    continue
                vrs = [desc.variables[c.end_connector].value_reference for c in conns]
                node.inputs[vtype] = new_batch(vtype, vrs)
                node.put[vtype] = node.instance.writer(node.inputs[vtype])
                node.gather[vtype] = np.array(
                    [position[(c.start_element, c.start_connector)][1] for c in conns]
                )
                node.fresh[vtype] = np.array([index[c.start_element] < index[name] for c in conns])
                if vtype == "Real" and any(c.factor != 1.0 or c.offset != 0.0 for c in conns):
                    node.factor = np.array([c.factor for c in conns], dtype=float)
                    node.offset = np.array([c.offset for c in conns], dtype=float)
        self.shared.setdefault("Real", np.zeros(0))
        self._real_sum = self.shared["Real"].sum  # bound once: called every step
        self._history = self.options.extrapolation == "linear"
        if self._history:
            self._shared_t = {t: a.copy() for t, a in self.shared.items()}
            self._shared_prev = {t: a.copy() for t, a in self.shared.items()}

    def _read_outputs(self, node: _Node, at: float) -> None:
        for vtype, batch in node.outputs.items():
            node.get[vtype](batch, at)

    def _check_finite(self, at: float) -> None:
        """A non-finite coupling output stops the run, naming it (one sum finds any)."""
        if math.isfinite(self._real_sum()):
            return
        for node in self.nodes.values():
            batch = node.outputs.get("Real")
            if batch is not None and not np.all(np.isfinite(batch.values)):
                k = int(np.flatnonzero(~np.isfinite(batch.values))[0])
                raise VbiError(
                    f"instance '{node.name}': output {node.out_names['Real'][k]} = "
                    f"{batch.values[k]} is not finite at t={at:g} s"
                )

    def _initial_exchange(self) -> None:
        """Outputs at t0, then two passes of set-inputs / read-outputs to settle feed-through
        (with fixed-point iteration, up to ``iterations`` more, until the values settle)."""
        t0 = self.options.start
        for node in self.nodes.values():
            self._read_outputs(node, t0)
        self._check_finite(t0)
        for k in range(2 + self.options.iterations):
            before, texts = self._coupling_vector(), self._coupling_texts()
            for node in self.nodes.values():
                self._set_inputs(node, "latest", t0)
                self._read_outputs(node, t0)
            after = self._coupling_vector()
            if k >= 1 and texts == self._coupling_texts() and self._settled(before, after):
                break
        self._check_finite(t0)
        if self._history:
            for vtype, values in self.shared.items():
                self._shared_t[vtype][:] = values
                self._shared_prev[vtype][:] = values

    # ------------------------------------------------------------------ stepping
    def _set_inputs(self, node: _Node, at: str, time: float, all_fresh: bool = False) -> None:
        """Gather the inputs of ``node`` from its sources' outputs and set them.

        ``at`` is which value of a source is wanted: "latest" (what its outputs hold now: at
        t+h for a source already stepped in this step, else at t), "mid" (the step's
        mid-point, for the input held over the coming step) or "end" (t+h, to re-evaluate a
        feed-through FMU after its step). "mid" and "end" differ from "latest" only with
        linear extrapolation; ``all_fresh`` says every source is already at t+h (a repeated
        pass of an iterated step).
        """
        for vtype, batch in node.inputs.items():
            values = batch.values
            self.shared[vtype].take(node.gather[vtype], out=values)
            if vtype == "Real":
                if self._history and at != "latest":
                    self._extrapolate(node, at, all_fresh)
                if node.factor is not None:
                    values *= node.factor
                    values += node.offset
            node.put[vtype](batch, time=time)

    def _extrapolate(self, node: _Node, at: str, all_fresh: bool) -> None:
        """Replace the gathered Real inputs by their mid-point (or end) values."""
        idx, batch = node.gather["Real"], node.inputs["Real"]
        y_t, y_prev = self._shared_t["Real"][idx], self._shared_prev["Real"][idx]
        fresh = np.ones(len(idx), bool) if all_fresh else node.fresh["Real"]
        if self.options.algorithm == "jacobi" and not all_fresh:
            fresh = np.zeros(len(idx), bool)
        latest = batch.values
        ratio = self.h / self.options.step  # 1 but for a last shorter step
        if at == "mid":
            guess = np.where(fresh, 0.5 * (latest + y_t), y_t + 0.5 * ratio * (y_t - y_prev))
        else:
            guess = np.where(fresh, latest, y_t + ratio * (y_t - y_prev))
        batch.values[:] = guess

    def _pass(self, all_fresh: bool) -> None:
        """One sweep over all FMUs from t to t+h (inputs per algorithm), outputs read.

        After its step, a direct feed-through FMU is given its inputs at t+h and its outputs
        are read again, so that what it passes on belongs to t+h and not to the held value.
        """
        t, h = self.time, self.h
        end = t + h
        if self.options.algorithm == "gauss-seidel":
            stepped: set[str] = set()
            for node in self._sequence:
                self._set_inputs(node, "mid", t, all_fresh)
                node.instance.do_step(t, h)
                stepped.add(node.name)
                self._settle(node, stepped, all_fresh)
        else:
            for node in self._sequence:
                self._set_inputs(node, "mid", t, all_fresh)
            for node in self._sequence:
                node.instance.do_step(t, h)
                self._read_outputs(node, end)
            stepped = set(self.order)
            for node in self._sequence:
                if node.feedthrough:
                    self._settle(node, stepped, True)
        self._check_finite(end)

    def _settle(self, node: _Node, stepped: set[str], all_fresh: bool) -> None:
        """Read the outputs of ``node`` after its step (re-evaluated at t+h when it can be).

        A feed-through FMU is given its inputs at t+h only when they are all known there: every
        source already stepped, or extrapolation on. Setting a lagging input again would tell
        an FMU that holds its inputs to first order (our vehicles) that the value at t is the
        value at t+h.
        """
        end = self.time + self.h
        if node.feedthrough and node.inputs:
            if self._history or all_fresh or node.sources <= stepped:
                self._set_inputs(node, "end", end, all_fresh)
        self._read_outputs(node, end)

    def step(self) -> None:
        """Advance every FMU from ``self.time`` by one communication step."""
        self._advance()
        self.time = self.options.start + self.steps_done * self.options.step

    def step_to(self, end: float) -> None:
        """Advance every FMU from ``self.time`` to ``end`` in one step (a last shorter step:
        ``end - self.time`` need not be the options' step)."""
        self.h = end - self.time
        try:
            self._advance()
        finally:
            self.h = self.options.step
        self.time = end

    def _advance(self) -> None:
        """One communication step of length ``self.h``, by the schedule the options ask for."""
        if self._fast:
            self._fast_step()
        elif self.options.iterations == 0:
            self._pass(all_fresh=False)
        else:
            self._iterated_step()
        if self._history:
            self._shift_history()
        self.steps_done += 1

    def _shift_history(self) -> None:
        """The outputs at t become those at t - h, the new ones those at t (extrapolation)."""
        for vtype, values in self.shared.items():
            self._shared_prev[vtype][:] = self._shared_t[vtype]
            self._shared_t[vtype][:] = values

    @property
    def seconds(self) -> dict[str, float]:
        """{instance: wall time spent on it so far, s}: its inputs gathered and set, its steps,
        its outputs and recorded values read (``time.perf_counter``'s clock, or the one the
        module's ``wallclock`` is pointed at)."""
        if self._compiled is None:
            return dict(self._seconds)
        spent = self._compiled.seconds()
        return {n: self._seconds[n] + spent[k] for k, n in enumerate(self.order)}

    def _fast_step(self) -> None:
        """``_pass`` for plain Gauss–Seidel, flattened: the same calls, fewer Python frames;
        made in C (orchestrator/compiled_step.py) where every instance is an FMI 2.0 one."""
        if self._compiled is not None:
            if not self._compiled.step(self.time, self.h):
                self._check_finite(self.time + self.h)
            return
        self._python_fast_step()
        if not math.isfinite(self._real_sum()):
            self._check_finite(self.time + self.h)

    def _python_fast_step(self) -> None:
        """The fast step's calls from Python, the reference of the compiled one."""
        t, h = self.time, self.h
        end = t + h
        clock, seconds = wallclock.perf_counter, self._seconds
        put_inputs = self._put_inputs
        for node, inputs, factor, offset, settle, outputs in self._program:
            started = clock()
            put_inputs(inputs, factor, offset, t)
            node.instance.do_step(t, h)
            if settle:
                put_inputs(inputs, factor, offset, end)
            for get, batch in outputs:
                get(batch, end)
            seconds[node.name] += clock() - started

    @staticmethod
    def _put_inputs(
        inputs: list, factor: np.ndarray | None, offset: np.ndarray | None, at: float
    ) -> None:
        """Gather each input batch from the shared outputs, scale it, and set it (``_program``)."""
        for source, gather, batch, put in inputs:
            source.take(gather, out=batch.values)
            if factor is not None and batch.type == "Real":
                batch.values *= factor
                batch.values += offset
            put(batch, time=at)

    def _compile(self) -> None:
        """The plain Gauss–Seidel step as a flat program (``_fast_step``)."""
        self._sequence = [self.nodes[n] for n in self.order]
        self._fast = (
            self.options.algorithm == "gauss-seidel"
            and self.options.extrapolation == "none"
            and self.options.iterations == 0
        )
        if not self._fast:
            self.compiled_reason = "the step is not plain Gauss-Seidel"
        self._program = []
        before: set[str] = set()
        for node in self._sequence:
            before.add(node.name)
            settle = node.feedthrough and bool(node.inputs) and node.sources <= before
            inputs = [
                (self.shared[t], node.gather[t], b, node.put[t]) for t, b in node.inputs.items()
            ]
            outputs = [(node.get[t], b) for t, b in node.outputs.items()]
            self._program.append((node, inputs, node.factor, node.offset, settle, outputs))

    def _iterated_step(self) -> None:
        """Repeat the step from the saved states until the coupling values settle (at most
        ``iterations`` times more; a step that does not settle counts in ``unconverged``)."""
        for name in self.nodes:
            if not self.descriptions[name].can_get_set_state:
                raise VbiError(
                    f"instance '{name}': fixed-point iteration needs canGetAndSetFMUstate"
                )
        states = {n: node.instance.get_state() for n, node in self.nodes.items()}
        try:
            self._pass(all_fresh=False)
            for _ in range(self.options.iterations):
                before, texts = self._coupling_vector(), self._coupling_texts()
                for n, node in self.nodes.items():
                    node.instance.set_state(states[n])
                    for batch in node.inputs.values():
                        batch.forget_sent()  # the state holds the inputs of t
                self._pass(all_fresh=True)
                after = self._coupling_vector()
                if texts == self._coupling_texts() and self._settled(before, after):
                    break
            else:
                self.unconverged += 1
        finally:
            for n, node in self.nodes.items():
                node.instance.free_state(states[n])

    def _settled(self, before: np.ndarray, after: np.ndarray) -> bool:
        """Whether the coupling values changed by less than the tolerance (relative)."""
        if before.size == 0:
            return True
        return bool(np.max(np.abs(after - before) / (1.0 + np.abs(after))) < self.options.tolerance)

    def _coupling_vector(self) -> np.ndarray:
        """Every numeric coupling output, as floats (Integer and Boolean too)."""
        parts = [a.astype(float) for t, a in self.shared.items() if t != "String"]
        return np.concatenate(parts) if parts else np.zeros(0)

    def _coupling_texts(self) -> list[str]:
        """Every String coupling output."""
        return self.shared["String"].tolist() if "String" in self.shared else []

    # ------------------------------------------------------------------ run
    def run(
        self,
        record: list[str] | None = None,
        recorder: Any = None,
        output_interval: float | None = None,
        progress: Callable[[float], None] | None = None,
    ) -> dict[str, Any]:
        """Instantiate, step to stop, record, close. Returns run statistics.

        ``record`` is a list of glob patterns over ``instance.variable`` names; ``recorder``
        receives ``start(names, units, types)``, ``samples(times, values)`` (a block of rows)
        and ``close(status)``. The run takes the whole steps from start to stop and, when stop
        is not a whole number of steps away, a last shorter one that lands on it. Rows are
        recorded every ``output_interval`` (a whole number of steps; default every step) and
        at the end.

        An FMU that ends the simulation (``FmuTerminated``) ends the run cleanly with status
        "terminated": the rows stop at the last communication point every FMU reached; a
        system of that FMU alone gets a last row at the time the FMU reports it reached, as
        fmpy's ``simulate_fmu`` records it.
        """
        started = wallclock.perf_counter()
        recorded = self.match(record or [])
        every = output_steps(output_interval, self.options.step, self.where)
        whole, last = self.options.schedule()
        n_steps = whole + (last > 0)
        self.instantiate()
        status = "failed"
        block = _Block(self, recorded, recorder) if recorder is not None else None
        try:
            if block is not None:
                variables = [self.descriptions[i].variables[v] for i, v in recorded]
                recorder.start(
                    [f"{i}.{v}" for i, v in recorded],
                    [var.unit for var in variables],
                    [var.type for var in variables],
                )
                block.sample()
            try:
                step = self.step
                for k in range(1, whole + 1):
                    step()
                    if block is not None and (k % every == 0 or k == n_steps):
                        block.sample()
                    if progress is not None and (k % 200 == 0 or k == n_steps):
                        progress(self.time)
                if last:
                    self.step_to(self.options.stop)
                    if block is not None:
                        block.sample()
                    if progress is not None:
                        progress(self.time)
                status = "ok"
            except FmuTerminated as ended:
                status = "terminated"
                self._ended(ended, block)
                if progress is not None:
                    progress(self.time)
            except StepDiscarded:
                status = "discarded"
                raise
        finally:
            self.status = status
            warned = self._warnings()
            try:
                if block is not None:
                    block.flush()  # what was sampled before a failure is kept
            finally:
                self.close()  # FMUs first: pythonfmu's free after an error is fragile
                if recorder is not None:
                    recorder.close(status)
        return {
            "steps": self.steps_done,
            "wall_time_s": wallclock.perf_counter() - started,
            "status": status,
            "time_reached": self.time,
            "terminated": self.terminated,
            "unconverged_steps": self.unconverged,
            "warnings": warned,
            "seconds_per_instance": dict(self.seconds),
        }

    def _ended(self, ended: FmuTerminated, block: _Block | None) -> None:
        """An FMU ended the simulation in the step from ``self.time``: note who and when.

        The other FMUs of the system are at the start or at the end of that step (Gauss–Seidel
        order): no row holds them all at the FMU's last successful time, so the rows end at
        ``self.time``, unless the FMU is the system's only one.
        """
        self.terminated = {
            "instance": ended.instance,
            "step_from": ended.time,
            "last_successful_time": ended.last_successful_time,
            "message": ended.message,
        }
        if len(self.nodes) == 1 and ended.last_successful_time > self.time:
            self.time = ended.last_successful_time
            if block is not None:
                block.sample()

    def _warnings(self) -> dict[str, dict[str, Any]]:
        """{instance: {"count", "last"}} of the instances that logged warnings."""
        found = {}
        for name, node in self.nodes.items():
            count, last = node.instance.warnings()
            if count:
                found[name] = {"count": count, "last": last}
        return found

    def match(self, patterns: list[str]) -> list[tuple[str, str]]:
        """(instance, variable) pairs whose ``instance.variable`` matches any pattern.

        Only ``*`` (any text) and ``?`` (one character) are wildcards; brackets are literal,
        so ``bridge.span[*].w_mid`` means every span.
        """
        found: list[tuple[str, str]] = []
        for pattern in patterns:
            regex = re.compile(re.escape(pattern).replace(r"\*", ".*").replace(r"\?", ".") + r"\Z")
            hits = [
                (i, v)
                for i in self.order
                for v, var in self.descriptions[i].variables.items()
                if regex.match(f"{i}.{v}")
            ]
            if not hits:
                raise VbiError(f"--record {pattern!r}: matches no variable of {self.where}")
            found.extend(h for h in hits if h not in found)
        return found

    def value(self, instance: str, variable: str) -> Any:
        """Current value of one variable (slow path)."""
        return self.nodes[instance].instance.get_value(variable)

    def close(self) -> None:
        """Terminate and free every instance (safe to call twice)."""
        for node in self.nodes.values():
            node.instance.terminate_and_free()
        self.nodes = {}


class _Block:
    """Samples of the recorded variables, gathered into a block of rows, handed on when full.

    One batch per instance and type reads the recorded variables (one FMI call each per
    sample) into a row of ``values``; the columns of a batch are next to each other, and put
    in the order of the recorded names when the block is handed to the recorder. ``values``
    holds floats (Integer and Boolean values are exact in them), or Python objects when a
    String variable is recorded.
    """

    def __init__(self, sim: CoSimulation, recorded: list[tuple[str, str]], recorder: Any) -> None:
        self.sim = sim
        self.recorder = recorder
        self.readers: list[tuple[Any, AnyBatch, int, int]] = []  # (instance, batch, columns)
        self._reads: list[tuple[Callable[..., np.ndarray], str, AnyBatch, int, int]] = []
        columns: list[int] = []
        texts = False
        for name in sim.order:
            idx = [k for k, (i, _) in enumerate(recorded) if i == name]
            if not idx:
                continue
            names = [recorded[k][1] for k in idx]
            instance = sim.nodes[name].instance
            for _vtype, (batch, pos) in instance.batch(names).items():
                start = len(columns)
                columns.extend(idx[p] for p in pos)
                texts = texts or isinstance(batch, TextBatch)
                self.readers.append((instance, batch, start, len(columns)))
                self._reads.append((instance.reader(batch), name, batch, start, len(columns)))
        self.order = np.argsort(np.array(columns, dtype=int))  # block column of each name
        self.values = np.empty((BLOCK_ROWS, len(columns)), dtype=object if texts else float)
        self.times = np.empty(BLOCK_ROWS)
        self.rows = 0
        # the row in C where the step is compiled (numbers only)
        compiled = sim._compiled if not texts else None
        self._compiled: Sampler | None = (
            compiled.sampler(self.readers, self.values) if compiled is not None else None
        )

    def sample(self) -> None:
        row, time = self.rows, self.sim.time
        if self._compiled is not None:
            self._compiled.sample(row, time)
        else:
            values, seconds, clock = self.values[row], self.sim._seconds, wallclock.perf_counter
            for get, name, batch, start, stop in self._reads:
                started = clock()
                values[start:stop] = get(batch, time)
                seconds[name] += clock() - started
        self.times[row] = time
        self.rows = row + 1
        if self.rows == BLOCK_ROWS:
            self.flush()

    def flush(self) -> None:
        if self.rows:
            self.recorder.samples(self.times[: self.rows], self.values[: self.rows, self.order])
            self.rows = 0


def output_steps(interval: float | None, step: float, where: str = "") -> int:
    """The steps between two recorded rows for an output interval (None: every step).

    VbiError for an interval that is not a positive whole number of steps: the rows are the
    communication points, nothing is interpolated between them.
    """
    if interval is None:
        return 1
    label = f"--output-interval {interval!r}"
    if not (math.isfinite(interval) and interval > 0):
        raise VbiError(f"{label}: must be a positive time in s")
    every = round(interval / step)
    if every < 1 or abs(interval / step - every) > STEP_TOLERANCE:
        raise VbiError(
            f"{label}: must be a whole number of steps of {step:g} s"
            + (f" ({where})" if where else "")
        )
    return int(every)


def _strongly_connected(names: list[str], edges: set[tuple[str, str]]) -> list[list[str]]:
    """Tarjan's strongly connected components (iteration-free recursion is fine: few FMUs)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    result: list[list[str]] = []
    succ = {n: [b for a, b in edges if a == n] for n in names}

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in succ[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            result.append(group)

    for n in names:
        if n not in index:
            visit(n)
    return result


def _topological(nodes: list, edges: set, key: Callable, allow_cycles: bool = False) -> list:
    """Kahn's algorithm, ties broken by ``key``; with ``allow_cycles`` a cycle is cut at the
    node first by ``key``."""
    remaining = list(nodes)
    order = []
    while remaining:
        ready = [n for n in remaining if not any((m, n) in edges for m in remaining if m != n)]
        if not ready:
            if not allow_cycles:
                raise VbiError("cyclic dependency between components")
            ready = remaining
        nxt = min(ready, key=key)
        order.append(nxt)
        remaining.remove(nxt)
    return order
