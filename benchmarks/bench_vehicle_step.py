"""CPU time per communication step of the vehicle FMUs, against the floor of the FMI path.

For each of QuarterCar, Truck18 and MovingLoad, one active instance on a rough road at 1 ms
steps, driven by raw FMI calls on prepared ctypes arrays (set the inputs, doStep, get the wheel
outputs: what a master does per step, without its bookkeeping):

- ``FMU``: the real FMU;
- ``floor``: an FMU with the same variables (generated from the real FMU's model description,
  on the same VbiSlave base) whose doStep does nothing: what pythonfmu and the batch get/set
  cost, which no physics can beat;
- ``physics``: the model's step and contact forces alone, in this process (no FMI): with a
  compiled kernel the two C calls the adapter makes per step (the inputs copied in first),
  without one the numpy model's ``contact_forces`` and ``step``.

``ours`` = FMU − floor is everything the vehicle adapter and its physics add. Then 50
instances in one process in the paper's mix (10 Truck18 + 40 QuarterCar), all stepped every
communication step.

``--before REV`` measures the vehicles of git revision REV side by side with the working
tree, in the same run: each variant runs in its own worker processes (two versions of one
FMU cannot load in one process), alternating, ``--repeats`` times; each figure is the least
CPU time (time.process_time) of the repeats, the one least disturbed on a shared machine.
Prints a table and writes benchmarks/results/vehicle_step.txt. It asserts nothing.

    .venv/bin/python benchmarks/bench_vehicle_step.py [--steps 2000] [--repeats 5] [--before REV]
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "results" / "vehicle_step.txt"
DT = 1e-3
V = 20.0
NAMES = ("QuarterCar", "Truck18", "MovingLoad")
FIELDS = ("road_r", "road_drdx", "deck_w", "deck_dwdt", "deck_dwdx", "deck_v")
OUTPUTS = ("x", "y", "Fz", "Fy", "Fx")
_INDEXED = re.compile(r"^(.*)\[(\d+)\](.*)$")


def road(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A few-component rough road (elevation m, slope 1) at positions x."""
    n = np.array([0.05, 0.13, 0.4, 1.1])
    a = np.array([4e-3, 2e-3, 8e-4, 2e-4])
    arg = 2 * np.pi * np.multiply.outer(x, n)
    return (a * np.sin(arg)).sum(-1), (a * 2 * np.pi * n * np.cos(arg)).sum(-1)


# ---------------------------------------------------------------------------- floor FMU
def floor_source(fmu: Path, folder: Path) -> Path:
    """Write ``<Name>Floor.py``: the variables of ``fmu`` on VbiSlave, a doStep doing nothing.

    Indexed variables (``wheel[1..n].Fz``) become one array each, declared in the order of
    their value references. The Real inputs lie in one buffer in that order, and so do the
    Real outputs (scalars too, where VbiSlave.add_scalar takes a storage): the layout that
    lets batch get/set move each in one piece, the cheapest a VbiSlave FMU can be.
    """
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    name = md.coSimulation.modelIdentifier
    kinds = {"Real": "float", "Integer": "int", "Boolean": "bool", "String": "str"}
    decls: list[list[Any]] = []
    for var in sorted(md.modelVariables, key=lambda v: v.valueReference):
        type_ = kinds[var.type]
        start = {"float": float, "int": int, "bool": lambda s: s in ("true", "1", True),
                 "str": str}[type_](var.start if var.start is not None else 0)  # fmt: skip
        unit = var.unit if var.type == "Real" else None
        match = _INDEXED.match(var.name)
        if match and var.causality in ("input", "output"):
            pattern = f"{match.group(1)}[{{}}]{match.group(3)}"
            if decls and decls[-1][0] == "array" and decls[-1][1] == pattern:
                decls[-1][2] += 1
                continue
            decls.append(["array", pattern, 1, var.causality, unit, type_, start])
        elif var.causality == "parameter":
            decls.append(["parameter", var.name, start, unit, type_])
        else:
            decls.append(["scalar", var.name, var.causality, start, unit, type_])
    text = f'''"""{name} with an empty step: the floor of benchmarks/bench_vehicle_step.py."""

import inspect

import numpy as np

from fmus.common.slave import VbiSlave

DECLARATIONS = {decls!r}
TYPES = {{"float": float, "int": int, "bool": bool, "str": str}}
SCALAR_STORAGE = "storage" in inspect.signature(VbiSlave.add_scalar).parameters


class {name}Floor(VbiSlave):
    """The variables of {name}; doStep does nothing."""

    description = "floor of {name}"
    author = "vbi-cosim benchmark"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        size = {{"input": 0, "output": 0}}
        for kind, *d in DECLARATIONS:
            if kind == "array" and d[4] == "float":
                size[d[2]] += d[1]
            elif kind == "scalar" and d[4] == "float" and SCALAR_STORAGE:
                size[d[1]] += 1
        buffers = {{k: np.zeros(n) for k, n in size.items()}}
        used = {{"input": 0, "output": 0}}

        def storage(causality, n):
            start = used[causality]
            used[causality] += n
            return buffers[causality][start : start + n]

        for kind, *d in DECLARATIONS:
            if kind == "array":
                pattern, n, causality, unit, type_, start = d
                where = storage(causality, n) if type_ == "float" else None
                self.add_array(pattern, n, causality, unit, "", start, TYPES[type_],
                               storage=where)
            elif kind == "parameter":
                var, start, unit, type_ = d
                self.add_parameter(var, start, "", unit, TYPES[type_])
            else:
                var, causality, start, unit, type_ = d
                extra = {{}}
                if type_ == "float" and SCALAR_STORAGE:
                    extra["storage"] = storage(causality, 1)
                self.add_scalar(var, causality, start, "", unit, TYPES[type_], **extra)

    def advance(self, current_time, step_size):
        pass
'''
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}Floor.py"
    path.write_text(text)
    return path


