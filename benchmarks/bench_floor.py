"""Each of our FMUs' step through our master, beside the FMI floor of the same calls.

For every FMU in a realistic system, the master's own clock (``CoSimulation.seconds``: per
instance, its inputs gathered and set, its doStep, its outputs read, its recording) gives the
cost of one step through our master. The floor is what the same FMI calls cost when nothing
happens behind them: a twin FMU with the same variables (same names, types, value references,
arrays; built here with pythonfmu and our VbiSlave) whose step does nothing, called in a tight
loop on prepared ctypes arrays — set the same input batches, doStep, get the same output and
recording batches, through the FMU's raw C functions. The ratio is what our physics and our
master add to what FMI itself costs.

Systems (the window measured is while the vehicles are on the deck):
- a Truck18 crossing the 5-span bridge on a class-C road: Traffic, Truck18, Road (4 points),
  Bridge (4 slots, slot outputs read by the truck);
- a sedan (QuarterCar) crossing the same bridge and road;
- a 100 kN moving force crossing the 25 m beam (MovingLoad, Bridge 1 slot);
- ten trucks in convoy on the bridge: Bridge with 40 active slots, read by the trucks;
- busy EDWL traffic (rho = 0.30): WheelLoads, Bridge with its hundreds of slots (span outputs
  only: the loads do not feel the deck), Traffic.

Prints the table and writes benchmarks/results/floor.txt; asserts nothing.

    .venv/bin/python benchmarks/bench_floor.py [--steps 2000] [--floor-steps 5000]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from results_file import publish  # noqa: E402

from orchestrator.fmu import Batch, FmuDescription, FmuInstance  # noqa: E402
from orchestrator.master import CoSimulation, MasterOptions  # noqa: E402
from orchestrator.studies.systems import Vehicle, convoy_system, fryba_system, ssv  # noqa: E402

OUT = REPO / "benchmarks" / "results" / "floor.txt"
TWINS = REPO / "build" / "bench-twins"
ROAD_C = {"roughness_mode": 3, "class_given": 3, "seed": 7}
_ARRAY = re.compile(r"^(.*)\[(\d+)\](.*)$")


# ----------------------------------------------------------------------------- the twins
def _declarations(desc: FmuDescription) -> list[str]:
    """Python lines declaring ``desc``'s variables, in value-reference order, arrays kept."""
    variables = sorted(desc.variables.values(), key=lambda v: v.value_reference)
    lines, k = [], 0
    py = {"Real": "float", "Integer": "int", "Boolean": "bool", "String": "str"}
    while k < len(variables):
        v = variables[k]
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
            lines.append(
                f"self.add_array({pattern!r}, {n}, {v.causality!r}, {v.unit!r}, 'twin', "
                f"type_={py[v.type]})"
            )
            k += n
            continue
        start = v.start if v.start is not None else {"String": ""}.get(v.type, 0)
        if v.type == "Boolean":
            start = str(start).lower() in ("true", "1")
        if v.causality == "parameter":
            lines.append(
                f"self.add_parameter({v.name!r}, {py[v.type]}({start!r}), 'twin', "
                f"{v.unit!r}, type_={py[v.type]})"
            )
        else:
            lines.append(
                f"self.add_scalar({v.name!r}, {v.causality!r}, {py[v.type]}({start!r}), "
                f"'twin', {v.unit!r}, type_={py[v.type]})"
            )
        k += 1
    return lines


def twin_fmu(real: Path) -> Path:
    """The twin of the FMU ``real``: its variables, a step that does nothing (cached)."""
    from pythonfmu.builder import FmuBuilder

    desc = FmuDescription(real)
    lines = _declarations(desc)
    # one module name per variable list: two FMUs whose modules share a name clash in one
    # process (the first one imported is the one every instance runs)
    digest = hashlib.sha256("\n".join(lines).encode()).hexdigest()[:8]
    name = f"Floor{desc.model_identifier}{digest}"
    body = "\n        ".join(lines)
    source = f'''"""Floor twin of {desc.model_identifier}: the same variables, an empty step."""
from fmus.common.slave import VbiSlave


class {name}(VbiSlave):
    description = "floor twin"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        {body}

    def advance(self, current_time, step_size):
        pass
'''
    key = hashlib.sha256((source + (REPO / "fmus/common/slave.py").read_text()).encode())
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
        shutil.move(stage / f"{name}.fmu", target)
    return target


# ----------------------------------------------------------------------------- the floor
def floor_per_step(real: Path, batches: list[tuple[str, str, list[int]]], steps: int) -> float:
    """Seconds per step of the raw calls ``batches`` ((set|get, type, vrs)) + one doStep, on
    the twin of ``real``."""
    twin = FmuInstance("twin", FmuDescription(twin_fmu(real)))  # our logger, as in a run
    twin.setup(0.0, None)
    twin.exit_initialization()
    raw, c = twin._raw, twin._component
    calls, keep = [], []  # keep: the batches own the arrays the calls point at
    for kind, vtype, vrs in batches:
        b = Batch(vtype, vrs)
        keep.append(b)
        calls.append(((raw.set if kind == "set" else raw.get)[vtype], b.vr_address, b.n, b.address))
    do_step = raw.do_step
    t0 = time.process_time()
    for k in range(steps):
        for func, vr, n, address in calls:
            func(c, vr, n, address)
        do_step(c, k * 1e-3, 1e-3, 1)
    elapsed = time.process_time() - t0
    twin.terminate_and_free()
    return elapsed / steps


