"""Wall time of the study grid on the real case function, with 1 and with 2 workers.

Runs ``vbi study`` itself (the command a user types) over a grid — by default the paper's full
axes, service years 1–20 × α 0, 3, 5 % × ρ 0.07, 0.15, 0.30 × N seeds, the default (fleet)
path — once per worker count, each into a fresh study folder, so every run computes every case
and writes the tables and the report. The per-case options are the main job's
(``QUICK_GRID.options``) unless ``--option`` replaces them. From each run's files it reads the
sweep's wall time (study.json) and the case wall times (case files); prints them and writes
benchmarks/results/study_<tag>.txt and .json. It asserts nothing. For the sweep machinery
alone (synthetic cases), see bench_study_scaling.py.

    .venv/bin/python benchmarks/bench_study_full_grid.py [--tag full_grid] [--workers 1,2]
        [--years 1-20] [--alphas 0,0.03,0.05] [--rhos 0.07,0.15,0.30] [--seeds 1]
        [--option KEY=VALUE ...] [--keep DIR] [--report-only]
    .venv/bin/python benchmarks/bench_study_full_grid.py --folder DIR --workers 2 --seeds 5
        (only the summary of a study folder: finished, stopped, or resumed over several runs)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from results_file import publish  # noqa: E402

from orchestrator.studies.study import QUICK_GRID  # noqa: E402

RESULTS = REPO / "benchmarks" / "results"
VBI = REPO / ".venv" / "bin" / "vbi"


def run_once(workers: int, args: argparse.Namespace, root: Path) -> dict:
    """One ``vbi study`` of the whole grid on ``workers`` local Dask workers; its timings."""
    study = root / f"study-{workers}w"
    options = args.option or [f"{k}={json.dumps(v)}" for k, v in QUICK_GRID.options.items()]
    command = [str(VBI), "study", "--out", str(study), "--years", args.years,
               "--alphas", args.alphas, "--rhos", args.rhos, "--seeds", str(args.seeds),
               "--workers", str(workers), "--no-progress"]  # fmt: skip
    for option in options:
        command += ["--option", option]
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    load_before = os.getloadavg()[0]
    started = time.perf_counter()
    done = subprocess.run(command, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"bench: vbi study with {workers} workers failed:\n{done.stderr[-2000:]}")
    info = json.loads((study / "study.json").read_text())
    records = [json.loads(p.read_text()) for p in sorted((study / "cases").glob("*.json"))]
    case_times = [c["meta"]["wall_time_s"] for c in records if "wall_time_s" in c.get("meta", {})]
    sweep_s = sum(r["wall_time_s"] for r in info["runs"])
    return {
        "workers": workers,
        "command": " ".join(command),
        "grid": f"years {args.years} x alpha {args.alphas} x rho {args.rhos} x {args.seeds} seeds",
        "options": options,
        "cases": info["n_cases"],
        "failed": sum(len(r["failed"]) for r in info["runs"]),
        "wall_s": wall,
        "sweep_s": sweep_s,
        "rest_s": wall - sweep_s,
        "case_mean_s": sum(case_times) / len(case_times) if case_times else float("nan"),
        "case_sum_s": sum(case_times),
        "load_before": load_before,
    }


def n_cases_of_axes(args: argparse.Namespace) -> int:
    """How many cases the grid's axes name, as ``vbi study`` would run them."""
    from orchestrator.studies.study import parse_float_list, parse_int_list

    axes = (parse_int_list(args.years), parse_float_list(args.alphas), parse_float_list(args.rhos))
    return len(axes[0]) * len(axes[1]) * len(axes[2]) * args.seeds


