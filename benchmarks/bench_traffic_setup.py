"""Cost of a study case's traffic set-up, before and after a change: automaton, warm-up, slots.

Every case of the study warms the automaton up twice: in the orchestrator (``traffic_slots``:
``slot_demand`` samples the run every 0.01 s; ``_traffic_start`` the t = 0 loads) and in its
Traffic FMU. Measured on the paper's road with the calibrated rules
(ssp/params/traffic_paper.ssv, 2 x 315 cells, warm-up 6300 steps), rho = 0.15, the case length
``cases.DURATION`` = 40 s:

- CA step: one ``ca.step`` on the warmed-up road, us; in the after tree also its numpy
  reference (``compiled=False``) and the step within a warm-up (``ca.run`` of 6300 steps);
- warm-up: ``CASource`` from scratch (start state and 6300 steps), ms;
- slot_demand: ``slot_demand(cfg, 40, 0.01)`` as ``traffic_slots`` calls it, with the warm-up
  (a case's first call) and with it already kept in the process (``model._WARM``), ms;
- system build: ``orchestrator.studies.systems.traffic_system`` of a fleet-path case (sizes
  the slots, the t = 0 deck loads; the FMUs already built), ms;
- FMU initialisation: the Traffic FMU of that system through fmpy, instantiated and
  initialised with the case's parameters (its own warm-up), ms.

"Before" and "after" are measured side by side in one run: the sources (fmus/, orchestrator/,
ssp/) of ``--before`` (a git revision, default where this branch left ``main``) and of the
working tree are copied into a temporary folder each and measured in alternating child
processes, ``--rounds`` rounds. Each measurement uses a traffic seed of its own (the system
builds one seed, for their FMUs, with the kept warm-ups let go), so that no warm-up is reused
where a case would not reuse one. Times are CPU time of the measuring
process (``time.process_time``; the machine is shared), the best of ``--repeats`` in each
round, the best over the rounds. Prints a table and writes benchmarks/results/traffic_setup.txt.
It asserts nothing.

    .venv/bin/python benchmarks/bench_traffic_setup.py [--before REV] [--rounds 2]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from source_trees import before_after_parser, before_after_trees, merge_best, run_child

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "results" / "traffic_setup.txt"
RHO = 0.15
SAMPLE = 0.01  # s, traffic_slots' sampling
PACKAGES = ("fmus", "orchestrator", "ssp")


# ------------------------------------------------------------------ parent: trees and rounds
def run_worker(tree: Path, work: Path, round_: int, repeats: int) -> dict[str, float]:
    out = work / f"{tree.name}-{round_}.json"
    args = ["--worker", str(tree), "--work", str(work), "--json", str(out), "--round",
            str(round_), "--repeats", str(repeats)]  # fmt: skip
    return run_child(__file__, tree, out, args, {"VBI_CACHE": str(work / f"cache-{tree.name}")})


ROWS = [
    ("CA step (ca.step), us", "ca_step", 1e6),
    ("CA step, numpy reference, us", "ca_step_numpy", 1e6),
    ("CA step within a warm-up (ca.run), us", "ca_run_step", 1e6),
    ("warm-up, 6300 steps (CASource), ms", "warm_up", 1e3),
    ("slot_demand 40 s at 0.01 s, with warm-up, ms", "slot_demand", 1e3),
    ("slot_demand, warm-up kept, ms", "slot_demand_kept", 1e3),
    ("traffic_system build (fleet case), ms", "system", 1e3),
    ("Traffic FMU instantiate + initialise, ms", "fmu_init", 1e3),
]


def table(results: dict[str, dict[str, float]], meta: dict[str, Any]) -> list[str]:
    before, after = results["before"], results["after"]
    lines = [
        "Traffic set-up of one study case: the automaton, its warm-up, the slot sizing",
        f"before: {meta['before']}; after: the working tree on {meta['after']}",
        f"paper's road (traffic_paper.ssv, 2 x 315 cells), rho = {RHO}, case of "
        f"{meta['duration']:g} s; CPU time (time.process_time), best of {meta['repeats']} in "
        f"each of {meta['rounds']} alternating rounds; {os.cpu_count()} cores, shared",
        "",
        f"{'':48s} {'before':>10s} {'after':>10s} {'ratio':>7s}",
    ]
    for label, key, scale in ROWS:
        b, a = before.get(key, math.nan) * scale, after.get(key, math.nan) * scale
        ratio = f"{b / a:6.1f}x" if math.isfinite(a) and math.isfinite(b) and a > 0 else ""
        lines.append(f"{label:48s} {b:10.1f} {a:10.1f} {ratio:>7s}")
    lines += [
        "",
        f"vehicles on the road: {meta['vehicles']}; slots (heavy, light, car) of the case: "
        f"before {meta['slots_before']}, after {meta['slots_after']}",
        "numpy reference and ca.run: after only (the before tree steps in numpy)",
    ]
    return lines


def main() -> None:
    parser = before_after_parser(__doc__.splitlines()[0], rounds=2, repeats=3)
    parser.add_argument("--round", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args)
        return
    with before_after_trees(args.before, PACKAGES, "bench_traffic_setup_") as made:
        work, trees, full, head = made
        results: dict[str, dict[str, float]] = {"before": {}, "after": {}}
        info: dict[str, dict[str, Any]] = {}
        for round_ in range(args.rounds):
            for label, tree in trees.items():
                got = run_worker(tree, work, round_, args.repeats)
                info[label] = got.pop("info")
                merge_best(results[label], got)
    meta = {
        "before": full[:12],
        "after": head,
        "repeats": args.repeats,
        "rounds": args.rounds,
        "duration": info["after"]["duration"],
        "vehicles": info["after"]["vehicles"],
        "slots_before": info["before"]["slots"],
        "slots_after": info["after"]["slots"],
    }
    sys.path.insert(0, str(REPO / "benchmarks"))
    from results_file import publish

    publish(table(results, meta), OUT)


# ------------------------------------------------------------------ worker: one tree
def best(call: Any, repeats: int) -> float:
    """Best CPU time (s) of ``call(k)`` over ``repeats`` calls, k = 0, 1, ..."""
    times = []
    for k in range(repeats):
        t0 = time.process_time()
        call(k)
        times.append(time.process_time() - t0)
    return min(times)


def worker(args: argparse.Namespace) -> None:
    tree = Path(args.worker)
    sys.path.insert(0, str(tree))
    import numpy as np
    from fmpy import extract, simulate_fmu

    from fmus.traffic import ca
    from fmus.traffic import model as traffic_model
    from fmus.traffic.model import CASource, TrafficConfig, slot_demand
    from orchestrator.studies import systems
    from orchestrator.studies.cases import DURATION, STEP_FLEET, road_parameters

    if not Path(traffic_model.__file__).resolve().is_relative_to(tree.resolve()):
        raise RuntimeError(f"{traffic_model.__file__} is not in the tree {tree}")
    repeats = args.repeats
    # a seed of its own for every measurement, round and tree
    seeds = iter(range(1000 + 100 * args.round, 1100 + 100 * args.round))

    def config(seed: int) -> TrafficConfig:
        parameters = systems.traffic_parameters(RHO, seed, systems.TRAFFIC_ZONE)
        return TrafficConfig.from_parameters(dict(parameters))

    out: dict[str, Any] = {}
    cfg = config(next(seeds))
    params = cfg.ca_params()
    rng = np.random.default_rng(cfg.seed)
    state = ca.init_ring(params, cfg.occupancy, rng)
    for _ in range(500):
        ca.step(state, params, rng)
    steps = 1000

    def ca_steps(_: int, **kw: Any) -> None:
        for _ in range(steps):
            ca.step(state, params, rng, **kw)

    out["ca_step"] = best(ca_steps, repeats) / steps
    if hasattr(ca, "run"):
        out["ca_step_numpy"] = best(lambda k: ca_steps(k, compiled=False), repeats) / steps
        out["ca_run_step"] = (
            best(lambda k: ca.run(state, params, rng, cfg.warmup_steps), repeats) / cfg.warmup_steps
        )

    def fresh(call: Any) -> Any:
        def measured(_: int) -> None:
            traffic_model._WARM.clear()
            call(config(next(seeds)))

        return measured

    out["warm_up"] = best(fresh(CASource), repeats)
    out["slot_demand"] = best(fresh(lambda c: slot_demand(c, DURATION, SAMPLE)), repeats)
    kept = config(next(seeds))
    slot_demand(kept, 1.0, SAMPLE)  # keeps its warm-up
    out["slot_demand_kept"] = best(lambda _: slot_demand(kept, DURATION, SAMPLE), repeats)

    road = road_parameters(1)
    built: dict[str, Any] = {}

    def system(seed: int) -> Any:
        return systems.traffic_system("bench", rho=RHO, seed=seed, path="fleet", road=road,
                                      stop=DURATION, step=STEP_FLEET)  # fmt: skip

    # one seed, so that every build finds its FMUs (the first call builds them, not timed);
    # the kept warm-up is let go before each build
    seed = next(seeds)
    builder = system(seed)

    def build(_: int) -> None:
        traffic_model._WARM.clear()
        built["last"] = system(seed)

    out["system"] = best(build, repeats)
    traffic = builder.components["traffic"]
    unzipped = extract(str(traffic.source_path), unzipdir=str(Path(args.work) / f"fmu-{tree.name}"))

    def fmu_init(_: int) -> None:
        values = {**traffic.parameters, "seed": next(seeds)}
        simulate_fmu(unzipped, start_values=values, stop_time=STEP_FLEET, step_size=STEP_FLEET,
                     output=["n_in_zone"])  # fmt: skip

    out["fmu_init"] = best(fmu_init, repeats)
    slots = builder._variants[traffic.source]["structure"]
    out["info"] = {
        "duration": DURATION,
        "vehicles": state.n,
        "slots": [slots[k] for k in ("n_slots_heavy", "n_slots_light", "n_slots_car")],
    }
    Path(args.json).write_text(json.dumps(out))


if __name__ == "__main__":
    main()
