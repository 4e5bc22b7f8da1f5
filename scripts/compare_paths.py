"""The three traffic-bridge paths against each other: is the study's fleet path exact?

    python scripts/compare_paths.py                  # everything (about an hour on 2 cores)
    python scripts/compare_paths.py --part single    # single vehicles only
    python scripts/compare_paths.py --part traffic   # CA traffic at class D only
    python scripts/compare_paths.py --part cost      # wall time of a study case per step
    python scripts/compare_paths.py --types 1 --classes E --speeds 33 --fleet-steps 5 2

The reference is the fully coupled path (``coupled``: one vehicle FMU per slot, the Road FMU,
the Bridge FMU, the deck's motion fed back, at 1 ms). Against it:

- ``fleet``: the WheelLoads FMU drives every vehicle itself (sub-steps of 1 ms) and takes the
  bridge's deck motion under each wheel back, at communication steps of 5, 2.5, 2 and 1 ms;
- ``edwl``: the same WheelLoads without the feedback (the one-way equivalent dynamic wheel
  loads), at 5 ms.

Parts:

1. ``single``: one vehicle (truck, light truck, sedan) in lane 1 from 150 m before the deck
   (the traffic zone's start) until it has left, on class A, C, D and E roads (road seed 7,
   tyre seed 3) at the CA's node speeds 22.5 and 30 m/s, off them at 25 and 33 m/s, and slow
   at 15 m/s. Per span: Rd = max |w_mid|, Rs = max |w_mid_static|, IM (by
   ``orchestrator.studies.impact``, as the study has them); the error of Rd relative to the
   coupled run and the difference of IM. Criteria: |ΔRd| ≤ 1 % and |ΔIM| ≤ 0.01 on every span.
2. ``traffic``: two-lane CA traffic at ρ = 0.15 for 40 s (the study's case) on a class-D road,
   replicates 0, 1, 2 with the study's seeds for their traffic, road phases and trucks
   (``CaseSpec.seeds``), through every path. Criterion: the difference of the mean IM over the
   seeds (fleet minus coupled, governing span) inside the seeds' spread (the standard deviation
   of the coupled IM over the seeds); the per-seed differences are shown as well.
3. ``cost``: the wall time of one study case (``run_case``: year 20, α = 5 %, ρ = 0.15,
   replicate 0, 40 s of traffic) on the fleet path at each communication step.

Each run is kept under build/compare_paths/<digest>/ (the digest covers the model sources and
parameter sets, so a changed model runs again): an interrupted comparison resumes. Results:
benchmarks/results/compare_paths/{single.csv, traffic.csv, cost.csv, compare_paths.json,
compare_paths.txt} (the printed tables; ``compare_paths_<part>.txt`` for one ``--part``).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import sys
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.paths import CACHE, PACKAGE_ROOT
from orchestrator.simulate import simulate
from orchestrator.studies import cases
from orchestrator.studies.grid import CaseSpec
from orchestrator.studies.impact import response_summary, span_impacts
from orchestrator.studies.systems import (
    TRAFFIC_ZONE,
    convoy_traffic_system,
    traffic_record_patterns,
    traffic_system,
)

OUT = PACKAGE_ROOT / "benchmarks" / "results" / "compare_paths"
RUNS = CACHE / "compare_paths"
CLASSES = {"A": 1, "B": 2, "C": 3, "D": 4, "E": 5}
VEHICLES = {1: "truck", 2: "light truck", 3: "sedan"}
#: single vehicles
SINGLE_TYPES = (1, 2, 3)
SINGLE_CLASSES = ("A", "C", "D", "E")
SINGLE_SPEEDS = (15.0, 22.5, 25.0, 30.0, 33.0)  # m/s: CA nodes 22.5, 30; off them 25, 33; slow 15
ROAD_SEED, TYRE_SEED, LANE = 7, 3, 1
APPROACH = -TRAFFIC_ZONE[0]  # m before the deck: where the traffic zone starts
PAST_END = 370.0  # m: the front axle this far from the deck's start, every wheel has left
#: CA traffic
TRAFFIC_RHO, TRAFFIC_CLASS, TRAFFIC_SEEDS = 0.15, "D", (0, 1, 2)
#: the paths and steps compared (s); the first is the reference
COUPLED_STEP = cases.STEP_COUPLED
FLEET_STEPS = (5e-3, 2.5e-3, 2e-3, 1e-3)
EDWL_STEP = 5e-3
#: criteria of the single-vehicle check
RD_TOLERANCE, IM_TOLERANCE = 0.01, 0.01


@dataclass(frozen=True)
class Run:
    """One run to make: a path at a step, on a single vehicle's or a traffic case."""

    kind: str  # "single" | "traffic"
    path: str  # "coupled" | "fleet" | "edwl"
    step: float  # s
    vtype: int = 0  # single: 1 truck, 2 light truck, 3 sedan
    speed: float = 0.0  # single: m/s
    road_class: str = ""  # "A" ... "E"
    seed: int = 0  # traffic: the replicate

    @property
    def key(self) -> str:
        where = (f"t{self.vtype}-v{self.speed:g}" if self.kind == "single"
                 else f"r{TRAFFIC_RHO:g}-s{self.seed}")  # fmt: skip
        return f"{self.kind}-{where}-{self.road_class}-{self.path}-{self.step * 1e3:g}ms"

    @property
    def reference(self) -> Run:
        """The coupled run of the same case."""
        return Run(self.kind, "coupled", COUPLED_STEP, self.vtype, self.speed, self.road_class,
                   self.seed)  # fmt: skip


