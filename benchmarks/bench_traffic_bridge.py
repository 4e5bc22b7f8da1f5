"""Wall time per simulated second of busy traffic on the 5-span bridge, on the three paths.

Busy CA traffic (rho = 0.30, seed 1) on a class-D road through the master: the fully coupled
system (one vehicle FMU per slot, road, bridge, the static chain) at 1 ms; the fleet system
(WheelLoads driving every vehicle, fed back the deck under its wheels; bridge; static chain)
at 5, 2.5 and 2 ms; the one-way edwl system (the same without the feedback) at 5 ms. The
master's own clock of each instance (its inputs set, its step, its outputs read:
``CoSimulation.seconds``) splits the cost of a communication step by FMU; the rest is the
master's bookkeeping. Prints a table and writes benchmarks/results/traffic_bridge.txt. It
asserts nothing.

    .venv/bin/python benchmarks/bench_traffic_bridge.py [--coupled-s 5] [--fleet-s 20]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from results_file import publish  # noqa: E402

from orchestrator.master import CoSimulation, MasterOptions  # noqa: E402
from orchestrator.studies.systems import (  # noqa: E402
    traffic_parameters,
    traffic_slots,
    traffic_system,
)

OUT = REPO / "benchmarks" / "results" / "traffic_bridge.txt"
ROAD = {"seed": 1, "roughness_mode": 3, "class_given": 4}  # class D
RHO, SEED = 0.30, 1


def measure(builder, step: float, stop: float) -> dict:
    """Initialisation and stepping wall times of one run, and each instance's share."""
    system = builder.system()
    sim = CoSimulation(system, MasterOptions(step=step, stop=stop))
    t0 = time.perf_counter()
    sim.instantiate()
    init = time.perf_counter() - t0
    before = sim.seconds
    n_steps = int(round(stop / step))
    t0 = time.perf_counter()
    for _ in range(n_steps):
        sim.step()
    stepping = time.perf_counter() - t0
    seconds = {name: spent - before[name] for name, spent in sim.seconds.items()}
    sim.close()
    models = {n: Path(c.source_path).stem.split("-")[0] for n, c in system.components.items()}
    per_kind: dict[str, list] = defaultdict(lambda: [0.0, 0])  # seconds, instances
    for inst, spent in seconds.items():
        key = models[inst] if inst.startswith("vehicle") else inst
        per_kind[key][0] += spent
        per_kind[key][1] += 1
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
    for key, (seconds, count) in sorted(m["per_kind"].items(), key=lambda kv: -kv[1][0]):
        us = seconds / m["steps"] * 1e6
        accounted += us
        lines.append(f"    {key:<14} x{count:<3} {us:8.0f} us  ({us / count:6.0f} us per FMU "
                     "step incl. its get/set)")  # fmt: skip
    lines.append(f"    {'master':<14}      {per_step - accounted:8.0f} us  (links, bookkeeping)")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--coupled-s", type=float, default=5.0, help="simulated s, coupled")
    parser.add_argument("--fleet-s", type=float, default=20.0, help="simulated s, fleet/edwl")
    args = parser.parse_args()
    stop = max(args.coupled_s, args.fleet_s)
    slots = traffic_slots(traffic_parameters(RHO, SEED), stop)
    common = dict(rho=RHO, seed=SEED, road=ROAD, n_slots=slots)
    runs = {}
    runs["coupled 1 ms"] = measure(
        traffic_system("bench_coupled", path="coupled", stop=args.coupled_s, step=1e-3,
                       **common), 1e-3, args.coupled_s)  # fmt: skip
    for path, step in (("fleet", 5e-3), ("fleet", 2.5e-3), ("fleet", 2e-3), ("edwl", 5e-3)):
        runs[f"{path} {step * 1e3:g} ms"] = measure(
            traffic_system(f"bench_{path}", path=path, stop=args.fleet_s, step=step, **common),
            step, args.fleet_s)  # fmt: skip
    lines = [f"traffic-bridge benchmark: busy traffic (rho = {RHO:g}, seed {SEED}) on the 5-span "
             f"bridge, class-D road, slots {slots}; this 2-core machine, shared", ""]  # fmt: skip
    for name, m in runs.items():
        lines += report(name, m) + [""]
    coupled = runs["coupled 1 ms"]["stepping"] / runs["coupled 1 ms"]["stop"]
    for name in list(runs)[1:]:
        ours = runs[name]["stepping"] / runs[name]["stop"]
        lines.append(f"speed-up of {name} over coupled (stepping, per simulated s): "
                     f"{coupled / ours:.1f}")  # fmt: skip
    publish(lines, OUT)


if __name__ == "__main__":
    main()