def folder_run(study: Path, workers: int, total: int) -> list[str]:
    """What a study folder measured, finished or stopped, in one run or resumed over several.

    Each case file holds the case's wall time and its write time, so case i ran over
    [written_i - wall_i, written_i]; the sweep's wall time is the length of the union of
    those intervals (time with a case running: a pause between a stopped run and its resume
    is not counted, nor each run's start-up). Cases left are projected at the mean case time
    of their rho over the finished cases.
    """
    cells: dict[tuple[float, float], list[float]] = {}
    intervals = []
    for path in sorted((study / "cases").glob("*.json")):
        record = json.loads(path.read_text())
        key = (record["case"]["alpha"], record["case"]["rho"])
        wall = record["meta"]["wall_time_s"]
        cells.setdefault(key, []).append(wall)
        written = path.stat().st_mtime
        intervals.append((written - wall, written))
    spans: list[list[float]] = []
    for start, end in sorted(intervals):
        if spans and start <= spans[-1][1]:
            spans[-1][1] = max(spans[-1][1], end)
        else:
            spans.append([start, end])
    busy = sum(end - start for start, end in spans)
    done = sum(len(v) for v in cells.values())
    case_s = sum(sum(v) for v in cells.values())
    by_rho: dict[float, list[float]] = {}
    for (_, rho), times in cells.items():
        by_rho.setdefault(rho, []).extend(times)
    per_cell = total // max(len({a for a, _ in cells}) * len(by_rho), 1)
    left = sum(max(per_cell - len(cells.get((a, r), [])), 0) * sum(t) / len(t)
               for r, t in by_rho.items() for a in {a for a, _ in cells})  # fmt: skip
    lines = [f"study {study}: {done} of {total} cases finished on {workers} workers in "
             f"{len(spans)} run(s) of " + " + ".join(f"{e - s:.0f}" for s, e in spans)
             + f" s = {busy:.0f} s ({busy / 60:.1f} min) with a case running; the cases' own "
             f"times add up to {case_s:.0f} s, so the workers were busy "
             f"{100 * case_s / (workers * busy):.0f} % of it", "",
             f"{'alpha':>6} {'rho':>5} {'cases':>6} {'s/case':>7}"]  # fmt: skip
    for (a, r), times in sorted(cells.items()):
        lines.append(f"{a:6g} {r:5g} {len(times):6d} {sum(times) / len(times):7.1f}")
    # the study's own record of each run (study.json): the sweep's wall time, start-up and the
    # moments with no case running (between a case and the next) included
    runs = json.loads((study / "study.json").read_text()).get("runs", [])
    if runs:
        walls = " + ".join(f"{r['wall_time_s']:.1f}" for r in runs)
        total_s = sum(r["wall_time_s"] for r in runs)
        lines += ["", f"study.json: {len(runs)} run(s), sweep wall time {walls} s = "
                  f"{total_s:.1f} s ({total_s / 60:.1f} min)"]  # fmt: skip
    if done < total:
        lines += ["", f"the {total - done} cases left, at the mean s/case of their rho: about "
                  f"{left / workers:.0f} s more on {workers} workers; the whole grid about "
                  f"{(busy + left / workers) / 60:.0f} min"]  # fmt: skip
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tag", default="full_grid", help="results file benchmarks/results/study_TAG")
    p.add_argument("--seeds", type=int, default=1, help="Monte-Carlo replicates per case")
    p.add_argument("--years", default="1-20")
    p.add_argument("--alphas", default="0,0.03,0.05")
    p.add_argument("--rhos", default="0.07,0.15,0.30")
    p.add_argument("--workers", default="1,2")
    p.add_argument("--option", action="append", help="case option (default: the main job's)")
    p.add_argument("--keep", type=Path, default=None, help="keep the studies in this folder")
    p.add_argument(
        "--report-only", action="store_true", help="re-print the last results of this --tag"
    )
    p.add_argument(
        "--folder",
        type=Path,
        default=None,
        help="only summarise a study folder left by a finished, stopped or resumed run",
    )
    args = p.parse_args()
    out = RESULTS / f"study_{args.tag}"
    if args.folder is not None:
        workers = int(args.workers.split(",")[-1])
        total = n_cases_of_axes(args)
        publish(folder_run(args.folder, workers, total), out.with_name(out.name + "_folder.txt"))
        return
    if args.report_only:
        rows = json.loads(out.with_suffix(".json").read_text())
    else:
        rows = []
        with tempfile.TemporaryDirectory(prefix="vbi-bench-grid-") as tmp:
            root = args.keep or Path(tmp)
            for w in (int(x) for x in args.workers.split(",")):
                print(f"bench: grid on {w} worker(s) ...", flush=True)
                rows.append(run_once(w, args, root))
                print(f"  {rows[-1]['wall_s']:.0f} s", flush=True)
    base = rows[0]["wall_s"]
    lines = [
        f"study grid, real case function (fleet path): {rows[0]['cases']} cases "
        f"({rows[0]['grid']}), options {rows[0]['options']}; `vbi study` end to end "
        "(sweep, tables, report)",
        "",
        f"{'workers':>7} {'wall s':>8} {'sweep s':>8} {'tables+report s':>16}"
        f" {'s/case':>7} {'speed-up':>9} {'failed':>7}",
    ]
    for r in rows:
        r["speedup_vs_first"] = base / r["wall_s"]
        lines.append(
            f"{r['workers']:>7} {r['wall_s']:8.0f} {r['sweep_s']:8.0f} "
            f"{r['rest_s']:16.0f} {r['case_mean_s']:7.2f} {r['speedup_vs_first']:9.2f} "
            f"{r['failed']:>7}"
        )
    lines += [
        "",
        "s/case: mean wall time of one case inside its worker; speed-up: "
        "wall time of the first row / this row. 2 cores: 2 workers give at most 2x; load "
        "average before each run " + ", ".join(f"{r['load_before']:.2f}" for r in rows) + ".",
        "",
        "projected sweep of the paper's full grid (20 years x 3 alpha x 3 rho = 180 cases per "
        "seed) at this s/case: "
        + "; ".join(
            f"{r['workers']} worker(s): {180 * r['case_mean_s'] / r['workers'] / 3600:.2f} h per "
            f"seed, {900 * r['case_mean_s'] / r['workers'] / 3600:.1f} h for the default 5 seeds"
            for r in rows
        )
        + ".",
    ]
    text = "\n".join(lines)
    print(text)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".txt").write_text(text + "\n")
    out.with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