# ---------------------------------------------------------------------------- workers
def worker_build(tree: Path, out: Path) -> None:
    """Build the three vehicle FMUs of ``tree`` and their floors into ``out``."""
    from orchestrator.build import build_fmu

    built = {}
    for name in NAMES:
        fmu = build_fmu(tree / "fmus" / "vehicles" / f"{name}.py", out, force=True).path
        floor = build_fmu(floor_source(fmu, out / "floor_src" / name), out, force=True).path
        built[name] = [str(fmu), str(floor)]
    (out / "built.json").write_text(json.dumps(built))


class RawFmu:
    """One instance driven by the FMI C functions on prepared ctypes arrays."""

    def __init__(self, fmu: str, unzipped: str, instance: str) -> None:
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(fmu)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        self.n = sum(1 for k in vr if k.startswith("wheel[") and k.endswith("].Fz"))
        self.slave = FMU2Slave(
            guid=md.guid, unzipDirectory=unzipped,
            modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance,
        )  # fmt: skip
        s = self.slave
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        wheels = range(1, self.n + 1)
        vr_in = [vr["x"], vr["v"]] + [vr[f"wheel[{i}].{f}"] for f in FIELDS for i in wheels]
        vr_out = [vr[f"wheel[{i}].{f}"] for f in OUTPUTS for i in wheels]
        s.setReal([vr["v"]], [V])
        s.setBoolean([vr["active"]], [True])
        self.set_real = s._functions["fmi2SetReal"]
        self.get_real = s._functions["fmi2GetReal"]
        self.do_step = s._functions["fmi2DoStep"]
        self.component = s.component
        self.vr_in = (ctypes.c_uint * len(vr_in))(*vr_in)
        self.vr_out = (ctypes.c_uint * len(vr_out))(*vr_out)
        self.n_in, self.n_out = len(vr_in), len(vr_out)
        self.buf_in = (ctypes.c_double * self.n_in)()
        self.buf_out = (ctypes.c_double * self.n_out)()
        self.values_in = np.ctypeslib.as_array(self.buf_in)
        self.offsets = np.array([0.0, 0.0, 4.85, 4.85]) if self.n == 4 else np.zeros(self.n)
        self.x0 = -float(np.random.default_rng(len(instance)).uniform(0, 200))

    def inputs(self, steps: int) -> np.ndarray:
        """The input rows of ``steps`` steps: x, v and the surface under each wheel."""
        rows = np.zeros((steps, self.n_in))
        x = self.x0 + V * DT * np.arange(steps)
        r, drdx = road(np.subtract.outer(x, self.offsets))
        rows[:, 0], rows[:, 1] = x, V
        rows[:, 2 : 2 + self.n], rows[:, 2 + self.n : 2 + 2 * self.n] = r, drdx
        return rows

    def step(self, row: np.ndarray, k: int) -> None:
        """One step with the inputs ``row`` (untimed: the fleet times all instances)."""
        self.values_in[:] = row
        c = self.component
        status = self.set_real(c, self.vr_in, self.n_in, self.buf_in)
        status |= self.do_step(c, k * DT, DT, 1)
        status |= self.get_real(c, self.vr_out, self.n_out, self.buf_out)
        if status:
            raise RuntimeError(f"an FMI call failed (status bits {status})")

    def run(self, rows: np.ndarray, k0: int) -> float:
        """CPU seconds per step over ``rows`` (set, doStep, get), from step ``k0``."""
        set_real, get_real, do_step = self.set_real, self.get_real, self.do_step
        c, vr_in, vr_out, buf_in, buf_out = (
            self.component, self.vr_in, self.vr_out, self.buf_in, self.buf_out
        )  # fmt: skip
        n_in, n_out, values = self.n_in, self.n_out, self.values_in
        status = 0
        t0 = time.process_time()
        for k, row in enumerate(rows, k0):
            values[:] = row
            status |= set_real(c, vr_in, n_in, buf_in)
            status |= do_step(c, k * DT, DT, 1)
            status |= get_real(c, vr_out, n_out, buf_out)
        elapsed = time.process_time() - t0
        if status:
            raise RuntimeError(f"an FMI call failed (status bits {status})")
        return elapsed / len(rows)


