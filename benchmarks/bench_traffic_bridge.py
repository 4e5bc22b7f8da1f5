"""Wall time per simulated second of busy traffic on the 5-span bridge: coupled vs EDWL.

Busy CA traffic (rho = 0.30) through the master: the fully coupled system (one vehicle FMU per
slot, road, bridge, the static chain) at 1 ms, and the EDWL system (WheelLoads, bridge, static
chain) at 10, 5 and 1 ms. Each FMU instance's doStep and get/set calls are timed (by wrapping
orchestrator.fmu.FmuInstance), so the cost per FMU step of each kind is shown, and the rest of
a communication step is the master's own bookkeeping. Prints a table and writes
benchmarks/results/traffic_bridge.txt. It asserts nothing.

    .venv/bin/python benchmarks/bench_traffic_bridge.py [--coupled-s 5] [--edwl-s 20]

The EDWL database is results/edwl/road-s1-A.npz if it exists (scripts/compare_edwl.py builds
it), else a table of zeros of the same shape: the cost does not depend on the numbers.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from results_file import publish  # noqa: E402

from fmus.wheelloads.model import EdwlTable, default_geometries  # noqa: E402
from orchestrator import fmu as fmu_module  # noqa: E402
from orchestrator.master import CoSimulation, MasterOptions  # noqa: E402
from orchestrator.studies.catalogue import FIVE_SPANS, ssv  # noqa: E402
from orchestrator.studies.edwl import Database  # noqa: E402
from orchestrator.studies.systems import (  # noqa: E402
    traffic_parameters,
    traffic_slots,
    traffic_system,
)

OUT = REPO / "benchmarks" / "results" / "traffic_bridge.txt"
ROAD = {"seed": 1, "roughness_mode": 2, "phi_n0_given": 5e-6}
DATABASE = REPO / "results" / "edwl" / "road-s1-A.npz"
TIMED: dict[str, list[float]] = defaultdict(lambda: [0.0, 0])  # instance -> [seconds, calls]


def _timed(method):
    def wrapper(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return method(self, *args, **kwargs)
        finally:
            entry = TIMED[self.name]
            entry[0] += time.perf_counter() - t0
            entry[1] += method.__name__ == "do_step"

    return wrapper


for _name in ("do_step", "get", "set"):
    setattr(fmu_module.FmuInstance, _name, _timed(getattr(fmu_module.FmuInstance, _name)))


def zero_database(path: Path) -> Path:
    x = np.arange(-2.0, sum(FIVE_SPANS) + 7.0, 0.05)
    g = default_geometries()
    arrays = {n: {} for n in ("dfz", "dfy", "dfz0", "dfy0")}
    for t, n_e in ((1, 2), (2, 1), (3, 1)):
        for n in arrays:
            arrays[n][t] = np.zeros((2, n_e, 5, g[t].n_wheels, x.size))
    meta = {"road": ROAD, "bridge": ssv("bridge_5span"), "spans": list(FIVE_SPANS),
            "tyre_seeds": [101, 102]}  # fmt: skip
    s_path = {t: np.zeros((n, 3)) for t, n in ((1, 2), (2, 1), (3, 1))}
    speeds = np.array([7.5, 15.0, 22.5, 30.0, 37.5])
    return EdwlTable(x, speeds, np.array([-1.875, 1.875]), **arrays, s_path=s_path, geometry=g,
                     meta=meta).save(path)  # fmt: skip


def measure(builder, step: float, stop: float) -> dict:
    TIMED.clear()
    system = builder.system()
    sim = CoSimulation(system, MasterOptions(step=step, stop=stop))
    t0 = time.perf_counter()
    sim.instantiate()
    init = time.perf_counter() - t0
    TIMED.clear()
    n_steps = int(round(stop / step))
    t0 = time.perf_counter()
    for _ in range(n_steps):
        sim.step()
    stepping = time.perf_counter() - t0
    sim.close()
    models = {n: Path(c.source_path).stem.split("-")[0] for n, c in system.components.items()}
    per_kind: dict[str, list] = defaultdict(lambda: [0.0, 0, 0])  # seconds, steps, instances
    for inst, (seconds, steps) in TIMED.items():
        key = models[inst] if inst.startswith("vehicle") else inst
        per_kind[key][0] += seconds
        per_kind[key][1] += steps
        per_kind[key][2] += 1
    return {"init": init, "stepping": stepping, "steps": n_steps, "stop": stop, "step": step,
            "per_kind": dict(per_kind), "n_fmus": len(system.components)}  # fmt: skip


def report(name: str, m: dict) -> list[str]:
    lines = [f"{name}: {m['n_fmus']} FMU instances, step {m['step'] * 1e3:g} ms, "
             f"{m['stop']:g} s simulated"]  # fmt: skip
    per_sim_s = m["stepping"] / m["stop"]
    lines.append(f"  initialisation {m['init']:.2f} s; stepping {m['stepping']:.2f} s = "
                 f"{per_sim_s:.3f} s wall per simulated s (real-time factor "
                 f"{1 / per_sim_s:.3f}: {'faster' if per_sim_s < 1 else 'slower'} than real "
                 "time)")  # fmt: skip
    per_step = m["stepping"] / m["steps"] * 1e6
    lines.append(f"  per communication step {per_step:.0f} us:")
    accounted = 0.0
    for key, (seconds, _steps, count) in sorted(m["per_kind"].items(), key=lambda kv: -kv[1][0]):
        us = seconds / m["steps"] * 1e6
        accounted += us
        each = us / count
        lines.append(f"    {key:<14} x{count:<3} {us:8.0f} us  ({each:6.0f} us per FMU step "
                     "incl. its get/set)")  # fmt: skip
    lines.append(f"    {'master':<14}      {per_step - accounted:8.0f} us  (links, bookkeeping)")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--coupled-s", type=float, default=5.0, help="simulated s, coupled")
    parser.add_argument("--edwl-s", type=float, default=20.0, help="simulated s, EDWL")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        database = Database.load(DATABASE if DATABASE.is_file() else
                                 zero_database(Path(tmp) / "zero.npz"))  # fmt: skip
        stop = max(args.coupled_s, args.edwl_s)
        slots = traffic_slots(traffic_parameters(0.30, 1), stop)
        common = dict(rho=0.30, seed=1, road=ROAD, database=database, n_slots=slots)
        runs = {}
        runs["coupled 1 ms"] = measure(
            traffic_system("bench_coupled", path="coupled", stop=args.coupled_s, step=1e-3,
                           **common), 1e-3, args.coupled_s)  # fmt: skip
        for step in (1e-2, 5e-3, 1e-3):
            runs[f"EDWL {step * 1e3:g} ms"] = measure(
                traffic_system("bench_edwl", path="edwl", stop=args.edwl_s, step=step, **common),
                step, args.edwl_s)  # fmt: skip
    lines = ["traffic-bridge benchmark: busy traffic (rho = 0.30, seed 1) on the 5-span bridge, "
             f"slots {slots}; this 2-core machine, shared", ""]  # fmt: skip
    for name, m in runs.items():
        lines += report(name, m) + [""]
    coupled = runs["coupled 1 ms"]["stepping"] / runs["coupled 1 ms"]["stop"]
    for name in ("EDWL 10 ms", "EDWL 5 ms", "EDWL 1 ms"):
        edwl = runs[name]["stepping"] / runs[name]["stop"]
        lines.append(f"speed-up of {name} over coupled (stepping, per simulated s): "
                     f"{coupled / edwl:.1f}")  # fmt: skip
    publish(lines, OUT)


if __name__ == "__main__":
    main()
