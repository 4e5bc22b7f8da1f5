"""Each of our FMUs' step through our master, beside the FMI floor of the same calls.

For every FMU in a realistic system, the cost of one step through our master: its inputs
gathered and set, its doStep, its outputs read, its recording (``CoSimulation.seconds``, here
counted in CPU time of the thread: the master's clock is pointed at ``time.thread_time``, and
the clock's own cost is taken off). The floor is what the same FMI calls cost when nothing
happens behind them: a twin FMU with the same variables (same names, types, value references;
built here with pythonfmu on our VbiSlave, its Real inputs in one buffer and its Real outputs
in another, in value-reference order: the cheapest layout a VbiSlave has; the pyshim in front
of its binary, as in ours) whose step does nothing, called in a tight loop on prepared ctypes
arrays — set the same input batches, doStep, get the same output and recording batches,
through the FMU's raw C functions. The ratio is what our physics and our master add to what
FMI itself costs. Two floors: the twin's gets and sets through pythonfmu's Python lists (a
plain pythonfmu FMU; ``VBI_DIRECT_IO=0``), and moved by the pyshim in C (the direct get/set
of fmus/common/direct_io.py, as ours are): against the second, what is left is our step.
Our master makes the calls of a step from C (orchestrator/step_kernel.c), the floor from
Python: ``master`` (our master on the twins) is below the floor by the Python
calls it does not make, and ours against it is what the FMU itself adds.

The two are measured alternately in one process, ``--repeats`` times (each time ``--steps``
steps of ours, then each twin); each figure is the least of its repeats (the machine is
shared). Systems (the window measured is while the vehicles are on the deck):

- a Truck18 crossing the 5-span bridge on a class-C road at 1 ms: Traffic, Truck18, Road
  (4 points), Bridge (4 slots, read by the truck);
- a sedan (QuarterCar) crossing the same bridge and road;
- a 100 kN force crossing the 25 m beam (MovingLoad, Bridge 1 slot);
- ten trucks in convoy on the bridge: Bridge with 40 slots, read by the trucks;
- busy CA traffic (rho = 0.30) on the fleet path at 5 ms: Traffic, WheelLoads (every vehicle
  driven on the road and on the deck under it), Bridge (its slots read by the WheelLoads),
  bridge_static;
- a hundred trucks on the deck on the fleet path at 5 ms: Bridge with 400 slots, read.

After the table, what our master's code adds to each single FMI call (``master_per_call``: our
get, set and doStep against the raw function on the same arrays, on the Bridge's twin).

Prints the table and writes benchmarks/results/floor.txt (and floor.json); asserts nothing.

    .venv/bin/python benchmarks/bench_floor.py [--steps 1000] [--repeats 5] [--only truck]
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import json
import os
import re
import shutil
import sys
import tempfile
import time
import types
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from results_file import publish  # noqa: E402

import orchestrator.master as master_module  # noqa: E402
from fmus.common import direct_io  # noqa: E402
from orchestrator.build import add_c_host_shim  # noqa: E402
from orchestrator.fmu import Batch, FmuDescription, FmuInstance  # noqa: E402
from orchestrator.master import CoSimulation, MasterOptions, _Block  # noqa: E402
from orchestrator.shim import source_digest  # noqa: E402
from orchestrator.studies.cases import road_parameters  # noqa: E402
from orchestrator.studies.systems import (  # noqa: E402
    Vehicle,
    convoy_system,
    convoy_traffic_system,
    fryba_system,
    ssv,
    traffic_record_patterns,
    traffic_system,
)

OUT = REPO / "benchmarks" / "results" / "floor.txt"
TWINS = REPO / "build" / "bench-twins"
ROAD_C = {"roughness_mode": 3, "class_given": 3, "seed": 7}
_ARRAY = re.compile(r"^(.*)\[(\d+)\](.*)$")
_PY = {"Real": "float", "Integer": "int", "Boolean": "bool", "String": "str"}


# ----------------------------------------------------------------------------- the twins
def _declarations(desc: FmuDescription) -> list[str]:
    """Python lines declaring ``desc``'s variables, in value-reference order, arrays kept;
    Real inputs and Real outputs (arrays and scalars) stored in one buffer each."""
    variables = sorted(desc.variables.values(), key=lambda v: v.value_reference)
    lines, k = [], 0
    while k < len(variables):
        v = variables[k]
        real_io = v.type == "Real" and v.causality in ("input", "output")
        hit = _ARRAY.match(v.name)
        if hit and hit.group(2) == "1" and v.causality in ("input", "output"):
            prefix, suffix = hit.group(1), hit.group(3)
            n = 1
            while k + n < len(variables):
                w = variables[k + n]
                nxt = _ARRAY.match(w.name)
                if not (nxt and nxt.group(1) == prefix and nxt.group(3) == suffix
                        and int(nxt.group(2)) == n + 1 and w.causality == v.causality
                        and w.type == v.type):  # fmt: skip
                    break
                n += 1
            pattern = f"{prefix}[{{}}]{suffix}"
            storage = f", storage=store({v.causality!r}, {n})" if real_io else ""
            lines.append(
                f"self.add_array({pattern!r}, {n}, {v.causality!r}, {v.unit!r}, 'twin', "
                f"type_={_PY[v.type]}{storage})"
            )
            k += n
            continue
        start = v.start if v.start is not None else {"String": ""}.get(v.type, 0)
        if v.type == "Boolean":
            start = str(start).lower() in ("true", "1")
        if v.causality == "parameter":
            lines.append(
                f"self.add_parameter({v.name!r}, {_PY[v.type]}({start!r}), 'twin', "
                f"{v.unit!r}, type_={_PY[v.type]})"
            )
        else:
            storage = f", storage=store({v.causality!r}, 1)" if real_io else ""
            lines.append(
                f"self.add_scalar({v.name!r}, {v.causality!r}, {_PY[v.type]}({start!r}), "
                f"'twin', {v.unit!r}, type_={_PY[v.type]}{storage})"
            )
        k += 1
    return lines


def _real_sizes(desc: FmuDescription) -> dict[str, int]:
    real = [v for v in desc.variables.values() if v.type == "Real"]
    return {c: sum(1 for v in real if v.causality == c) for c in ("input", "output")}


def twin_fmu(real: Path) -> Path:
    """The twin of the FMU ``real``: its variables, a step that does nothing (cached)."""
    from pythonfmu.builder import FmuBuilder

    desc = FmuDescription(real)
    lines = _declarations(desc)
    sizes = _real_sizes(desc)
    # one module name per variable list: two FMUs whose modules share a name clash in one
    # process (the first one imported is the one every instance runs)
    digest = hashlib.sha256("\n".join(lines).encode()).hexdigest()[:8]
    name = f"Floor{desc.model_identifier}{digest}"
    body = "\n        ".join(lines)
    source = f'''"""Floor twin of {desc.model_identifier}: the same variables, an empty step."""
import numpy as np

from fmus.common.slave import VbiSlave


class {name}(VbiSlave):
    description = "floor twin"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        buffers = {{"input": np.zeros({sizes["input"]}), "output": np.zeros({sizes["output"]})}}
        used = {{"input": 0, "output": 0}}

        def store(causality, n):
            start = used[causality]
            used[causality] += n
            return buffers[causality][start : start + n]

        {body}

    def advance(self, current_time, step_size):
        pass
'''
    key = hashlib.sha256((source + (REPO / "fmus/common/slave.py").read_text()
                          + source_digest()).encode())  # fmt: skip
    target = TWINS / f"{name}-{key.hexdigest()[:10]}.fmu"
    if target.is_file():
        return target
    TWINS.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        stage = Path(tmp)
        (stage / f"{name}.py").write_text(source)
        shutil.copytree(REPO / "fmus/common", stage / "fmus/common",
                        ignore=shutil.ignore_patterns("__pycache__", "*.so"))  # fmt: skip
        FmuBuilder.build_FMU(stage / f"{name}.py", dest=stage, project_files=[stage / "fmus"])
        # the shim in front of its binary, as in ours: the same calls, and the same clean exit
        add_c_host_shim(stage / f"{name}.fmu")
        shutil.move(stage / f"{name}.fmu", target)
    twin = FmuDescription(target)
    for var in desc.variables.values():
        if twin.variables[var.name].value_reference != var.value_reference:
            target.unlink()
            raise RuntimeError(f"twin of {real.name}: {var.name} has another value reference")
    return target


class Floor:
    """A twin instance and its prepared raw calls: (set|get, batch) + one doStep per step.

    ``direct``: the twin's array variables moved by the pyshim in C (as ours are); False:
    every get and set goes to Python through pythonfmu's lists (``VBI_DIRECT_IO=0``), the
    floor of a plain pythonfmu FMU."""

    def __init__(self, real: Path, batches: list[tuple[str, Batch]], direct: bool) -> None:
        before = os.environ.get(direct_io.ENVIRONMENT)
        os.environ[direct_io.ENVIRONMENT] = "1" if direct else "0"
        try:  # read when the twin is instantiated; our logger, as in a run
            self.twin = FmuInstance("twin", FmuDescription(twin_fmu(real)))
        finally:
            if before is None:
                del os.environ[direct_io.ENVIRONMENT]
            else:
                os.environ[direct_io.ENVIRONMENT] = before
        self.twin.setup(0.0, None)
        self.twin.exit_initialization()
        raw, self.component = self.twin._raw, self.twin._component
        self.keep = []  # the batches own the arrays the calls point at
        self.calls = []
        for kind, batch in batches:
            copy = Batch(batch.type, list(batch.key))
            copy.values[:] = batch.values  # the same values as ours
            self.keep.append(copy)
            func = (raw.set if kind == "set" else raw.get)[batch.type]
            self.calls.append((func, copy.vr_address, copy.n, copy.address))
        self.do_step = raw.do_step

    def per_step(self, steps: int, h: float) -> float:
        """CPU seconds per step of the calls."""
        calls, c, do_step = self.calls, self.component, self.do_step
        t0 = time.process_time()
        for k in range(steps):
            for func, vr, n, address in calls:
                func(c, vr, n, address)
            do_step(c, k * h, h, 1)
        return (time.process_time() - t0) / steps

    def close(self) -> None:
        self.twin.terminate_and_free()


# ----------------------------------------------------------------------------- through us
class _Discard:
    """A recorder that keeps nothing (the block's copies are the master's cost)."""

    def start(self, names: list[str], units: list[str | None]) -> None:
        pass

    def samples(self, times: Any, values: Any) -> None:
        pass

    def close(self, status: str) -> None:
        pass


def clock_cost() -> float:
    """CPU seconds one ``time.thread_time`` call takes: what each clocked interval of the
    master adds to the instance it times."""
    clock = time.thread_time
    best = 1.0
    for _ in range(5):
        t0 = time.process_time()
        for _ in range(20000):
            clock()
        best = min(best, (time.process_time() - t0) / 20000)
    return best


class Ours:
    """One system through our master, at the start of its measured window."""

    def __init__(self, builder: Any, start: float, record: list[str],
                 sent: dict[tuple[str, int], int] | None = None) -> None:  # fmt: skip
        system = builder.system()
        self.twins = sent is not None
        if self.twins:  # every FMU replaced by its twin: what the master alone costs
            system = copy.deepcopy(system)
            for comp in system.components.values():
                comp.source_path = twin_fmu(Path(comp.source_path))
        self.step_size = system.step_size or 1e-3
        self.sim = CoSimulation(system, MasterOptions(step=self.step_size, stop=1e6))
        self.sim.instantiate()
        self.block = _Block(self.sim, self.sim.match(record), _Discard())
        while self.sim.time < start - 1e-9:
            self.sim.step()
        self.sources = {n: Path(system.components[n].source_path) for n in self.sim.order}
        # clocked intervals per step and instance: its step, and one per recorded batch
        self.intervals = {n: 1 + sum(1 for i, *_ in self.block.readers if i.name == n)
                          for n in self.sim.order}  # fmt: skip
        # the input batches (instance, position) the real run sets at each step: a twin's
        # outputs never change, so the master would skip every set of the twins (as it
        # skips a set of unchanged values); those of ``sent`` are made to differ
        self.forced = [batch for (name, k), batch in self.input_batches().items()
                       if sent and sent.get((name, k), 0)]  # fmt: skip

    def input_batches(self) -> dict[tuple[str, int], Batch]:
        """{(instance, position among its input batches): batch}."""
        return {(node.name, k): batch for node, inputs, *_ in self.sim._program
                for k, (_, _, batch, _) in enumerate(inputs)}  # fmt: skip

    def sets_per_step(self, steps: int = 50) -> dict[tuple[str, int], int]:
        """How many times per step the master really sets each input batch (a set of the
        same values as the last one is skipped; a feed-through FMU settled after its
        sources is set twice), counted over ``steps`` steps on the raw functions."""
        compiled = self.sim._compiled
        if compiled is not None:  # the compiled step counts its sets
            before = compiled.sets()
            for _ in range(steps):
                self.sim.step()
                self.block.sample()
            after = compiled.sets()
            return {key: round((after[key] - before[key]) / steps) for key in after}
        by_address = {batch.vr_address: key for key, batch in self.input_batches().items()}
        counts = dict.fromkeys(by_address.values(), 0)
        saved = {}
        for node in self.sim.nodes.values():
            raw = node.instance._raw
            saved[node.name] = dict(raw.set)
            for vtype, func in raw.set.items():

                def counting(c: int, vr: int, n: int, address: int, func: Any = func) -> int:
                    if vr in by_address:
                        counts[by_address[vr]] += 1
                    return func(c, vr, n, address)

                raw.set[vtype] = counting
        try:
            for _ in range(steps):
                self.sim.step()
                self.block.sample()
        finally:
            for node in self.sim.nodes.values():
                node.instance._raw.set.update(saved[node.name])
        return {key: round(n / steps) for key, n in counts.items()}

    def calls(self, sent: dict[tuple[str, int], int]) -> dict[str, list[tuple[str, Batch]]]:
        """Each instance's FMI calls of a step besides doStep: the sets the master makes
        (``sent``), its coupling outputs' gets, its recorded outputs' gets."""
        out: dict[str, list[tuple[str, Batch]]] = {}
        for node, inputs, _, _, _, outputs in self.sim._program:
            name = node.name
            calls = [("set", batch) for k, (_, _, batch, _) in enumerate(inputs)
                     for _ in range(sent.get((name, k), 0))]  # fmt: skip
            calls += [("get", batch) for _, batch in outputs]
            calls += [("get", b) for inst, b, _, _ in self.block.readers if inst.name == name]
            out[name] = calls
        return out

    def per_step(self, steps: int, clock: float) -> tuple[dict[str, float], float]:
        """({instance: CPU s per step}, master's own CPU s per step) over ``steps`` steps;
        ``clock``: the cost of one reading of the Python step's clock."""
        sim, block = self.sim, self.block
        if sim._compiled is not None:  # its C clock: one reading per interval, chained
            clock = sim._compiled.clock_cost()
        forced = self.forced
        seconds0 = dict(sim.seconds)
        t0 = time.process_time()
        for _ in range(steps):
            for batch in forced:  # what the batch sent last differs from what it holds
                batch.forget_sent()
            sim.step()
            block.sample()
        total = (time.process_time() - t0) / steps
        nodes = {n: (sim.seconds[n] - seconds0[n]) / steps - clock * self.intervals[n]
                 for n in sim.order}  # fmt: skip
        readings = 2 * sum(self.intervals.values())  # the Python step: a start and an end
        if sim._compiled is not None:  # one per interval, and one to start a step and a row
            readings = sum(self.intervals.values()) + 2
        return nodes, total - sum(nodes.values()) - clock * readings

    def close(self) -> None:
        self.sim.close()


def systems() -> list[tuple[str, Any, float, list[str]]]:
    """(label, system builder, start of the measured window in s, recorded patterns)."""
    truck = Vehicle("truck18", ssv("truck18"), speed=25.0, x0=-100.0)
    sedan = Vehicle("quarter_car", ssv("sedan"), speed=25.0, x0=-100.0)
    # on the deck from (0 + 100)/25 = 4 s
    crossing = dict(stop=20.0, road_parameters=ROAD_C, bridge_parameters=ssv("bridge_5span"))
    convoy = [Vehicle("truck18", {**ssv("truck18"), "seed": k + 1}, lane=1 + k % 2,
                      speed=20.0, x0=-20.0 - 30.0 * k) for k in range(10)]  # fmt: skip
    busy_road = {**road_parameters(11), "year": 10.0, "alpha": 1.0}
    busy = traffic_system("busy_fleet", rho=0.30, seed=3, path="fleet", road=busy_road,
                          stop=40.0, step=5e-3)  # fmt: skip
    # a hundred trucks at 3 m/s, both lanes, their 400 wheels on the deck for the window
    hundred = [(1, 1 + k % 2, 3.0, 20.0 + 6.0 * (k // 2)) for k in range(100)]
    crowd = convoy_traffic_system("hundred_trucks", hundred, path="fleet", road=ROAD_C,
                                  stop=40.0, step=5e-3)  # fmt: skip
    wheels = ["vehicle1.wheel[*].Fz"]
    return [
        ("truck crossing, 1 ms (Truck18, Road 4 points, Bridge 4 slots)",
         convoy_system("truck_crossing", [truck], **crossing), 4.5,
         ["bridge.span[*].w_mid", *wheels]),
        ("sedan crossing, 1 ms (QuarterCar, Road 1 point, Bridge 1 slot)",
         convoy_system("sedan_crossing", [sedan], **crossing), 4.5,
         ["bridge.span[*].w_mid", *wheels]),
        ("moving force on the 25 m beam, 0.1 ms (MovingLoad, Bridge 1 slot)",
         fryba_system(0.5), 0.05, ["bridge.span[*].w_mid"]),
        ("ten trucks in convoy, 1 ms (Bridge 40 slots, read)",
         convoy_system("convoy10", convoy, stop=40.0, bridge_parameters=ssv("bridge_5span")),
         15.0, ["bridge.span[*].w_mid"]),
        ("busy traffic rho = 0.30, fleet path, 5 ms (WheelLoads, Bridge 56 slots)",
         busy, 1.0, traffic_record_patterns()),
        ("a hundred trucks, fleet path, 5 ms (WheelLoads 100 trucks, Bridge 400 slots)",
         crowd, 0.1, traffic_record_patterns()),
    ]  # fmt: skip


def measure(label: str, builder: Any, start: float, record: list[str], args: Any,
            clock: float) -> tuple[list[tuple[str, float, float, float]], float]:  # fmt: skip
    """[(instance, ours, master on its twin, floor with lists, floor direct)] and the master's
    own cost beside the instances, s per step, each the least of the repeats."""
    ours = Ours(builder, start, record)
    sent = ours.sets_per_step()
    empty = Ours(builder, start, record, sent=sent)
    calls = ours.calls(sent)
    floors = {n: Floor(ours.sources[n], calls[n], direct=False) for n in ours.sim.order}
    directs = {n: Floor(ours.sources[n], calls[n], direct=True) for n in ours.sim.order}
    keys = ("ours", "master", "floor", "direct")
    best = {key: {n: float("inf") for n in floors} for key in keys}
    best_master = float("inf")
    try:
        for _ in range(args.repeats):
            nodes, master = ours.per_step(args.steps, clock)
            best_master = min(best_master, master)
            twins, _ = empty.per_step(args.steps, clock)
            for name, floor in floors.items():
                best["ours"][name] = min(best["ours"][name], nodes[name])
                best["master"][name] = min(best["master"][name], twins[name])
                best["floor"][name] = min(
                    best["floor"][name], floor.per_step(args.floor_steps, ours.step_size)
                )
                best["direct"][name] = min(
                    best["direct"][name], directs[name].per_step(args.floor_steps, ours.step_size)
                )
    finally:
        for floor in [*floors.values(), *directs.values()]:
            floor.close()
        ours.close()
        empty.close()
    rows = [(n, *(best[key][n] for key in keys)) for n in floors]
    return rows, best_master


def master_per_call(repeats: int, number: int = 5000) -> list[tuple[str, float, float]]:
    """What our master's code adds to each FMI call, on one twin (the Bridge's, 4 slots:
    16 inputs, 16 slot outputs): [(call, raw s, through FmuInstance s)], least of repeats.

    ``FmuInstance.get``/``set``/``do_step`` against the same raw function on the same
    arrays; the set of changed values (the memcmp finds a difference, the values are copied
    and sent) and of unchanged ones (skipped); and the master's per-instance work in its step
    besides the calls (gathering an input batch from the shared array, the clock)."""
    from orchestrator.build import build_fmu
    from orchestrator.studies.catalogue import BRIDGE

    real = build_fmu(REPO / BRIDGE, REPO / "build" / "bench-floor", {"n_slots": 4}).path
    desc = FmuDescription(real)
    twin = FmuInstance("twin", FmuDescription(twin_fmu(real)))
    twin.setup(0.0, None)
    twin.exit_initialization()
    names_in = [f"slot[{k}].{f}" for f in ("x", "y", "Fz", "Fy") for k in range(1, 5)]
    names_out = [f"slot[{k}].{f}" for f in ("w", "dwdt", "dwdx", "v") for k in range(1, 5)]
    vr = [desc.variables[n].value_reference for n in names_in]
    b_in = Batch("Real", vr)
    b_out = Batch("Real", [desc.variables[n].value_reference for n in names_out])
    raw, c = twin._raw, twin._component
    set_raw, get_raw, step_raw = raw.set["Real"], raw.get["Real"], raw.do_step
    shared, gather = np.zeros(64), np.arange(16)
    values = b_in.values

    def changed() -> None:
        values[0] += 1.0
        twin.set(b_in, time=0.0)

    def skipped() -> None:
        twin.set(b_in, time=0.0)

    def per_instance() -> None:  # _fast_step's work around one instance's calls
        started = time.perf_counter()
        shared.take(gather, out=values)
        float(time.perf_counter() - started)

    cases = [
        ("get 16 Real", lambda: get_raw(c, b_out.vr_address, 16, b_out.address),
         lambda: twin.get(b_out, 0.0)),
        ("set 16 Real, changed", lambda: set_raw(c, b_in.vr_address, 16, b_in.address), changed),
        ("set 16 Real, unchanged (skipped)", lambda: None, skipped),
        ("doStep", lambda: step_raw(c, 0.0, 1e-3, 1), lambda: twin.do_step(0.0, 1e-3)),
        ("per instance and step: gather + clock", lambda: None, per_instance),
    ]  # fmt: skip
    rows = []
    for label, bare, ours in cases:
        best = [float("inf"), float("inf")]
        for _ in range(repeats):
            for k, func in enumerate((bare, ours)):
                t0 = time.process_time()
                for _ in range(number):
                    func()
                best[k] = min(best[k], (time.process_time() - t0) / number)
        rows.append((label, best[0], best[1]))
    twin.terminate_and_free()
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000, help="steps of ours per repeat")
    parser.add_argument("--floor-steps", type=int, default=2000, help="steps of a twin")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--only", default="", help="systems whose label contains this")
    args = parser.parse_args()
    # the master's per-instance clock counts this thread's CPU time, not wall time
    master_module.wallclock = types.SimpleNamespace(perf_counter=time.thread_time)
    clock = clock_cost()
    lines = [
        "FMU steps through our master beside the FMI floor: CPU time per communication step "
        f"(us), least of {args.repeats} alternating repeats; ratio = ours / floor",
        "floor lists = the twin's gets and sets through pythonfmu's Python lists (a plain "
        "pythonfmu FMU: VBI_DIRECT_IO=0); floor direct = moved by the pyshim in C, as ours are",
        "master = our master driving the twins (an empty step behind the same calls, direct): "
        "what the master's per-call code adds to the floor; its ratio = master / floor direct",
        f"command: .venv/bin/python benchmarks/bench_floor.py --steps {args.steps} "
        f"--floor-steps {args.floor_steps} --repeats {args.repeats}"
        + (f" --only {args.only!r}" if args.only else ""),
        "",
        f"{'':<78} {'':<14} {'':>8} {'floor':>8} {'':>6} {'floor':>8}",
        f"{'system':<78} {'instance':<14} {'ours':>8} {'lists':>8} {'ratio':>6} {'direct':>8} "
        f"{'ratio':>6} {'master':>8} {'ratio':>6}",
    ]
    results = []
    for label, builder, start, record in systems():
        if args.only and args.only not in label:
            continue
        rows, master = measure(label, builder, start, record, args, clock)
        for k, (name, ours, twin, floor, direct) in enumerate(rows):
            results.append({"system": label, "instance": name, "ours_s": ours,
                            "master_on_twin_s": twin, "floor_s": floor,
                            "floor_direct_s": direct})  # fmt: skip
            lines.append(
                f"{label if k == 0 else '':<78} {name:<14} {ours * 1e6:8.1f} {floor * 1e6:8.1f} "
                f"{ours / floor:6.2f} {direct * 1e6:8.1f} {ours / direct:6.2f} "
                f"{twin * 1e6:8.1f} {twin / direct:6.2f}"
            )
        lines.append(f"{'':<78} {'(master)':<14} {master * 1e6:8.1f}")
        print("\n".join(lines[-len(rows) - 1 :]), flush=True)
    lines.append("")
    for floor, what in (("floor_s", "lists"), ("floor_direct_s", "direct")):
        worst = max(results, key=lambda r: r["ours_s"] / r[floor])
        lines += [f"largest ratio to the floor {what}: {worst['ours_s'] / worst[floor]:.2f} "
                  f"({worst['instance']} in {worst['system']})"]  # fmt: skip
    lines += ["", "what the master's Python step adds to each call (FmuInstance's get, set and "
              "doStep; the step where the compiled one cannot run), on the Bridge twin (4 "
              "slots): CPU us per call", "",
              f"{'call':<42} {'raw':>8} {'master':>8} {'added':>8}"]  # fmt: skip
    for label, bare, ours in master_per_call(args.repeats):
        lines.append(f"{label:<42} {bare * 1e6:8.2f} {ours * 1e6:8.2f} {(ours - bare) * 1e6:8.2f}")
    print()
    publish(lines, OUT if not args.only else OUT.with_name("floor_only.txt"))
    if not args.only:
        OUT.with_suffix(".json").write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
