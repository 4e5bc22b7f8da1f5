"""Calibrate the automaton's unstated parameters to the speeds of the paper's table 1.

Run from the repository root:

    python -m fmus.traffic.calibrate            # prints, writes ssp/params/traffic_paper.ssv
    python -m fmus.traffic.calibrate --dry-run  # prints only
    python -m fmus.traffic.calibrate --out DIR  # writes the parameter sets into DIR
    python -m fmus.traffic.calibrate --jobs 1   # one process (default: one per core)

What is calibrated, and why this way (results in docs/traffic.md, section 8):

- Data: table 1 of the paper, mean and standard deviation of the speeds on the bridge at
  occupancy 0.07, 0.15 and 0.30 (six numbers). Given by the paper and kept: two lanes, the
  1005 + 350 + 1005 m road of 7.5 m cells, one step = 1 s, the highest speed 5 cells/s =
  135 km/h, lambda1 = 0.2, lambda2 = 0.05, the mix 0.2 / 0.3 / 0.5, the warm-up of 10 x cells.
- Free (the paper does not state them), each over a range a traffic engineer would accept:
  the random slowing p (0.10-0.50, around the NaSch literature's 0.25 and 0.5), the speed
  limit of each type (heavy trucks 3-4 cells/s = 81-108 km/h, light trucks and buses 3-5,
  cars 4-5: never above the highway's 5), the lengths in cells with the gap of a standing
  queue (heavy 2-4 = 15-30 m, light 1-2, car 1 = 7.5 m), the lane-change probability
  (0.2-1.0) and the reading of "occupancy" (share of the cells covered, or vehicles per cell).
- Objective: J = sum over the six numbers of (relative residual / tolerance)^2, tolerance 5 %
  for a mean and 20 % for a standard deviation (the targets), so a number within its target
  adds at most 1. A number is the mean over the seeds (1-3; 1-6 in step 3) of the statistic of
  ``measure.bridge_speed_statistics`` (every vehicle on the bridge every second is a sample).
- Search, deterministic (no random choice beyond the automaton's seeds), coarse to fine:
  1. every structure (speed limits x lengths x occupancy reading, 96) at p = 0.15, 0.25, 0.35,
     0.45 with p_change 0.8, measured over 300 s after a 630-step warm-up;
  2. the best three structures, and the best one with cars at 5 cells/s if it is not among
     them, at p = best +-0.025, +-0.05 and p_change 0.2, 0.5, 0.8, 1.0, over 1800 s;
  3. the best three of step 2 and the best with cars at 5 cells/s, measured as the paper
     measures (6300-step warm-up) over 3600 s with the seeds 1-6; the best of them is the
     calibrated set, its numbers are the reported fit (the FMU's built-in defaults are
     measured alike, for comparison).
  The short warm-up of steps 1-2 changes the statistics by less than the seeds' spread
  (measured: docs/traffic.md, section 8).
- All runs are ``ensemble.Ensemble``: the automaton of ``ca.step``, draw for draw, for many
  rings at once; the rings are independent, so ensembles on several processes give the same
  numbers as one.
"""

from __future__ import annotations

import argparse
import itertools
import multiprocessing
import os
import sys
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from fmus.traffic import ensemble
from fmus.traffic.model import TrafficConfig

#: The paper's table 1: occupancy -> (mean speed, standard deviation), km/h. Calibration data.
TABLE1 = {0.07: (94.31, 15.58), 0.15: (85.56, 24.42), 0.30: (50.32, 39.76)}
RHOS = tuple(TABLE1)
#: targets: relative tolerance of a mean and of a standard deviation
TOL_MEAN, TOL_STD = 0.05, 0.20
SEEDS = (1, 2, 3)  # steps 1-2
FINAL_SEEDS = (1, 2, 3, 4, 5, 6)  # step 3: the reported fit
KMH = 3.6  # km/h per m/s