def model_digest() -> str:
    """Hash of what a run's numbers depend on: the FMU sources, parameter sets, systems."""
    files = sorted(
        [*PACKAGE_ROOT.glob("fmus/**/*.py"), *PACKAGE_ROOT.glob("fmus/**/*.c"),
         *PACKAGE_ROOT.glob("ssp/params/*.ssv"), *PACKAGE_ROOT.glob("orchestrator/*.py"),
         *PACKAGE_ROOT.glob("orchestrator/studies/*.py")]
    )  # fmt: skip
    h = hashlib.sha256()
    for f in files:
        h.update(f.relative_to(PACKAGE_ROOT).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:12]


def road_of(road_class: str, road_seed: int) -> dict[str, Any]:
    """Road FMU parameters: the study's road (``cases.road_parameters``) at a given class."""
    return {**cases.road_parameters(road_seed), "roughness_mode": 3,
            "class_given": CLASSES[road_class]}  # fmt: skip


def builder_of(run: Run) -> Any:
    """The system of a run (its FMUs built on the way)."""
    name = run.key.replace(".", "_")
    if run.kind == "single":
        stop = (APPROACH + PAST_END) / run.speed
        convoy = [(run.vtype, LANE, run.speed, -APPROACH)]
        return convoy_traffic_system(name, convoy, path=run.path,
                                     road=road_of(run.road_class, ROAD_SEED), stop=stop,
                                     step=run.step, tyre_seed=TYRE_SEED)  # fmt: skip
    seeds = CaseSpec(1, 0.0, TRAFFIC_RHO, run.seed).seeds()  # the study's seeds of replicate
    return traffic_system(name, rho=TRAFFIC_RHO, seed=seeds["traffic"], path=run.path,
                          road=road_of(run.road_class, seeds["road"]), stop=cases.DURATION,
                          step=run.step, tyre_seed=seeds["tyre"])  # fmt: skip


def execute(run: Run) -> dict[str, Any]:
    """Make one run: the response summary (``impact.response_summary``) and its wall time."""
    builder = builder_of(run)
    result = simulate(builder, traffic_record_patterns(), step=run.step)
    w = result.stack("bridge.span[{}].w_mid")
    ws = result.stack("bridge_static.span[{}].w_mid_static")
    return {"run": asdict(run), "summary": response_summary(w, ws, result.times),
            "wall_s": result.wall_time_s}  # fmt: skip


