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
one FMI get and one set per FMU and type per step.
"""

from __future__ import annotations

import math
import re
import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.checks import check_with_fmus
from orchestrator.errors import VbiError
from orchestrator.fmu import Batch, FmuDescription, FmuInstance
from orchestrator.ssp import System, check_system

ALGORITHMS = ("gauss-seidel", "jacobi")
EXTRAPOLATIONS = ("none", "linear")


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


@dataclass
class _Link:
    """Coupling values flowing from one source instance into one destination batch."""

    source: str
    vtype: str
    source_pos: np.ndarray  # positions in the source's coupling-output batch of that type
    dest_pos: np.ndarray  # positions in the destination's input batch of that type
    factor: np.ndarray
    offset: np.ndarray


@dataclass
class _Node:
    """One instance with its coupling batches and the history of its coupling outputs."""

    instance: FmuInstance
    out_names: dict[str, list[str]] = field(default_factory=dict)  # type -> names
    out_batch: dict[str, Batch] = field(default_factory=dict)
    in_batch: dict[str, Batch] = field(default_factory=dict)
    in_names: dict[str, list[str]] = field(default_factory=dict)
    links: list[_Link] = field(default_factory=list)
    y_t: dict[str, np.ndarray] = field(default_factory=dict)  # outputs at t
    y_prev: dict[str, np.ndarray] = field(default_factory=dict)  # outputs at t - h
    feedthrough: bool = False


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
        check_with_fmus(system, self.descriptions, overrides)
        self._check_connections()
        self.overrides = dict(overrides or {})
        self._check_overrides()
        self.order = self.step_order()
        self.nodes: dict[str, _Node] = {}
        self.parameters_used: dict[str, Any] = {}
        self._instantiated = False
        self.steps_done = 0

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
                    float(value)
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
        hard = {
            (c.start_element, c.end_element)
            for c in self.system.connections
            if self._feeds_through(c.end_element)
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
    def instantiate(self, recorded: list[tuple[str, str]] | None = None) -> None:
        """Instantiate every FMU, apply parameters, initialise, and wire the batches."""
        try:
            for name in self.order:
                self.nodes[name] = _Node(FmuInstance(name, self.descriptions[name]))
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
            self._initial_exchange()
        except BaseException:
            self.close()
            raise

    def _wire(self) -> None:
        needed: dict[str, list[str]] = {n: [] for n in self.order}
        for c in self.system.connections:
            if c.start_connector not in needed[c.start_element]:
                needed[c.start_element].append(c.start_connector)
        for name in self.order:
            node = self.nodes[name]
            desc = self.descriptions[name]
            node.feedthrough = self._feeds_through(name)
            for vtype, (batch, pos) in node.instance.batch(needed[name]).items():
                node.out_batch[vtype] = batch
                node.out_names[vtype] = [needed[name][p] for p in pos]
        for name in self.order:
            node = self.nodes[name]
            desc = self.descriptions[name]
            inputs = [c for c in self.system.connections if c.end_element == name]
            in_names = [c.end_connector for c in inputs]
            for vtype, (batch, pos) in node.instance.batch(in_names).items():
                node.in_batch[vtype] = batch
                node.in_names[vtype] = [in_names[p] for p in pos]
            # group connections by (source, type) into vectorised links
            groups: dict[tuple[str, str], list] = {}
            for c in inputs:
                vtype = desc.variables[c.end_connector].type
                groups.setdefault((c.start_element, vtype), []).append(c)
            for (src, vtype), conns in groups.items():
                src_names = self.nodes[src].out_names[vtype]
                dst_names = node.in_names[vtype]
                node.links.append(
                    _Link(
                        src,
                        vtype,
                        np.array([src_names.index(c.start_connector) for c in conns]),
                        np.array([dst_names.index(c.end_connector) for c in conns]),
                        np.array([c.factor for c in conns], dtype=float),
                        np.array([c.offset for c in conns], dtype=float),
                    )
                )

    def _read_outputs(self, name: str, at: float | None = None) -> None:
        """Read the coupling outputs of ``name`` (at time ``at``, default now); check finite."""
        node = self.nodes[name]
        at = self.time if at is None else at
        for vtype, batch in node.out_batch.items():
            values = node.instance.get(batch, at)
            if vtype == "Real" and not np.all(np.isfinite(values)):
                bad = node.out_names[vtype][int(np.flatnonzero(~np.isfinite(values))[0])]
                raise VbiError(
                    f"instance '{name}': output {bad} = {values[node.out_names[vtype].index(bad)]}"
                    f" is not finite at t={at:g} s"
                )

    def _initial_exchange(self) -> None:
        """Outputs at t0, then two passes of set-inputs / read-outputs to settle feed-through."""
        for name in self.order:
            self._read_outputs(name)
        for _ in range(2):
            for name in self.order:
                self._set_inputs(name, fresh=set(self.order), at="now")
                self._read_outputs(name)
        for name in self.order:
            node = self.nodes[name]
            for vtype, batch in node.out_batch.items():
                node.y_t[vtype] = batch.values.copy()
                node.y_prev[vtype] = batch.values.copy()

    # ------------------------------------------------------------------ stepping
    def _set_inputs(self, name: str, fresh: set[str], at: str = "mid") -> None:
        """Set the inputs of ``name`` from its sources' outputs.

        ``fresh`` names the sources already stepped to t+h. ``at`` is where in the step the
        value is wanted: "mid" for the input held over the coming step, "end" (t+h) to
        re-evaluate feed-through outputs after a step, "now" at initialisation. Extrapolation
        only changes "mid" and "end" values.
        """
        node = self.nodes[name]
        linear = self.options.extrapolation == "linear"
        for link in node.links:
            src = self.nodes[link.source]
            real = link.vtype == "Real"
            if at == "now" or link.source in fresh:
                values = src.out_batch[link.vtype].values[link.source_pos]
                if at == "mid" and linear and real and link.source in fresh:
                    values = 0.5 * (values + src.y_t[link.vtype][link.source_pos])
            else:
                values = src.y_t[link.vtype][link.source_pos]
                if linear and real:
                    slope = values - src.y_prev[link.vtype][link.source_pos]
                    values = values + (0.5 if at == "mid" else 1.0) * slope
            if real:
                values = values * link.factor + link.offset
            node.in_batch[link.vtype].values[link.dest_pos] = values
        for batch in node.in_batch.values():
            node.instance.set(batch, time=self.time)

    def _pass(self, fresh_from_start: bool) -> None:
        """One sweep over all FMUs from t to t+h (inputs per algorithm), outputs read.

        After its step, a direct feed-through FMU is given its inputs at t+h and its outputs
        are read again, so that what it passes on belongs to t+h and not to the held value.
        """
        t, h = self.time, self.options.step
        fresh: set[str] = set(self.order) if fresh_from_start else set()
        if self.options.algorithm == "gauss-seidel":
            for name in self.order:
                self._set_inputs(name, fresh)
                self.nodes[name].instance.do_step(t, h)
                fresh.add(name)
                self._settle(name, fresh)
        else:
            for name in self.order:
                self._set_inputs(name, fresh)
            for name in self.order:
                self.nodes[name].instance.do_step(t, h)
                self._read_outputs(name, t + h)
            fresh = set(self.order)
            for name in self.order:
                if self.nodes[name].feedthrough:
                    self._settle(name, fresh)

    def _settle(self, name: str, fresh: set[str]) -> None:
        """Read the outputs of ``name`` after its step (re-evaluated at t+h when it can be).

        A feed-through FMU is given its inputs at t+h only when they are all known there: every
        source already stepped, or extrapolation on. Setting a lagging input again would tell
        an FMU that holds its inputs to first order (our vehicles) that the value at t is the
        value at t+h.
        """
        node = self.nodes[name]
        if node.feedthrough and node.links:
            known = self.options.extrapolation == "linear" or all(
                link.source in fresh for link in node.links
            )
            if known:
                self._set_inputs(name, fresh, at="end")
        self._read_outputs(name, self.time + self.options.step)

    def step(self) -> None:
        """Advance every FMU from ``self.time`` by one communication step."""
        if self.options.iterations == 0:
            self._pass(fresh_from_start=False)
        else:
            self._iterated_step()
        for node in self.nodes.values():
            for vtype, batch in node.out_batch.items():
                node.y_prev[vtype][:] = node.y_t[vtype]
                node.y_t[vtype][:] = batch.values
        self.steps_done += 1
        self.time = self.options.start + self.steps_done * self.options.step

    def _iterated_step(self) -> None:
        for name in self.nodes:
            if not self.descriptions[name].can_get_set_state:
                raise VbiError(
                    f"instance '{name}': fixed-point iteration needs canGetAndSetFMUstate"
                )
        states = {n: node.instance.get_state() for n, node in self.nodes.items()}
        try:
            self._pass(fresh_from_start=False)
            for _ in range(self.options.iterations):
                before = self._coupling_vector()
                for n, node in self.nodes.items():
                    node.instance.set_state(states[n])
                self._pass(fresh_from_start=True)
                after = self._coupling_vector()
                scale = 1.0 + np.abs(after)
                if (
                    before.size == 0
                    or np.max(np.abs(after - before) / scale) < self.options.tolerance
                ):
                    break
        finally:
            for n, node in self.nodes.items():
                node.instance.free_state(states[n])

    def _coupling_vector(self) -> np.ndarray:
        parts = [b.values.astype(float) for n in self.nodes.values() for b in n.out_batch.values()]
        return np.concatenate(parts) if parts else np.zeros(0)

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
        receives ``start(names, units)``, ``sample(time, values)`` and ``close(status)``.
        """
        started = wallclock.perf_counter()
        recorded = self.match(record or [])
        self.instantiate()
        readers = self._recording_batches(recorded)
        n_steps = int(round((self.options.stop - self.options.start) / self.options.step))
        every = 1
        if output_interval:
            every = max(1, int(round(output_interval / self.options.step)))
        status = "failed"
        try:
            if recorder is not None:
                units = [self.descriptions[i].variables[v].unit for i, v in recorded]
                recorder.start([f"{i}.{v}" for i, v in recorded], units)
                recorder.sample(self.time, self._sample(readers, len(recorded)))
            for k in range(1, n_steps + 1):
                self.step()
                if recorder is not None and (k % every == 0 or k == n_steps):
                    recorder.sample(self.time, self._sample(readers, len(recorded)))
                if progress is not None and (k % 200 == 0 or k == n_steps):
                    progress(self.time)
            status = "ok"
        finally:
            self.close()  # FMUs first: pythonfmu's free after an error is fragile (docs/master.md)
            if recorder is not None:
                recorder.close(status)
        return {
            "steps": self.steps_done,
            "wall_time_s": wallclock.perf_counter() - started,
            "status": status,
        }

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
                if var.type in ("Real", "Integer", "Boolean") and regex.match(f"{i}.{v}")
            ]
            if not hits:
                raise VbiError(f"--record {pattern!r}: matches no variable of {self.where}")
            found.extend(h for h in hits if h not in found)
        return found

    def _recording_batches(self, recorded: list[tuple[str, str]]) -> list:
        readers = []
        for name in self.order:
            idx = [k for k, (i, _) in enumerate(recorded) if i == name]
            if idx:
                names = [recorded[k][1] for k in idx]
                for _vtype, (batch, pos) in self.nodes[name].instance.batch(names).items():
                    readers.append((name, batch, np.array([idx[p] for p in pos])))
        return readers

    def _sample(self, readers: list, n: int) -> np.ndarray:
        row = np.empty(n)
        for name, batch, dest in readers:
            row[dest] = self.nodes[name].instance.get(batch, self.time)
        return row

    def value(self, instance: str, variable: str) -> Any:
        """Current value of one variable (slow path)."""
        return self.nodes[instance].instance.get_value(variable)

    def close(self) -> None:
        """Terminate and free every instance (safe to call twice)."""
        for node in self.nodes.values():
            node.instance.terminate_and_free()
        self.nodes = {}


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