def physics_timer(name: str, steps: int) -> Any:
    """A function timing the physics of ``name`` alone over ``steps`` steps (CPU s per step).

    With a compiled kernel (``model.kernel``): what the adapter calls per step, the step and
    the output refresh on arrays bound once (the inputs copied in first). Without: the
    public model API, ``contact_forces`` and ``step`` on VehicleInputs.
    """
    from fmus.vehicles.contact import VehicleInputs
    from fmus.vehicles.moving_load import MovingLoadModel
    from fmus.vehicles.quarter_car import QuarterCarModel, QuarterCarParams
    from fmus.vehicles.truck18_model import Truck18Model, Truck18Params

    model = {
        "QuarterCar": lambda: QuarterCarModel(QuarterCarParams()),
        "Truck18": lambda: Truck18Model(Truck18Params()),
        "MovingLoad": lambda: MovingLoadModel([1e5], [0.0]),
    }[name]()
    n = model.n_wheels
    inputs = VehicleInputs.flat(n, v=V)
    xs = V * DT * np.arange(steps)
    surface = [road(x - model.wheel_offsets) for x in xs]
    model.activate(inputs)
    kernel = getattr(model, "kernel", None)
    if kernel is not None:
        rows = np.zeros((steps, kernel.n_inputs))
        rows[:, 0], rows[:, 1] = xs, V
        rows[:, 3 : 3 + 2 * n] = [np.concatenate(s) for s in surface]
        bound = np.zeros(kernel.n_inputs)
        call = kernel.bind(bound, np.zeros(kernel.n_outputs))
        call.struct.active = True

    def run() -> float:
        t0 = time.process_time()
        if kernel is not None:
            step, forces, ref, use = call.step, call.forces, call.ref, kernel.use
            for k in range(steps):
                bound[:] = rows[k]
                use(DT, V)
                step(ref)
                forces(ref)
        else:
            for k in range(steps):
                inputs.x = xs[k]
                inputs.road_r[:], inputs.road_drdx[:] = surface[k]
                model.contact_forces(inputs)
                model.step(DT, inputs)
        return (time.process_time() - t0) / steps

    return run


def worker_measure(built: dict[str, list[str]], steps: int, fleet_steps: int) -> dict:
    """Per FMU: FMU, floor and physics CPU time per step (least of 3 rounds); the fleet."""
    from fmpy import extract

    tmp = tempfile.mkdtemp(prefix="vbi_bench_run_")
    unzipped = {p: extract(p, unzipdir=os.path.join(tmp, Path(p).stem)) for v in built.values()
                for p in v}  # fmt: skip
    result: dict[str, Any] = {}
    for name, (fmu, floor) in built.items():
        real, empty = RawFmu(fmu, unzipped[fmu], name), RawFmu(floor, unzipped[floor], name)
        rows = real.inputs(steps + 100)
        real.run(rows[:100], 0)  # warm-up: caches, first compiled call, lazy imports
        empty.run(rows[:100], 0)
        times: dict[str, list[float]] = {"fmu": [], "floor": [], "physics": []}
        physics = physics_timer(name, steps)
        for r in range(3):  # alternate, so that a slow spell of the machine hits both
            times["fmu"].append(real.run(rows[100:], 100 + r * steps))
            times["floor"].append(empty.run(rows[100:], 100 + r * steps))
            times["physics"].append(physics())
        result[name] = {k: min(v) for k, v in times.items()}
    fleet = [RawFmu(built["Truck18"][0], unzipped[built["Truck18"][0]], f"truck{i}")
             for i in range(10)]  # fmt: skip
    fleet += [RawFmu(built["QuarterCar"][0], unzipped[built["QuarterCar"][0]], f"car{i}")
              for i in range(40)]  # fmt: skip
    inputs = [inst.inputs(fleet_steps + 20) for inst in fleet]
    for k in range(20):  # warm-up: the first steps build the propagators of the step size
        for inst, rows in zip(fleet, inputs, strict=True):
            inst.step(rows[k], k)
    t0 = time.process_time()
    for k in range(20, 20 + fleet_steps):
        for inst, rows in zip(fleet, inputs, strict=True):
            inst.step(rows[k], k)
    result["fleet"] = (time.process_time() - t0) / fleet_steps
    return result  # the instances are not freed: see main