# ----------------------------------------------------------------------------- through us
def measured(builder, window: tuple[float, float], steps: int, record: list[str]) -> tuple:
    """Run ``builder``'s system to the window's start, then ``steps`` steps timed per node
    (CPU time of this process, as the floor's): {instance: s per step}, and the batches."""
    system = builder.system()
    step = system.step_size or 1e-3
    sim = CoSimulation(system, MasterOptions(step=step, stop=window[1] + 1.0))
    sim.instantiate()
    from orchestrator.master import _Block
    from orchestrator.record import MemoryRecorder

    recorded = sim.match(record)
    block = _Block(sim, recorded, MemoryRecorder())
    while sim.time < window[0]:
        sim.step()
    seconds0 = dict(sim.seconds)
    clock = time.process_time()
    wall0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
        block.sample()
    cpu = time.process_time() - clock
    wall = time.perf_counter() - wall0
    per_node = {n: (sim.seconds[n] - seconds0[n]) / steps * cpu / wall for n in sim.order}
    batches = {}
    for name, node in sim.nodes.items():
        calls = [("set", t, list(b.key)) for t, b in node.inputs.items()]
        calls += [("get", t, list(b.key)) for t, b in node.outputs.items()]
        if node.feedthrough:
            calls += [("set", t, list(b.key)) for t, b in node.inputs.items()]
        calls += [("get", b.type, list(b.key)) for inst, b, _, _ in block.readers
                  if inst.name == name]  # fmt: skip
        batches[name] = (Path(system.components[name].source_path), calls)
    sim.close()
    total = cpu / steps
    return per_node, batches, total


def systems() -> list[tuple[str, object, tuple[float, float], list[str]]]:
    truck = Vehicle("truck18", ssv("truck18"), speed=25.0, x0=-100.0)
    sedan = Vehicle("quarter_car", ssv("sedan"), speed=25.0, x0=-100.0)
    # on the deck from (0 + 100)/25 = 4 s
    crossing = dict(stop=12.0, road_parameters=ROAD_C, bridge_parameters=ssv("bridge_5span"))
    convoy = [Vehicle("truck18", {**ssv("truck18"), "seed": k + 1}, lane=1 + k % 2,
                      speed=20.0, x0=-20.0 - 30.0 * k) for k in range(10)]  # fmt: skip
    return [
        ("truck crossing (Truck18, Road 4 points, Bridge 4 slots)",
         convoy_system("truck_crossing", [truck], **crossing), (4.5, 14.0),
         ["bridge.span[*].w_mid", "vehicle1.wheel[*].Fz"]),
        ("sedan crossing (QuarterCar, Road 1 point, Bridge 1 slot)",
         convoy_system("sedan_crossing", [sedan], **crossing), (4.5, 14.0),
         ["bridge.span[*].w_mid", "vehicle1.wheel[*].Fz"]),
        ("moving force on the 25 m beam (MovingLoad, Bridge 1 slot)",
         fryba_system(0.5), (0.05, 0.5), ["bridge.span[*].w_mid"]),
        ("ten trucks in convoy (Bridge 40 active slots, read)",
         convoy_system("convoy10", convoy, stop=30.0, bridge_parameters=ssv("bridge_5span")),
         (15.0, 30.0), ["bridge.span[*].w_mid"]),
    ]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--floor-steps", type=int, default=5000)
    args = parser.parse_args()
    lines = [
        "FMU steps through our master beside the FMI floor (CPU time, us per step; ratio = "
        "ours / floor)",
        "",
        f"{'system':<58} {'instance':<12} {'ours':>8} {'floor':>8} {'ratio':>6}",
    ]
    results = []
    for label, builder, window, record in systems():
        window = (window[0], window[0] + args.steps * (builder.step or 1e-3))
        per_node, batches, total = measured(builder, window, args.steps, record)
        first = True
        for name, ours in per_node.items():
            fmu, calls = batches[name]
            floor = floor_per_step(fmu, calls, args.floor_steps)
            results.append((label, name, ours, floor))
            lines.append(
                f"{label if first else '':<58} {name:<12} {ours * 1e6:8.1f} {floor * 1e6:8.1f} "
                f"{ours / floor:6.2f}"
            )
            first = False
        master = total - sum(per_node.values())
        lines.append(f"{'':<58} {'(master)':<12} {master * 1e6:8.1f}")
    worst = max(results, key=lambda r: r[2] / r[3])
    lines += ["", f"largest ratio: {worst[2] / worst[3]:.2f} ({worst[1]} in {worst[0]})"]
    publish(lines, OUT)
    (OUT.with_suffix(".json")).write_text(json.dumps(
        [{"system": s, "instance": i, "ours_s": o, "floor_s": f} for s, i, o, f in results],
        indent=1))  # fmt: skip


if __name__ == "__main__":
    main()
