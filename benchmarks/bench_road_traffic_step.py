"""Cost of one Road and one Traffic FMU step against the FMI floor, before and after a change.

For each FMU and size, four numbers per communication step of 1 ms:

- FMU step: the raw FMI calls a master makes, through fmpy (set the inputs, doStep, get the
  outputs), on the built FMU;
- floor: the same calls on an FMU with the same variables whose physics does nothing (a
  subclass of the adapter whose ``initialize``, ``update_outputs`` and ``advance`` are empty,
  written into the benchmark's copy of the sources and built with pythonfmu): what the FMI
  plumbing (fmpy, pythonfmu, fmus/common/slave.py) costs whatever the physics;
- ratio: FMU step / floor (the target is at most 2);
- physics alone: the per-step model call the adapter makes, without FMI (Road: the query of
  the K points; Traffic: ``TrafficModel.advance``), and the numpy reference for comparison.

Road: K = 4, 8 and 64 query points on both lanes (wheel tracks, lane centres, between),
moving at 20 m/s. Traffic: the slot counts of the shipped traffic systems
(``orchestrator.studies.systems.traffic_system`` sizes them for a case of the study:
``traffic_slots`` of the smooth, median and busy occupancies, seed 1, ``cases.DURATION`` s),
with the outputs the systems connect (x, v, y, active of every slot). Inputs and outputs are
exchanged in two orders: by field (all x, then all y) and as the master batches them, in the
order of the connections (point[1].x, point[1].y, point[2].x, ...): fmus/common/slave.py moves
one contiguous run of a field per slice, so the second costs one Python step per value, in the
floor as in the FMU.

"Before" and "after" are measured side by side in one run: the sources of ``--before`` (a git
revision, default where this branch left ``main``) and of the working tree are copied into a
temporary folder each, built there (the copies carry the floor adapters), and measured in
alternating child processes (one process per tree: two FMUs of one name cannot share a
process). The machine is shared and noisy: times are CPU time of the measuring process
(``time.process_time``), the best of ``--repeats`` runs of ``--steps`` steps in each of
``--rounds`` rounds. Prints a table and writes benchmarks/results/road_traffic_step.txt. It
asserts nothing.

    .venv/bin/python benchmarks/bench_road_traffic_step.py [--before REV] [--rounds 3]
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from source_trees import before_after_parser, before_after_trees, merge_best, run_child

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "results" / "road_traffic_step.txt"
DT = 1e-3
ROAD_POINTS = (4, 8, 64)
SPEED = 20.0  # m/s of the road query points
TREE_PACKAGES = ("fmus", "orchestrator")  # what the before and after trees hold

ROAD_FLOOR = '''"""The Road FMU's variables, an empty step: the FMI floor (benchmark copy only)."""
from fmus.road.Road import Road


class RoadFloor(Road):
    def initialize(self):
        pass

    def update_outputs(self):
        pass

    def advance(self, current_time, step_size):
        pass
'''

TRAFFIC_FLOOR = '''"""The Traffic FMU's variables, an empty step: the FMI floor (benchmark copy)."""
from fmus.traffic.Traffic import Traffic


class TrafficFloor(Traffic):
    def initialize(self):
        pass

    def advance(self, current_time, step_size):
        pass