#: search space (cells/s, cells; docs/traffic.md gives the plausibility of each range)
VMAX = ((3, 3, 4), (3, 3, 5), (3, 4, 4), (3, 4, 5), (3, 5, 5), (4, 4, 4), (4, 4, 5), (4, 5, 5))
LENGTHS = ((2, 1, 1), (2, 2, 1), (3, 1, 1), (3, 2, 1), (4, 1, 1), (4, 2, 1))
OCCUPANCY_DEFINITIONS = ("cover", "vehicles")
P_RANGE = (0.10, 0.50)
P_COARSE = (0.15, 0.25, 0.35, 0.45)
P_FINE_OFFSETS = (-0.05, -0.025, 0.0, 0.025, 0.05)
P_CHANGE = (0.2, 0.5, 0.8, 1.0)
P_CHANGE_COARSE = 0.8
KEEP = 3  # structures refined in step 2, and finalists of step 3
BATCH = 16  # candidates per ensemble, each 3 occupancies x the seeds rings

REPO = Path(__file__).resolve().parents[2]
SSV_DIR = REPO / "ssp" / "params"
NAMES = ("heavy", "light", "car")


@dataclass(frozen=True)
class Measurement:
    """How a candidate is measured: warm-up (steps per cell of all lanes) and window (s)."""

    warmup_factor: float
    window: int


COARSE = Measurement(warmup_factor=1.0, window=300)
FINE = Measurement(warmup_factor=1.0, window=1800)
FINAL = Measurement(warmup_factor=10.0, window=3600)  # the paper's warm-up


@dataclass(frozen=True)
class Candidate:
    """One value of the free parameters (the others are the paper's or the FMU's defaults)."""

    vmax: tuple[int, int, int]
    lengths: tuple[int, int, int]
    occupancy_definition: str
    p_slow: float
    p_change: float

    @property
    def structure(self) -> tuple:
        return (self.vmax, self.lengths, self.occupancy_definition)

    def config(self, rho: float, seed: int, warmup_factor: float) -> TrafficConfig:
        return TrafficConfig(
            occupancy=rho,
            seed=seed,
            warmup_factor=warmup_factor,
            vmax=self.vmax,
            lengths=self.lengths,
            occupancy_definition=self.occupancy_definition,
            p_slow=self.p_slow,
            p_change=self.p_change,
        )

    def label(self) -> str:
        v = "/".join(str(x) for x in self.vmax)
        n = "/".join(str(x) for x in self.lengths)
        return (
            f"vmax {v}, lengths {n}, {self.occupancy_definition}, p {self.p_slow:.3f}, "
            f"p_change {self.p_change:.1f}"
        )


def uncalibrated() -> Candidate:
    """The FMU's built-in defaults as a candidate."""
    d = TrafficConfig()
    return Candidate(d.vmax, d.lengths, d.occupancy_definition, d.p_slow, d.p_change)


@dataclass
class Result:
    """A candidate's six numbers (km/h; mean over the seeds), their seed spread and its score.

    ``mean``, ``std``: per occupancy of RHOS; ``mean_spread``, ``std_spread``: the standard
    deviation of the per-seed values (ddof = 1), km/h.
    """

    candidate: Candidate
    mean: np.ndarray
    std: np.ndarray
    mean_spread: np.ndarray
    std_spread: np.ndarray
    z: np.ndarray = field(init=False)
    J: float = field(init=False)

    def __post_init__(self) -> None:
        self.z = residuals_over_tolerance(self.mean, self.std)
        self.J = float(np.sum(self.z**2))

    @property
    def worst(self) -> float:
        """Largest |residual / tolerance|: <= 1 means every number meets its target."""
        return float(np.max(np.abs(self.z)))


def paper_numbers() -> tuple[np.ndarray, np.ndarray]:
    """Table 1's means and standard deviations, km/h, in RHOS order."""
    return np.array([TABLE1[r][0] for r in RHOS]), np.array([TABLE1[r][1] for r in RHOS])