# ---------------------------------------------------------------------------- orchestration
def run_worker(tree: Path, *args: str) -> str:
    """Run this script as a worker on ``tree``'s code; return its stdout."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run(
        [sys.executable, __file__, "--worker", str(tree), *args],
        env=env, capture_output=True, text=True, cwd=tree,
    )  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(f"worker on {tree} failed:\n{done.stderr[-3000:]}")
    return done.stdout


def export_tree(rev: str, folder: Path) -> Path:
    """The files of git revision ``rev`` in ``folder`` (git archive)."""
    folder.mkdir(parents=True)
    archive = subprocess.run(["git", "archive", rev], cwd=REPO, capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive.stdout, check=True)
    return folder


def table(label: str, figures: dict[str, Any]) -> list[str]:
    lines = [
        f"{label}",
        f"{'FMU':<12}{'FMU step':>10}{'floor':>9}{'FMU/floor':>11}{'ours':>8}"
        f"{'ours/floor':>12}{'physics':>9}",
    ]
    for name in NAMES:
        f = figures[name]
        fmu, floor, phys = f["fmu"] * 1e6, f["floor"] * 1e6, f["physics"] * 1e6
        lines.append(
            f"{name:<12}{fmu:>10.1f}{floor:>9.1f}{fmu / floor:>11.2f}{fmu - floor:>8.1f}"
            f"{(fmu - floor) / floor:>12.2f}{phys:>9.1f}"
        )
    fleet = figures["fleet"]
    lines.append(
        f"50 instances (10 Truck18 + 40 QuarterCar): {fleet * 1e3:.2f} ms CPU per "
        f"communication step ({fleet / DT:.2f} x real time at 1 ms)"
    )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--fleet-steps", type=int, default=200)
    parser.add_argument("--before", help="git revision to measure side by side")
    parser.add_argument("--worker", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        tree, command, *rest = args.worker
        sys.path.insert(0, tree)
        if command == "build":
            worker_build(Path(tree), Path(rest[0]))
        else:
            built = json.loads(Path(rest[0]).read_text())
            print(json.dumps(worker_measure(built, args.steps, args.fleet_steps)), flush=True)
            # no teardown of the 56 pythonfmu instances: freeing many of them in one process
            # has corrupted the heap here ("corrupted double-linked list"), after the figures
            os._exit(0)
        return

    with tempfile.TemporaryDirectory(prefix="vbi_bench_") as tmp:
        variants = {"working tree": REPO}
        if args.before:
            rev = subprocess.run(
                ["git", "rev-parse", "--short", args.before],
                cwd=REPO,
                capture_output=True,
                text=True,
                check=True,
            ).stdout.strip()
            variants = {f"before ({rev})": export_tree(rev, Path(tmp) / "before"), **variants}
        built = {}
        for label, tree in variants.items():
            out = Path(tmp) / f"fmus-{len(built)}"
            run_worker(tree, "build", str(out))
            built[label] = (tree, out / "built.json")
        runs: dict[str, list[dict]] = {label: [] for label in variants}
        for _ in range(args.repeats):
            for label, (tree, manifest) in built.items():
                out = run_worker(tree, "measure", str(manifest), "--steps", str(args.steps),
                                 "--fleet-steps", str(args.fleet_steps))  # fmt: skip
                runs[label].append(json.loads(out.splitlines()[-1]))
    lines = [
        f"vehicle FMU benchmark: CPU time per 1 ms step, in us (least of {args.repeats} "
        f"repeats x 3 rounds of {args.steps} steps; {os.cpu_count()} cores, shared machine)",
        "FMU step = fmi2SetReal(x, v, surface) + fmi2DoStep + fmi2GetReal(wheel x, y, Fz, Fy, "
        "Fx) on prepared arrays; floor = the same on an FMU with the same variables and an "
        "empty step; ours = FMU step - floor; physics = the model alone, no FMI (with a "
        "kernel: its step and output calls)",
        "",
    ]
    for label, results in runs.items():
        best = {name: {k: min(r[name][k] for r in results) for k in ("fmu", "floor", "physics")}
                for name in NAMES}  # fmt: skip
        best["fleet"] = min(r["fleet"] for r in results)
        lines += table(label, best) + [""]
    sys.path.insert(0, str(REPO / "benchmarks"))
    from results_file import publish

    publish(lines[:-1], OUT)


if __name__ == "__main__":
    main()