'''


# ------------------------------------------------------------------ parent: trees and rounds
def run_worker(tree: Path, task: str, workdir: Path, extra: list[str]) -> dict[str, Any]:
    out = workdir / f"{task}-{tree.name}.json"
    args = ["--worker", task, "--tree", str(tree), "--work", str(workdir), "--json", str(out),
            *extra]  # fmt: skip
    return run_child(__file__, tree, out, args)


def table(results: dict[str, dict[str, float]], meta: dict[str, Any]) -> list[str]:
    before, after = results["before"], results["after"]
    lines = [
        "Road and Traffic FMU step against the FMI floor (empty physics, same variables), "
        "1 ms steps",
        f"before: {meta['before']}; after: the working tree on {meta['after']}",
        f"CPU time (time.process_time), best of {meta['repeats']} x {meta['steps']} steps in "
        f"each of {meta['rounds']} alternating rounds; us per step; {os.cpu_count()} cores, shared",
        "",
    ]
    header = (
        f"{'':40s} {'FMU step':>9s} {'floor':>7s} {'ratio':>6s} {'physics':>8s}"
        f" | {'FMU step':>9s} {'floor':>7s} {'ratio':>6s} {'physics':>8s} {'numpy':>7s}"
    )
    lines += [f"{'':40s} {'before':^33s} | {'after':^42s}", header]
    for case in meta["cases"]:
        for order in ("fields", "master"):
            key = f"{case}/{order}"
            row = f"{case + ', ' + order + ' order':40s}"
            for side in (before, after):
                fmu, floor = side[f"{key}/fmu"], side[f"{key}/floor"]
                row += f" {fmu:9.1f} {floor:7.1f} {fmu / floor:6.2f} {side[f'{case}/physics']:8.1f}"
                if side is before:
                    row += " |"
            row += f" {after.get(f'{case}/numpy', math.nan):7.1f}"
            lines.append(row)
    lines += [
        "",
        "physics: the model call of one step without FMI (Road: the K-point query, the cost",
        "of moving the points taken off; Traffic: TrafficModel.advance), with the compiled",
        "kernel where the tree has one; numpy: the same with the numpy reference (after only).",
        "master order: inputs and outputs in the order of the connections (point[1].x,",
        "point[1].y, ...), as orchestrator/master.py batches them; fields order: one field",
        "after the other.",
        f"traffic slots (heavy, light, car): {meta['slots']}",
    ]
    return lines


def main() -> None:
    parser = before_after_parser(__doc__.splitlines()[0], rounds=3, repeats=5)
    parser.add_argument("--steps", type=int, default=1000, help="a multiple of 1000: whole CA s")
    parser.add_argument("--tree", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--slots", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args)
        return
    with before_after_trees(args.before, TREE_PACKAGES, "bench_road_traffic_") as made:
        work, trees, full, head = made
        # the slot counts come from the working tree's systems, once, for both trees
        slots = run_worker(trees["after"], "slots", work, [])
        extra = ["--repeats", str(args.repeats), "--steps", str(args.steps),
                 "--slots", json.dumps(slots)]  # fmt: skip
        for tree in trees.values():
            run_worker(tree, "build", work, extra)
        results: dict[str, dict[str, float]] = {"before": {}, "after": {}}
        for _ in range(args.rounds):
            for label, tree in trees.items():
                merge_best(results[label], run_worker(tree, "measure", work, extra))
    cases = [f"road K={k}" for k in ROAD_POINTS]
    cases += [f"traffic {name} {sum(n)} slots" for name, n in slots.items()]
    meta = {"before": full[:12], "after": head, "repeats": args.repeats, "steps": args.steps,
            "rounds": args.rounds, "cases": cases, "slots": slots}  # fmt: skip
    sys.path.insert(0, str(REPO / "benchmarks"))
    from results_file import publish

    publish(table(results, meta), OUT)


# ------------------------------------------------------------------ worker: one tree
def worker(args: argparse.Namespace) -> None:
    tree = Path(args.tree)
    sys.path.insert(0, str(tree))
    os.environ.setdefault("VBI_CACHE", str(Path(args.work) / "cache"))
    if args.worker == "slots":
        result: Any = shipped_slots()
    else:
        slots = json.loads(args.slots)
        if args.worker == "build":
            result = build_all(tree, Path(args.work), slots)
        else:
            built = json.loads((Path(args.work) / f"build-{tree.name}.json").read_text())
            result = measure_all(tree, built, slots, args.repeats, args.steps)
    Path(args.json).write_text(json.dumps(result))


def shipped_slots() -> dict[str, list[int]]:
    """(heavy, light, car) slots of the study's traffic systems at each occupancy, seed 1."""
    from orchestrator.studies.cases import DURATION
    from orchestrator.studies.systems import SCENARIOS, SLOT_KEYS, traffic_parameters, traffic_slots

    out = {}
    for name, rho in SCENARIOS.items():
        n = traffic_slots(traffic_parameters(rho, 1), DURATION)
        out[name] = [n[k] for k in SLOT_KEYS]
    return out


def build_all(tree: Path, work: Path, slots: dict[str, list[int]]) -> dict[str, str]:
    from orchestrator.build import build_fmu

    (tree / "fmus" / "road" / "RoadFloor.py").write_text(ROAD_FLOOR)
    (tree / "fmus" / "traffic" / "TrafficFloor.py").write_text(TRAFFIC_FLOOR)
    out_dir = work / f"fmus-{tree.name}"
    built = {}
    for k in ROAD_POINTS:
        for kind in ("Road", "RoadFloor"):
            path = build_fmu(tree / "fmus" / "road" / f"{kind}.py", out_dir, {"n_points": k}).path
            built[f"{kind}/{k}"] = str(path)
    for name, n in slots.items():
        structure = dict(zip(("n_slots_heavy", "n_slots_light", "n_slots_car"), n, strict=True))
        for kind in ("Traffic", "TrafficFloor"):
            path = build_fmu(tree / "fmus" / "traffic" / f"{kind}.py", out_dir, structure).path
            built[f"{kind}/{name}"] = str(path)
    (work / f"build-{tree.name}.json").write_text(json.dumps(built))
    return built


def best_per_step(step: Any, repeats: int, steps: int) -> float:
    """Best CPU time per call of ``step(k)`` (us) over ``repeats`` runs of ``steps`` calls."""
    times = []
    k = 0
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(steps):
            k += 1
            step(k)
        times.append((time.process_time() - t0) / steps)
    return min(times) * 1e6


class RawFmu:
    """One FMU instance driven by raw fmpy FMI 2 calls on prepared ctypes buffers."""

    def __init__(self, path: str, unzip: Path, name: str, params: dict[str, float]) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(path)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        kinds = {v.name: v.type for v in md.modelVariables}
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(path, unzipdir=str(unzip)),
                               modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName=name)  # fmt: skip
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        for key, value in params.items():
            setter = self.slave.setReal if kinds[key] == "Real" else self.slave.setInteger
            setter([self.vr[key]], [value])
        self.slave.exitInitializationMode()
        self.c = self.slave.component

    def buffers(self, names: list[str], ctype: Any) -> tuple[Any, Any, int]:
        n = len(names)
        return (ctypes.c_uint * n)(*(self.vr[x] for x in names)), (ctype * n)(), n

    def free(self) -> None:
        self.slave.terminate()
        self.slave.fmi2FreeInstance(self.c)  # no dlclose: see orchestrator/fmu.py


def road_points(k_points: int) -> tuple[Any, Any]:
    """K points: both lanes, wheel tracks, lane centres and between; spread over the zone."""
    import numpy as np

    lanes = np.array([-1.875, 1.875])
    offsets = np.array([-1.2, 1.2, 0.0, -0.6, 0.9])
    k = np.arange(k_points)
    y = lanes[k % 2] + offsets[(k // 2) % offsets.size]
    x0 = np.linspace(-150.0, 360.0, k_points)
    return x0, y


def road_names(k_points: int, order: str) -> tuple[list[str], list[str]]:
    pts = range(1, k_points + 1)
    if order == "fields":
        ins = [f"point[{i}].{f}" for f in ("x", "y") for i in pts]
        outs = [f"point[{i}].{f}" for f in ("r", "drdx") for i in pts]
    else:
        ins = [f"point[{i}].{f}" for i in pts for f in ("x", "y")]
        outs = [f"point[{i}].{f}" for i in pts for f in ("r", "drdx")]
    return ins, outs


def time_road_fmu(fmu: RawFmu, k_points: int, order: str, repeats: int, steps: int) -> float:
    import numpy as np

    x0, y = road_points(k_points)
    ins, outs = road_names(k_points, order)
    vr_in, buf_in, n_in = fmu.buffers(ins, ctypes.c_double)
    vr_out, buf_out, n_out = fmu.buffers(outs, ctypes.c_double)
    values = np.ctypeslib.as_array(buf_in)
    xs = slice(0, k_points) if order == "fields" else slice(0, 2 * k_points, 2)
    ys = slice(k_points, 2 * k_points) if order == "fields" else slice(1, 2 * k_points, 2)
    values[ys] = y
    s = fmu.slave
    c = fmu.c

    def step(k: int) -> None:
        values[xs] = x0 + SPEED * DT * (k % 1000)
        s.fmi2SetReal(c, vr_in, n_in, buf_in)
        s.fmi2DoStep(c, k * DT, DT, 1)
        s.fmi2GetReal(c, vr_out, n_out, buf_out)

    return best_per_step(step, repeats, steps)


def traffic_names(n: int, order: str) -> tuple[list[str], list[str]]:
    slots = range(1, n + 1)
    if order == "fields":
        reals = [f"slot[{i}].{f}" for f in ("x", "v", "y") for i in slots]
    else:
        reals = [f"slot[{i}].{f}" for i in slots for f in ("x", "v", "y")]
    return reals, [f"slot[{i}].active" for i in slots]


def time_traffic_fmu(fmu: RawFmu, n: int, order: str, repeats: int, steps: int) -> float:
    reals, bools = traffic_names(n, order)
    vr_r, buf_r, n_r = fmu.buffers(reals, ctypes.c_double)
    vr_b, buf_b, n_b = fmu.buffers(bools, ctypes.c_int)
    s = fmu.slave
    c = fmu.c
    t0 = fmu.t0

    def step(k: int) -> None:
        s.fmi2DoStep(c, t0 + (k - 1) * DT, DT, 1)
        s.fmi2GetReal(c, vr_r, n_r, buf_r)
        s.fmi2GetBoolean(c, vr_b, n_b, buf_b)

    return best_per_step(step, repeats, steps)


def traffic_params(name: str) -> dict[str, float]:
    from orchestrator.studies.systems import SCENARIOS, TRAFFIC_ZONE

    return {"occupancy": SCENARIOS[name], "seed": 1, "zone_start": TRAFFIC_ZONE[0],
            "zone_end": TRAFFIC_ZONE[1]}  # fmt: skip


def road_physics(k_points: int, repeats: int, steps: int) -> dict[str, float]:
    """The Road FMU's per-step query without FMI: its own call, and the numpy reference."""
    import numpy as np

    from fmus.road.model import RoadConfig, RoadModel

    model = RoadModel(RoadConfig())
    x0, y = road_points(k_points)
    x, r, drdx = x0.copy(), np.zeros(k_points), np.zeros(k_points)

    def move(k: int) -> None:  # the points move on, as the FMU's inputs do
        x[:] = x0 + SPEED * DT * (k % 1000)

    def numpy_query(k: int) -> None:
        move(k)
        r[:], drdx[:] = model.query(x, y)  # what the adapter's step did before a kernel

    steps_of = {"numpy": numpy_query}
    if hasattr(model, "bind_points"):  # the compiled query of fixed arrays, as the FMU binds it
        query = model.bind_points(x, y, r, drdx)

        def compiled(k: int) -> None:
            move(k)
            query()

        steps_of["physics"] = compiled
    moving = best_per_step(move, repeats, steps)
    out = {k: max(best_per_step(f, repeats, steps) - moving, 0.0) for k, f in steps_of.items()}
    out.setdefault("physics", out["numpy"])
    return out


def traffic_physics(name: str, n: list[int], repeats: int, steps: int) -> dict[str, float]:
    """``TrafficModel.advance`` per step without FMI (compiled when it can), and numpy."""
    import inspect

    from fmus.traffic.model import TrafficConfig, TrafficModel

    cfg = TrafficConfig.from_parameters(traffic_params(name))
    out = {}
    variants = {"physics": {}}
    if "compiled" in inspect.signature(TrafficModel).parameters:
        variants["numpy"] = {"compiled": False}
    for key, kw in variants.items():
        model = TrafficModel(cfg, tuple(n), **kw)
        out[key] = best_per_step(lambda k, m=model: m.advance(k * DT), repeats, steps)
    out.setdefault("numpy", out["physics"])
    if len(variants) == 1:
        out.pop("numpy")
    return out


def measure_all(tree: Path, built: dict[str, str], slots: dict[str, list[int]], repeats: int,
                steps: int) -> dict[str, float]:  # fmt: skip
    import fmus.road.model
    import fmus.traffic.model

    for module in (fmus.road.model, fmus.traffic.model):  # the tree's code, not the repo's
        assert Path(module.__file__).resolve().is_relative_to(tree.resolve()), module.__file__
    unzip = Path(tempfile.mkdtemp(prefix="unzip_", dir=tree))
    out: dict[str, float] = {}
    for k in ROAD_POINTS:
        case = f"road K={k}"
        for key, value in road_physics(k, repeats, steps).items():
            out[f"{case}/{key}"] = value
        for kind, label in (("Road", "fmu"), ("RoadFloor", "floor")):
            fmu = RawFmu(built[f"{kind}/{k}"], unzip / f"{kind}{k}", f"{kind}{k}", {})
            for order in ("fields", "master"):
                out[f"{case}/{order}/{label}"] = time_road_fmu(fmu, k, order, repeats, steps)
            fmu.free()
    for name, n in slots.items():
        case = f"traffic {name} {sum(n)} slots"
        for key, value in traffic_physics(name, n, repeats, steps).items():
            out[f"{case}/{key}"] = value
        for kind, label in (("Traffic", "fmu"), ("TrafficFloor", "floor")):
            fmu = RawFmu(built[f"{kind}/{name}"], unzip / f"{kind}{name}", f"{kind}{name}",
                         traffic_params(name))  # fmt: skip
            fmu.t0 = 0.0
            for order in ("fields", "master"):
                out[f"{case}/{order}/{label}"] = time_traffic_fmu(fmu, sum(n), order, repeats,
                                                                  steps)  # fmt: skip
                fmu.t0 += repeats * steps * DT
            fmu.free()
    return out


if __name__ == "__main__":
    main()