def residuals_over_tolerance(mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """(mean_0.07, std_0.07, mean_0.15, ...) relative residuals divided by their tolerances."""
    pm, ps = paper_numbers()
    zm = (np.asarray(mean) - pm) / pm / TOL_MEAN
    zs = (np.asarray(std) - ps) / ps / TOL_STD
    return np.column_stack([zm, zs]).ravel()


def evaluate(
    candidates: Sequence[Candidate],
    measurement: Measurement,
    seeds: Sequence[int] = SEEDS,
    jobs: int = 1,
) -> list[Result]:
    """Table 1's six numbers for each candidate: 3 occupancies x the seeds, as ensembles
    (run on ``jobs`` processes: the rings are independent, so the numbers do not change)."""
    chunks = [candidates[i : i + BATCH] for i in range(0, len(candidates), BATCH)]
    rings = [
        [c.config(rho, seed, measurement.warmup_factor) for c in chunk for rho in RHOS
         for seed in seeds]
        for chunk in chunks
    ]  # fmt: skip
    statistics = _ensemble_statistics(rings, measurement.window, jobs)
    out: list[Result] = []
    for chunk, stats in zip(chunks, statistics, strict=True):
        per = np.array([[s["mean"], s["std"]] for s in stats]) * KMH
        per = per.reshape(len(chunk), len(RHOS), len(seeds), 2)
        for c, v in zip(chunk, per, strict=True):
            ddof = 1 if len(seeds) > 1 else 0
            out.append(
                Result(
                    candidate=c,
                    mean=v[:, :, 0].mean(axis=1),
                    std=v[:, :, 1].mean(axis=1),
                    mean_spread=v[:, :, 0].std(axis=1, ddof=ddof),
                    std_spread=v[:, :, 1].std(axis=1, ddof=ddof),
                )
            )
    return out


def _ensemble_statistics(
    rings: list[list[TrafficConfig]], window: int, jobs: int
) -> list[list[dict[str, float]]]:
    """``ensemble.bridge_speed_statistics`` of each list of rings, over ``jobs`` processes;
    a list is cut into parts when there are fewer lists than processes."""
    if jobs <= 1:
        return [ensemble.bridge_speed_statistics(r, window) for r in rings]
    parts = max(1, -(-jobs // len(rings)))  # parts per list, so that every process has work
    pieces = [r[k::parts] for r in rings for k in range(parts)]
    context = multiprocessing.get_context("spawn")  # no fork of a process holding threads
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        done = list(pool.map(ensemble.bridge_speed_statistics, pieces, [window] * len(pieces)))
    out = []
    for i, r in enumerate(rings):
        stats: list[dict[str, float]] = [{} for _ in r]
        for k in range(parts):
            stats[k::parts] = done[i * parts + k]
        out.append(stats)
    return out


def _best(results: Iterable[Result]) -> Result:
    # ties (never seen) go to the first in search order, so the choice is deterministic
    return min(results, key=lambda r: r.J)


def _fine_candidates(best: Result) -> list[Candidate]:
    c = best.candidate
    ps = sorted({round(min(max(c.p_slow + d, P_RANGE[0]), P_RANGE[1]), 4) for d in P_FINE_OFFSETS})
    return [replace(c, p_slow=p, p_change=pc) for p in ps for pc in P_CHANGE]


@dataclass
class Calibration:
    """Everything the search found: the stages' results, the fits, the time taken (s)."""

    coarse: list[Result]
    fine: list[Result]
    final: list[Result]
    best: Result  # FINAL measurement of the best candidate
    best_car5: Result  # FINAL measurement of the best candidate with cars at 5 cells/s
    reference: Result  # FINAL measurement of the FMU's built-in defaults
    seconds: float


def calibrate(progress: bool = False, jobs: int = 1) -> Calibration:
    """Run the search of the module docstring on ``jobs`` processes."""
    t0 = time.perf_counter()

    def say(text: str) -> None:
        if progress:
            print(f"[{time.perf_counter() - t0:6.1f} s] {text}", file=sys.stderr, flush=True)

    coarse_c = [
        Candidate(v, n, occ, p, P_CHANGE_COARSE)
        for v, n, occ in itertools.product(VMAX, LENGTHS, OCCUPANCY_DEFINITIONS)
        for p in P_COARSE
    ]
    say(f"step 1: {len(coarse_c)} candidates")
    coarse = evaluate(coarse_c, COARSE, jobs=jobs)
    by_structure: dict[tuple, Result] = {}
    for r in coarse:
        s = r.candidate.structure
        if s not in by_structure or r.J < by_structure[s].J:
            by_structure[s] = r
    ranked = sorted(by_structure.values(), key=lambda r: r.J)
    keep = ranked[:KEEP]
    car5 = [r for r in ranked if r.candidate.vmax[2] == 5]
    if car5 and all(r.candidate.vmax[2] != 5 for r in keep):
        keep.append(car5[0])
    fine_c = [c for r in keep for c in _fine_candidates(r)]
    say(f"step 2: {len(fine_c)} candidates around {len(keep)} structures")
    fine = evaluate(fine_c, FINE, jobs=jobs)
    finalists = [r.candidate for r in sorted(fine, key=lambda r: r.J)[:KEEP]]
    car5_fine = [r for r in fine if r.candidate.vmax[2] == 5]
    car5_c = _best(car5_fine).candidate if car5_fine else _best(car5).candidate
    if car5_c not in finalists:
        finalists.append(car5_c)
    say(f"step 3: {len(finalists)} finalists and the defaults measured as the paper does")
    *final, reference = evaluate([*finalists, uncalibrated()], FINAL, FINAL_SEEDS, jobs)
    best = _best(final)
    best_car5 = _best(r for r in final if r.candidate.vmax[2] == 5)
    say("done")
    return Calibration(coarse, fine, final, best, best_car5, reference, time.perf_counter() - t0)


# ------------------------------------------------------------------------------- reporting
def table1_rows(results: dict[str, Result]) -> list[str]:
    """Markdown rows: per occupancy, the paper and each result with its residuals in %."""
    pm, ps = paper_numbers()
    head = "| ρ | paper mean / std | " + " | ".join(f"{k} mean / std" for k in results) + " |"
    lines = [head, "|---" * (2 + len(results)) + "|"]
    for i, rho in enumerate(RHOS):
        cells = [f"{rho:.2f}", f"{pm[i]:.2f} / {ps[i]:.2f}"]
        for r in results.values():
            dm = 100 * (r.mean[i] - pm[i]) / pm[i]
            ds = 100 * (r.std[i] - ps[i]) / ps[i]
            cells.append(
                f"{r.mean[i]:.1f} (±{r.mean_spread[i]:.1f}, {dm:+.1f} %) / "
                f"{r.std[i]:.1f} (±{r.std_spread[i]:.1f}, {ds:+.1f} %)"
            )
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _seeds(seeds: Sequence[int]) -> str:
    return (
        f"{seeds[0]}-{seeds[-1]}"
        if list(seeds) == list(range(seeds[0], seeds[-1] + 1))
        else (", ".join(map(str, seeds)))
    )


def report(cal: Calibration) -> str:
    """Human-readable summary: the fits, the table-1 comparison, the search's trade-offs."""
    lines = [
        f"objective J = sum (residual / tolerance)^2, tolerances {TOL_MEAN:.0%} (means), "
        f"{TOL_STD:.0%} (std)",
        f"step 1: {len(cal.coarse)} candidates ({COARSE.window} s after "
        f"{COARSE.warmup_factor:g} x cells, seeds {_seeds(SEEDS)}); step 2: {len(cal.fine)} "
        f"({FINE.window} s); step 3: {len(cal.final)} finalists, {FINAL.window} s after "
        f"{FINAL.warmup_factor:g} x cells, seeds {_seeds(FINAL_SEEDS)}",
        f"calibrated:           {cal.best.candidate.label()}: J = {cal.best.J:.2f}, "
        f"worst |residual|/tolerance = {cal.best.worst:.2f}",
        f"best with cars at 5:  {cal.best_car5.candidate.label()}: J = {cal.best_car5.J:.2f}, "
        f"worst = {cal.best_car5.worst:.2f}",
        f"uncalibrated:         {cal.reference.candidate.label()}: J = {cal.reference.J:.2f}, "
        f"worst = {cal.reference.worst:.2f}",
        "",
        "Table 1, km/h (seed spread, residual):",
        *table1_rows(
            {
                "uncalibrated": cal.reference,
                "calibrated": cal.best,
                "cars at 5 cells/s": cal.best_car5,
            }
        ),
        "",
        f"Best of step 1 for each set of speed limits ({COARSE.window} s windows):",
        *by_speed_limits(cal.coarse),
        "",
        f"time: {cal.seconds:.0f} s",
    ]
    return "\n".join(lines)


def by_speed_limits(results: Sequence[Result]) -> list[str]:
    """Markdown rows: for each set of speed limits, its best candidate and the six residuals.

    Shows where each family of candidates misses table 1: what the fit cannot reach, and why.
    """
    lines = [
        "| vmax heavy/light/car | best candidate | J | "
        + " | ".join(f"ρ {r:.2f}: mean / std, %" for r in RHOS)
        + " |",
        "|---|---|---|" + "---|" * len(RHOS),
    ]
    pm, ps = paper_numbers()
    for v in VMAX:
        own = [r for r in results if r.candidate.vmax == v]
        if not own:
            continue
        b = _best(own)
        c = b.candidate
        cells = [
            "/".join(map(str, v)),
            f"lengths {'/'.join(map(str, c.lengths))}, {c.occupancy_definition}, "
            f"p {c.p_slow:.3f}, p_change {c.p_change:.1f}",
            f"{b.J:.1f}",
        ]
        for i in range(len(RHOS)):
            dm = 100 * (b.mean[i] - pm[i]) / pm[i]
            ds = 100 * (b.std[i] - ps[i]) / ps[i]
            cells.append(f"{dm:+.1f} / {ds:+.1f}")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


# ------------------------------------------------------------------------------- SSV output
def _xml_comment(text: str) -> str:
    return text.replace("--", "-")


def write_parameter_set(
    path: Path, name: str, header: str, entries: Sequence[tuple[str, str, object, str]]
) -> None:
    """Write an SSV 1.0 parameter set with a comment per value (the hand-written files' form).

    ``entries``: (parameter name, SSV type, value, comment).
    """
    out = [
        "<?xml version='1.0' encoding='UTF-8'?>",
        f"<!-- {_xml_comment(header)} -->",
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameter'
        f'Values" version="1.0" name="{name}">',
        "  <ssv:Parameters>",
    ]
    for pname, typ, value, comment in entries:
        if typ == "Real":
            text = repr(float(value))
        elif typ == "Integer":
            text = str(int(value))
        elif typ == "Boolean":
            text = "true" if value else "false"
        else:
            text = str(value)
        out += [
            f'    <ssv:Parameter name="{pname}">  <!-- {_xml_comment(comment)} -->',
            f'      <ssv:{typ} value="{text}" />',
            "    </ssv:Parameter>",
        ]
    out += ["  </ssv:Parameters>", "</ssv:ParameterSet>", ""]
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text("\n".join(out), encoding="utf-8")


def _kmh(cells: int) -> str:
    return f"{cells * 27:d} km/h"


def ssv_entries(c: Candidate, calibrated: bool) -> list[tuple[str, str, object, str]]:
    """The parameter set of a candidate: the free parameters and the paper's fixed ones."""
    d = TrafficConfig()
    how = "calibrated" if calibrated else "FMU default, our assumption"
    label = {"heavy": "heavy trucks", "light": "light trucks and buses", "car": "cars"}
    vmax_range = {"heavy": "3-4", "light": "3-5", "car": "4-5"}
    len_range = {"heavy": "2-4", "light": "1-2", "car": "1 (fixed)"}
    entries: list[tuple[str, str, object, str]] = []
    for k, name in enumerate(NAMES):
        entries.append(
            (
                f"vmax_{name}",
                "Integer",
                c.vmax[k],
                f"{how if calibrated else 'FMU default'}: speed limit of {label[name]}, "
                f"cells/s = {_kmh(c.vmax[k])}"
                + (f" (searched {vmax_range[name]})" if calibrated else ", the paper's for all"),
            )
        )
    for k, name in enumerate(NAMES):
        entries.append(
            (
                f"length_{name}",
                "Integer",
                c.lengths[k],
                f"{how}: length of {label[name]} with the gap of a standing queue, cells = "
                f"{c.lengths[k] * d.cell_length:g} m"
                + (f" (searched {len_range[name]})" if calibrated else ""),
            )
        )
    entries += [
        (
            "p_slow",
            "Real",
            c.p_slow,
            f"{how}: NaSch random slowing per step"
            + (f" (searched {P_RANGE[0]:.2f}-{P_RANGE[1]:.2f})" if calibrated else ""),
        ),
        (
            "p_change",
            "Real",
            c.p_change,
            f"{how}: probability of a wanted and safe lane change"
            + (f" (searched {P_CHANGE[0]:.1f}-{P_CHANGE[-1]:.1f})" if calibrated else ""),
        ),
        (
            "occupancy_definition",
            "String",
            c.occupancy_definition,
            f"{how}: rho read as the share of the cells covered ('cover') or as vehicles per "
            "cell ('vehicles')" + (" (searched both)" if calibrated else ""),
        ),
        ("lambda1", "Real", d.lambda1, "paper (Kong et al. 2006), not calibrated"),
        ("lambda2", "Real", d.lambda2, "paper (Kong et al. 2006), not calibrated"),
        ("share_heavy", "Real", d.mix[0], "paper: heavy trucks 0.2, not calibrated"),
        ("share_light", "Real", d.mix[1], "paper: light trucks and buses 0.3, not calibrated"),
        ("share_car", "Real", d.mix[2], "paper: sedan cars 0.5, not calibrated"),
        ("cell_length", "Real", d.cell_length, "m, paper: 5 cells/s = 135 km/h, not calibrated"),
        ("warmup_factor", "Real", d.warmup_factor, "paper: warm-up of 10 x the cells"),
    ]
    return entries


def _fit_text(r: Result) -> str:
    """Per occupancy: mean ± seed spread (residual) / std ± seed spread (residual), km/h."""
    pm, ps = paper_numbers()
    parts = []
    for i, rho in enumerate(RHOS):
        dm = 100 * (r.mean[i] - pm[i]) / pm[i]
        ds = 100 * (r.std[i] - ps[i]) / ps[i]
        parts.append(
            f"rho {rho:.2f}: {r.mean[i]:.2f} ± {r.mean_spread[i]:.2f} ({dm:+.1f} %) / "
            f"{r.std[i]:.2f} ± {r.std_spread[i]:.2f} ({ds:+.1f} %)"
        )
    return "; ".join(parts)


def write_sets(cal: Calibration, folder: Path = SSV_DIR) -> list[Path]:
    """``traffic_paper.ssv`` (the calibrated set) and ``traffic_uncalibrated.ssv``."""
    paper = folder / "traffic_paper.ssv"
    header = (
        "Traffic: the automaton's unstated parameters calibrated to the paper's table 1 by "
        "python -m fmus.traffic.calibrate (docs/traffic.md section 8). Mean / std of the "
        f"speeds on the bridge, km/h, mean of seeds {_seeds(FINAL_SEEDS)} ± their spread "
        "(residual to table 1), "
        f"{FINAL.window} s after the paper's warm-up: "
        f"{_fit_text(cal.best)}; J = {cal.best.J:.2f}"
    )
    write_parameter_set(paper, "traffic_paper", header, ssv_entries(cal.best.candidate, True))
    ref = folder / "traffic_uncalibrated.ssv"
    header = (
        "Traffic: the FMU's built-in defaults for the parameters that traffic_paper.ssv "
        f"calibrates (docs/traffic.md section 8). Speeds on the bridge, km/h (residual to "
        f"table 1): {_fit_text(cal.reference)}; J = {cal.reference.J:.2f}"
    )
    write_parameter_set(
        ref, "traffic_uncalibrated", header, ssv_entries(cal.reference.candidate, False)
    )
    return [paper, ref]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dry-run", action="store_true", help="print, do not write SSV files")
    parser.add_argument("--out", type=Path, default=SSV_DIR, help="folder of the SSV files")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.add_argument("--jobs", type=int, default=len(os.sched_getaffinity(0)),
                        help="processes (default: this machine's cores; the numbers do not "
                        "depend on it)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs {args.jobs}: must be at least 1")
    cal = calibrate(progress=not args.quiet, jobs=args.jobs)
    print(report(cal))
    if not args.dry_run:
        paths = write_sets(cal, args.out)
        print("wrote " + ", ".join(str(p) for p in paths))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