def _execute_kept(item: tuple[Run, Path]) -> dict[str, Any]:
    run, folder = item
    kept = folder / f"{run.key}.json"
    if kept.is_file():
        return json.loads(kept.read_text())
    out = execute(run)
    kept.parent.mkdir(parents=True, exist_ok=True)
    partial = kept.with_suffix(".tmp")
    partial.write_text(json.dumps(out))
    partial.replace(kept)
    print(f"  {run.key}: {out['wall_s']:.1f} s", flush=True)
    return out


def execute_all(runs: Sequence[Run], jobs: int) -> dict[str, dict[str, Any]]:
    """Every run (kept ones read back), by key; ``jobs`` worker processes."""
    folder = RUNS / model_digest()
    todo = [r for r in runs if not (folder / f"{r.key}.json").is_file()]
    print(f"{len(runs)} runs, {len(runs) - len(todo)} kept in {folder}", flush=True)
    items = [(r, folder) for r in runs]
    if jobs > 1 and todo:
        for run in todo:
            builder_of(run)  # every FMU built here, before the workers look for them
        with ProcessPoolExecutor(jobs) as pool:
            results = list(pool.map(_execute_kept, items))
    else:
        results = [_execute_kept(item) for item in items]
    return {r.key: res for r, res in zip(runs, results, strict=True)}


# ------------------------------------------------------------------ comparison
def impacts(summary: dict[str, float]) -> tuple[dict[int, Any], int]:
    """Per span (1-based) its ``impact.SpanImpact``, and the governing span."""
    spans, governing = span_impacts(summary)
    return {s.span: s for s in spans}, governing


