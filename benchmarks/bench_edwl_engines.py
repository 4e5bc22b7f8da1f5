"""Cost of one EDWL database run: the direct engine against the FMUs through the master.

One single-vehicle run of each type (truck, light truck, sedan) on the study road's class-A
roughness, lane 1, at one speed of the database grid, 1 ms steps, the database's 150 m
approach, the truck over the 5-span bridge and the quarter cars over a rigid deck
(edwl.COUPLED_TYPES): exactly a case of the main job's database. Each case runs with both
engines (orchestrator.studies.edwl: "fmu" = the built FMUs stepped by orchestrator.master,
"direct" = the master's in-process engine, our FMUs' code called in this process), one after
the other in this process, so the ratio is measured on one machine under one load. The
largest difference of the dynamic wheel loads is printed beside the timing. Prints a table and
writes benchmarks/results/edwl_engines.txt. It asserts nothing.

    .venv/bin/python benchmarks/bench_edwl_engines.py [--speed 30] [--approach 150]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from results_file import publish  # noqa: E402

from fmus.wheelloads.model import TYPE_NAMES  # noqa: E402
from orchestrator.studies import edwl  # noqa: E402
from orchestrator.studies.cases import database_road  # noqa: E402
from orchestrator.studies.edwl_build import run_edwl_case  # noqa: E402
from orchestrator.studies.grid import QUICK_GRID, derive_seed  # noqa: E402

OUT = REPO / "benchmarks" / "results" / "edwl_engines.txt"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed", type=float, default=30.0, help="m/s")
    parser.add_argument("--approach", type=float, default=edwl.APPROACH, help="m")
    args = parser.parse_args()
    road = database_road(derive_seed(QUICK_GRID.study_seed, "road", {}))  # the main job's
    grid = edwl.DatabaseGrid(speeds=(args.speed,), lanes=(1,), tyre_seeds=(edwl.TYRE_SEEDS[0],),
                             approach=args.approach, smooth_types=())  # fmt: skip
    cases = grid.cases(road)
    lines = [
        f"EDWL database run, one vehicle at {args.speed:g} m/s (the truck over the 5-span "
        f"bridge, the quarter cars over a rigid deck), {args.approach:g} m approach, 1 ms steps, "
        "lane 1, study road (class A)",
        "engines run one after the other in one process; wall time of the whole run",
        "",
        f"{'vehicle':12s} {'steps':>7s} {'fmu (s)':>9s} {'direct (s)':>11s} {'fmu/direct':>11s}"
        f" {'ms/step fmu':>12s} {'ms/step direct':>15s} {'max |ddFz| / rms':>17s}",
    ]
    total = {"fmu": 0.0, "direct": 0.0}
    for case in cases:
        wall, result = {}, {}
        for engine in ("fmu", "direct"):
            started = time.perf_counter()
            result[engine] = run_edwl_case(dataclasses.replace(case, engine=engine))
            wall[engine] = time.perf_counter() - started
            total[engine] += wall[engine]
        steps = result["fmu"]["steps"]
        ref = result["fmu"]["dFz"]
        diff = np.max(np.abs(result["direct"]["dFz"] - ref)) / np.sqrt(np.mean(ref**2))
        name = TYPE_NAMES[case.vtype]
        lines.append(
            f"{name:12s} {steps:7d} {wall['fmu']:9.1f} {wall['direct']:11.1f} "
            f"{wall['fmu'] / wall['direct']:11.2f} {wall['fmu'] / steps * 1e3:12.3f} "
            f"{wall['direct'] / steps * 1e3:15.3f} {diff:17.1e}"
        )
        print(lines[-1], flush=True)
    lines += ["", f"all three: fmu {total['fmu']:.1f} s, direct {total['direct']:.1f} s, "
              f"ratio {total['fmu'] / total['direct']:.2f}"]  # fmt: skip
    publish(lines, OUT)


if __name__ == "__main__":
    main()