def compare(run: Run, done: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """One row: a run against its coupled reference, per span and at the governing span."""
    ours, gov_ours = impacts(done[run.key]["summary"])
    ref, governing = impacts(done[run.reference.key]["summary"])
    rd_err = {j: ours[j].rd / ref[j].rd - 1.0 for j in ref}
    im_err = {j: ours[j].im - ref[j].im for j in ref}
    row: dict[str, Any] = {
        "vehicle": VEHICLES.get(run.vtype, ""), "road_class": run.road_class,
        "speed_m_s": run.speed if run.kind == "single" else "", "seed": run.seed,
        "path": run.path, "step_ms": run.step * 1e3,
        "governing_span": governing, "governing_span_own": gov_ours,
        "rd_err_max": max(abs(e) for e in rd_err.values()),
        "im_err_max": max(abs(e) for e in im_err.values()),
        "rd_err_governing": rd_err[governing], "im_err_governing": im_err[governing],
        "im_governing": ours[governing].im, "im_governing_ref": ref[governing].im,
        "wall_s": done[run.key]["wall_s"], "wall_s_ref": done[run.reference.key]["wall_s"],
    }  # fmt: skip
    for j in ref:
        row[f"rd_err[{j}]"] = rd_err[j]
        row[f"im[{j}]"] = ours[j].im
        row[f"im_ref[{j}]"] = ref[j].im
    row["passes"] = bool(row["rd_err_max"] <= RD_TOLERANCE and row["im_err_max"] <= IM_TOLERANCE)
    return row


def single_runs(types: Iterable[int], classes: Iterable[str], speeds: Iterable[float],
                fleet_steps: Iterable[float]) -> list[Run]:  # fmt: skip
    """The runs of part 1 (the references first)."""
    out = []
    for vtype in types:
        for road_class in classes:
            for speed in speeds:
                case = dict(vtype=vtype, speed=speed, road_class=road_class)
                out.append(Run("single", "coupled", COUPLED_STEP, **case))
                out += [Run("single", "fleet", s, **case) for s in fleet_steps]
                out.append(Run("single", "edwl", EDWL_STEP, **case))
    return out


def traffic_runs(seeds: Iterable[int], fleet_steps: Iterable[float]) -> list[Run]:
    """The runs of part 2 (the references first)."""
    out = []
    for seed in seeds:
        case = dict(road_class=TRAFFIC_CLASS, seed=seed)
        out.append(Run("traffic", "coupled", COUPLED_STEP, **case))
        out += [Run("traffic", "fleet", s, **case) for s in fleet_steps]
        out.append(Run("traffic", "edwl", EDWL_STEP, **case))
    return out


def label(row: dict[str, Any]) -> str:
    return f"{row['path']} {row['step_ms']:g} ms"


def single_table(rows: list[dict[str, Any]]) -> list[str]:
    """Per path and step and vehicle: the worst case over classes and speeds."""
    lines = [f"Single vehicles (lane {LANE}, road seed {ROAD_SEED}, tyre seed {TYRE_SEED}), "
             f"against coupled at {COUPLED_STEP * 1e3:g} ms; worst case over classes and "
             "speeds; criteria |dRd| <= 1 % and |dIM| <= 0.01 on every span", "",
             f"{'path, step':<16}{'vehicle':<13}{'max |dRd|':>10}{'gov. |dRd|':>11}"
             f"{'max |dIM|':>10}{'passes':>9}   worst case (class, m/s, span)"]  # fmt: skip
    keys = dict.fromkeys((label(r), r["vehicle"]) for r in rows)
    for step_label, vehicle in keys:
        sub = [r for r in rows if label(r) == step_label and r["vehicle"] == vehicle]
        worst = max(sub, key=lambda r: max(r["rd_err_max"] / RD_TOLERANCE,
                                           r["im_err_max"] / IM_TOLERANCE))  # fmt: skip
        spans = [int(k[7:-1]) for k in worst if k.startswith("rd_err[")]
        span = max(spans, key=lambda j: abs(worst[f"im[{j}]"] - worst[f"im_ref[{j}]"]))
        gov = max(abs(r["rd_err_governing"]) for r in sub)
        lines.append(
            f"{step_label:<16}{vehicle:<13}{max(r['rd_err_max'] for r in sub):>10.2%}"
            f"{gov:>11.2%}{max(r['im_err_max'] for r in sub):>10.4f}"
            f"{sum(r['passes'] for r in sub):>5}/{len(sub):<3}"
            f"   {worst['road_class']}, {worst['speed_m_s']:g}, span {span}: IM "
            f"{worst[f'im[{span}]']:.3f} vs {worst[f'im_ref[{span}]']:.3f}"
        )
    return lines


def class_table(rows: list[dict[str, Any]]) -> list[str]:
    """Per path and step and vehicle, per road class: worst |dRd| / worst |dIM| over speeds."""
    classes = list(dict.fromkeys(r["road_class"] for r in rows))
    lines = [
        "",
        "The same by road class: max |dRd| over spans and speeds / max |dIM|",
        "",
        f"{'path, step':<16}{'vehicle':<13}" + "".join(f"{c:>18}" for c in classes),
    ]
    for step_label, vehicle in dict.fromkeys((label(r), r["vehicle"]) for r in rows):
        cells = []
        for c in classes:
            sub = [r for r in rows if label(r) == step_label and r["vehicle"] == vehicle
                   and r["road_class"] == c]  # fmt: skip
            rd = max(r["rd_err_max"] for r in sub)
            im = max(r["im_err_max"] for r in sub)
            cells.append(f"{rd:>9.2%} / {im:.3f}")
        lines.append(f"{step_label:<16}{vehicle:<13}" + "".join(f"{c:>18}" for c in cells))
    return lines


def traffic_summary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per path and step: mean IM over the seeds (governing span) against coupled's."""
    out = []
    for step_label in dict.fromkeys(label(r) for r in rows):
        sub = [r for r in rows if label(r) == step_label]
        ours = np.array([r["im_governing"] for r in sub])
        ref = np.array([r["im_governing_ref"] for r in sub])
        spread = float(np.std(ref, ddof=1)) if ref.size > 1 else float("nan")
        diff = float(ours.mean() - ref.mean())
        out.append({
            "path": sub[0]["path"], "step_ms": sub[0]["step_ms"], "n_seeds": len(sub),
            "im_mean": float(ours.mean()), "im_mean_coupled": float(ref.mean()),
            "im_std_coupled": spread, "mean_difference": diff,
            "inside_spread": bool(abs(diff) < spread),
            "max_seed_im_difference": float(np.max(np.abs(ours - ref))),
            "max_rd_err": max(r["rd_err_max"] for r in sub),
            "max_im_err_any_span": max(r["im_err_max"] for r in sub),
            "wall_s_mean": float(np.mean([r["wall_s"] for r in sub])),
            "wall_s_mean_coupled": float(np.mean([r["wall_s_ref"] for r in sub])),
        })  # fmt: skip
    return out


def traffic_table(summary: list[dict[str, Any]], rows: list[dict[str, Any]]) -> list[str]:
    seeds = sorted({r["seed"] for r in rows})
    lines = [f"CA traffic, rho = {TRAFFIC_RHO:g}, {cases.DURATION:g} s, class {TRAFFIC_CLASS} "
             f"road, replicates {seeds} (the study's seeds); IM of the governing span (largest "
             "Rs); criterion |mean difference| < std of coupled over the seeds", "",
             f"{'path, step':<16}{'mean IM':>9}{'coupled':>9}{'std':>8}{'diff':>9}{'inside':>8}"
             f"{'seed |dIM|':>11}{'max |dRd|':>10}{'any |dIM|':>10}{'wall s':>8}"]  # fmt: skip
    for s in summary:
        lines.append(
            f"{s['path'] + ' ' + format(s['step_ms'], 'g') + ' ms':<16}{s['im_mean']:>9.4f}"
            f"{s['im_mean_coupled']:>9.4f}{s['im_std_coupled']:>8.4f}{s['mean_difference']:>+9.4f}"
            f"{'yes' if s['inside_spread'] else 'NO':>8}{s['max_seed_im_difference']:>11.4f}"
            f"{s['max_rd_err']:>10.2%}{s['max_im_err_any_span']:>10.4f}{s['wall_s_mean']:>8.1f}"
        )
    lines.append(f"{'coupled 1 ms':<16}{'':>72}{summary[0]['wall_s_mean_coupled']:>8.1f}")
    return lines


def step_verdict(rows: list[dict[str, Any]]) -> list[str]:
    """The largest fleet step at which every single-vehicle case passes, all and per type."""
    fleet = [r for r in rows if r["path"] == "fleet"]
    steps = sorted({r["step_ms"] for r in fleet}, reverse=True)
    lines = [""]
    for vehicles in (None, *dict.fromkeys(r["vehicle"] for r in fleet)):
        sub = [r for r in fleet if vehicles is None or r["vehicle"] == vehicles]
        ok = [s for s in steps if all(r["passes"] for r in sub if r["step_ms"] == s)]
        who = "every vehicle" if vehicles is None else vehicles
        best = f"{ok[0]:g} ms" if ok else "none of the steps tried"
        lines.append(f"largest fleet step meeting every criterion, {who}: {best}")
    return lines


def cost(steps: Iterable[float], workdir: Path) -> list[dict[str, Any]]:
    """Wall time of one study case (run_case) on the fleet path at each step (FMUs built first)."""
    spec = dict(year=20, alpha=0.05, rho=0.15, seed=0)
    cases.run_case(CaseSpec(**spec, options={"duration": 0.1}), workdir)  # builds the FMUs
    out = []
    for step in steps:
        started = time.perf_counter()
        result = cases.run_case(CaseSpec(**spec, options={"step": step}), workdir)
        wall = time.perf_counter() - started
        spans, governing = span_impacts(result)
        im = next(s.im for s in spans if s.span == governing)
        out.append({"step_ms": step * 1e3, "wall_s": wall, "im_governing": im,
                    "road_class": result["road.class"]})  # fmt: skip
        print(f"  run_case at {step * 1e3:g} ms: {wall:.1f} s (IM {im:.4f})", flush=True)
    return out


def cost_table(rows: list[dict[str, Any]]) -> list[str]:
    lines = [f"Cost: run_case(year 20, alpha 5 %, rho 0.15, replicate 0), {cases.DURATION:g} s "
             "of traffic, fleet path, whole run on this shared 2-core machine", "",
             f"{'step':>8}{'wall s':>9}{'x 5 ms':>8}{'IM gov.':>9}"]  # fmt: skip
    base = next((r["wall_s"] for r in rows if r["step_ms"] == 5.0), rows[0]["wall_s"])
    for r in rows:
        lines.append(f"{r['step_ms']:>5g} ms{r['wall_s']:>9.1f}{r['wall_s'] / base:>8.2f}"
                     f"{r['im_governing']:>9.4f}")  # fmt: skip
    return lines


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    if not rows:
        return
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--part", choices=("single", "traffic", "cost", "all"), default="all")
    p.add_argument("--types", type=int, nargs="+", default=SINGLE_TYPES)
    p.add_argument("--classes", nargs="+", default=SINGLE_CLASSES, choices=sorted(CLASSES))
    p.add_argument("--speeds", type=float, nargs="+", default=SINGLE_SPEEDS, help="m/s")
    p.add_argument("--seeds", type=int, nargs="+", default=TRAFFIC_SEEDS)
    p.add_argument("--fleet-steps", type=float, nargs="+", default=[s * 1e3 for s in FLEET_STEPS],
                   help="communication steps of the fleet path, ms")  # fmt: skip
    p.add_argument("--jobs", type=int, default=1, help="worker processes")
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    fleet_steps = [s * 1e-3 for s in args.fleet_steps]
    args.out.mkdir(parents=True, exist_ok=True)
    report: dict[str, Any] = {"digest": model_digest(), "criteria": {
        "rd": RD_TOLERANCE, "im": IM_TOLERANCE}}  # fmt: skip
    lines: list[str] = []
    parts = ("single", "traffic", "cost") if args.part == "all" else (args.part,)
    if "single" in parts:
        runs = single_runs(args.types, args.classes, args.speeds, fleet_steps)
        done = execute_all(runs, args.jobs)
        rows = [compare(r, done) for r in runs if r.path != "coupled"]
        report["single"] = rows
        write_csv(args.out / "single.csv", rows)
        lines += single_table(rows) + class_table(rows) + step_verdict(rows) + [""]
    if "traffic" in parts:
        runs = traffic_runs(args.seeds, fleet_steps)
        done = execute_all(runs, args.jobs)
        rows = [compare(r, done) for r in runs if r.path != "coupled"]
        summary = traffic_summary(rows)
        report["traffic"], report["traffic_summary"] = rows, summary
        write_csv(args.out / "traffic.csv", rows)
        lines += traffic_table(summary, rows) + [""]
    if "cost" in parts:
        rows = cost(fleet_steps, RUNS / "cost")
        report["cost"] = rows
        write_csv(args.out / "cost.csv", rows)
        lines += cost_table(rows) + [""]
    (args.out / "compare_paths.json").write_text(json.dumps(report, indent=1) + "\n")
    text = "\n".join([f"python scripts/compare_paths.py {' '.join(sys.argv[1:])}".rstrip(),
                      f"model digest {report['digest']}", "", *lines])  # fmt: skip
    (args.out / f"compare_paths{'' if args.part == 'all' else '_' + args.part}.txt").write_text(
        text + "\n"
    )
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
