"""The service-year study: the grid of cases, their seeds, the run, the tables, the report.

This file owns the study layer on top of the generic sweep (``orchestrator.sweep``):

- ``CaseSpec``: one case of the grid (service year, traffic growth α, occupancy ρ, Monte-Carlo
  replicate ``seed``, ``path`` "edwl" or "coupled", extra ``options``, and the study seed),
  with a stable ``case_id`` and the seeds of its random streams, pure functions of the spec;
- ``StudyGrid``: the axes (defaults: the paper's 1–20 years × α 0/3/5 % × ρ 0.07/0.15/0.30);
- ``run_study``: runs the grid through the sweep (Dask by default, resumable), then
  ``analyse`` writes the tables (all cases, means and CIs, table 5, the μ_t fit, the codes)
  and ``orchestrator.studies.report`` the figures and the one-file HTML report;
- ``configure_parser`` / ``run_command``: the ``vbi study`` command line.

The case function contract (docs/study.md): ``fn(spec: CaseSpec, workdir: Path) -> dict``,
a pure function of ``spec`` that writes nothing that must survive (``workdir`` is scratch) and
returns ``span[j].w_mid.max_abs`` and ``span[j].w_mid_static.max_abs`` (m) for every span j,
optionally other scalar numbers (e.g. ``bridge.f1_vertical_hz``), ``bridge.spans_m`` (list of
span lengths, m), ``assumptions`` (list of sentences for the report), ``histories``
(``{"t": [...], "span[j].w_mid": [...], ...}``, a few thousand samples at most) and
``invalid_reason`` (a sentence, when the case lies outside the case function's validity: its
year is then left out of the μ_t fit, and the report says why).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import math
import re
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.errors import VbiError
from orchestrator.sweep import (
    SweepReport,
    canonical_json,
    function_name,
    resolve_function,
    run_sweep,
    scheduler_address,
    to_jsonable,
    worker_count,
    write_json_atomic,
)

COMPONENT = "study"
PATHS = ("edwl", "coupled")
REPO_ROOT = Path(__file__).resolve().parents[2]
RESULTS = REPO_ROOT / "results"
#: the bridge/traffic/EDWL machinery's case function (written by others; --case-function)
DEFAULT_CASE_FUNCTION = "orchestrator.studies.cases:run_case"
#: random streams of a case and the axes each is keyed by under common random numbers: the
#: same replicate sees the same road phases in every year and α (the road of year 12 is the
#: road of year 1, deteriorated), and the same traffic in every year and α at one occupancy.
STREAM_AXES = {
    "traffic": ("rho", "seed"),
    "road": ("seed",),
    "tyre": ("rho", "seed"),
    "case": ("year", "alpha", "rho", "seed", "path", "options"),
}
SEED_MASK = 0x7FFFFFFF  # seeds fit an FMI Integer (32-bit signed)


class StudyError(VbiError, ValueError):
    """A bad study input: one line naming the variable and its value."""


def _norm(x: float) -> float:
    """12 significant digits: 3/100 and 0.03 are one α, one case id, one seed."""
    return float(f"{float(x):.12g}")


def derive_seed(study_seed: int, stream: str, key: Mapping[str, Any]) -> int:
    """A 31-bit seed from SHA-256 of (study seed, stream, key): pure, stable across machines."""
    text = canonical_json({"study_seed": int(study_seed), "stream": stream, "key": dict(key)})
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little") & SEED_MASK


@dataclass(frozen=True)
class CaseSpec:
    """One case of the service-year study.

    Attributes
    ----------
    year : int
        Service year t (1 = first year in service).
    alpha : float
        Traffic growth rate per year, fraction (0.03 = 3 %).
    rho : float
        Traffic occupancy of the cellular automaton, fraction of occupied cells.
    seed : int
        Monte-Carlo replicate index (0, 1, ...); the random seeds derive from it.
    path : str
        "edwl" (equivalent dynamic wheel loads) or "coupled" (fully coupled co-simulation).
    options : dict
        Further JSON-able options of the case function (part of the case id and its seeds).
        ``common_random_numbers`` (default True) selects the seed keys of ``STREAM_AXES``.
    study_seed : int
        The study's master seed (not in the case id: one study folder has one study seed).
    """

    year: int
    alpha: float
    rho: float
    seed: int
    path: str = "edwl"
    options: Mapping[str, Any] = field(default_factory=dict, hash=False)
    study_seed: int = 0

    def __post_init__(self) -> None:
        def bad(name: str, value: Any, why: str) -> StudyError:
            return StudyError(f"{COMPONENT}: case {name} = {value!r} {why}")

        for name in ("year", "seed", "study_seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not float(value).is_integer():
                raise bad(name, value, "must be an integer")
            object.__setattr__(self, name, int(value))
        if self.year < 0:
            raise bad("year", self.year, "must be >= 0")
        if self.seed < 0 or self.study_seed < 0:
            raise bad("seed", (self.seed, self.study_seed), "must be >= 0")
        for name, lo, hi in (("alpha", 0.0, 1.0), ("rho", 0.0, 1.0)):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and lo <= value <= hi) or (name == "rho" and value == 0):
                raise bad(
                    name,
                    value,
                    f"must be a fraction in {'(' if name == 'rho' else '['}{lo:g}, {hi:g}]",
                )
            object.__setattr__(self, name, _norm(value))
        if self.path not in PATHS:
            raise bad("path", self.path, f"is not one of {PATHS}")
        try:
            options = to_jsonable(dict(self.options), "options")
        except TypeError as exc:
            raise StudyError(f"{COMPONENT}: case options are not JSON data ({exc})") from exc
        object.__setattr__(self, "options", options)

    @property
    def case_id(self) -> str:
        """``y05-a3-r0.15-s002-edwl`` (+ ``-o<hash>`` of the options when there are any)."""
        text = (
            f"y{self.year:02d}-a{self.alpha * 100:.6g}-r{self.rho:.6g}-s{self.seed:03d}-{self.path}"
        )
        if self.options:
            digest = hashlib.sha256(canonical_json(self.options).encode()).hexdigest()
            text += f"-o{digest[:10]}"
        return text

    def to_dict(self) -> dict[str, Any]:
        """JSON-able description (what the case file stores)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CaseSpec:
        """Inverse of ``to_dict``."""
        return cls(**{k: data[k] for k in cls.__dataclass_fields__ if k in data})

    def seeds(self) -> dict[str, int]:
        """Seeds of the random streams: ``traffic``, ``road``, ``tyre`` and ``case``.

        Pure functions of (study seed, case): the same in every process and on every machine,
        so serial and Dask runs are identical. With ``common_random_numbers`` (default) each
        stream is keyed only by the axes of ``STREAM_AXES``; without, every stream is keyed by
        the whole case.
        """
        crn = bool(self.options.get("common_random_numbers", True))
        full = self.to_dict()
        out = {}
        for stream, axes in STREAM_AXES.items():
            keys = axes if crn else STREAM_AXES["case"]
            out[stream] = derive_seed(self.study_seed, stream, {k: full[k] for k in keys})
        return out

    def rng(self, stream: str) -> np.random.Generator:
        """``numpy.random.default_rng`` of one stream."""
        seeds = self.seeds()
        if stream not in seeds:
            raise VbiError(f"{COMPONENT}: random stream {stream!r} is not one of {tuple(seeds)}")
        return np.random.default_rng(seeds[stream])


@dataclass
class StudyGrid:
    """The axes of a study; ``cases()`` lists them replicate-major (all of seed 0 first)."""

    years: tuple[int, ...] = tuple(range(1, 21))
    alphas: tuple[float, ...] = (0.0, 0.03, 0.05)
    rhos: tuple[float, ...] = (0.07, 0.15, 0.30)
    seeds: tuple[int, ...] = tuple(range(5))
    path: str = "edwl"
    options: dict[str, Any] = field(default_factory=dict)
    study_seed: int = 20140501

    def cases(self) -> list[CaseSpec]:
        """Every case, so that an interrupted study has whole replicates done first."""
        for name in ("years", "alphas", "rhos", "seeds"):
            if not getattr(self, name):
                raise VbiError(f"{COMPONENT}: the grid's {name} axis is empty")
        return [
            CaseSpec(y, a, r, s, self.path, self.options, self.study_seed)
            for s in self.seeds
            for r in self.rhos
            for a in self.alphas
            for y in self.years
        ]

    def as_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return to_jsonable(asdict(self))


#: the README's main job: a few years, one α, one ρ, two traffic seeds on one road (one EDWL
#: database to build), the quick database grid and 30 s of traffic per case. Four years, all
#: inside the EDWL path's validity (1-10): enough for the fit. Later years are flagged on this
#: path and give no number (the full grid shows them); a fifth, flagged year cost 20 % of the
#: cases. Wall times in the README; most of it is the database, built once into build/edwl
QUICK_GRID = StudyGrid(
    years=(1, 4, 7, 10),
    alphas=(0.0,),
    rhos=(0.15,),
    seeds=(0, 1),
    options={"edwl_grid": "quick", "duration": 30.0, "one_road": True},
)


# ------------------------------------------------------------------------------ analysis
@dataclass
class Analysis:
    """The study's tables and derived numbers (what the report shows)."""

    table: Any  # pandas DataFrame, one row per case and location
    summary: Any  # mean and CI over seeds
    table5: Any | None  # μ_t by year and α
    fit: Any | None  # impact.MuFit
    fit_note: str
    f1_hz: float
    f1_source: str
    im0: float
    codes: list[dict[str, Any]]
    spans_m: tuple[float, ...]
    governing: str
    rho_ref: float | None
    path_ref: str | None
    histories: dict[str, dict] = field(default_factory=dict)
    case_notes: list[str] = field(default_factory=list)


def invalid_years(table: Any, rho: float, path: str) -> dict[int, str]:
    """Years with a case outside the case function's validity, at ``rho`` and ``path``.

    Returns ``{year: the first case's invalid_reason}``, ascending (empty when every case of
    that ρ and path is valid).
    """
    if "invalid_reason" not in table:
        return {}
    rows = table[(table["location"] == "governing") & (table["path"] == path)]
    rows = rows[np.isclose(rows["rho"].astype(float), float(rho))]
    out: dict[int, str] = {}
    for year, why in zip(rows["year"], rows["invalid_reason"], strict=True):
        if isinstance(why, str) and why and int(year) not in out:
            out[int(year)] = why
    return dict(sorted(out.items()))


def bridge_first_vertical_frequency() -> float:
    """f1 (Hz) of the default bridge model (``fmus.bridge.model``), its first vertical mode."""
    try:
        from fmus.bridge.model import BridgeModel
    except ImportError as exc:
        raise VbiError(
            f"{COMPONENT}: no bridge model to take f1 from ({exc}); pass --f1 HZ"
        ) from exc
    return float(BridgeModel.from_params().modes.first("vertical"))


def bridge_spans() -> tuple[float, ...]:
    """Span lengths (m) of the default bridge model, else the paper's 55+70+90+80+55 m."""
    from orchestrator.studies.impact import PAPER_SPANS_M

    try:
        from fmus.bridge.model import FIVE_SPAN_SPANS
    except ImportError:
        return PAPER_SPANS_M
    return tuple(float(s) for s in FIVE_SPAN_SPANS)


def _resolve_f1(records: list[dict], f1_hz: float | None) -> tuple[float, str]:
    if f1_hz is not None:
        if not (math.isfinite(f1_hz) and f1_hz > 0):
            raise VbiError(f"{COMPONENT}: f1 = {f1_hz!r} Hz must be > 0")
        return float(f1_hz), "given on the command line"
    values = [r["result"].get("bridge.f1_vertical_hz") for r in records]
    values = [float(v) for v in values if isinstance(v, int | float)]
    if values:
        return float(np.median(values)), "reported by the case function (bridge.f1_vertical_hz)"
    return (
        bridge_first_vertical_frequency(),
        "fmus.bridge.model default bridge, first vertical mode",
    )


def _reported_spans(records: list[dict]) -> tuple[float, ...] | None:
    """``bridge.spans_m`` (list of span lengths, m) as reported by the case function."""
    spans = records[0]["result"].get("bridge.spans_m")
    if isinstance(spans, list) and spans and all(isinstance(x, int | float) for x in spans):
        return tuple(float(x) for x in spans)
    return None


def analyse(
    out_dir: Path,
    records: list[dict],
    f1_hz: float | None = None,
    spans_m: Sequence[float] | None = None,
    governing: str = "static",
) -> Analysis:
    """Tables of a study from its case records, written under ``out_dir/tables``."""
    from orchestrator.studies import impact

    if not records:
        raise VbiError(f"{COMPONENT}: {out_dir}: no finished case to analyse")
    tables = Path(out_dir) / "tables"
    tables.mkdir(parents=True, exist_ok=True)
    try:
        table = impact.tidy_table(records, governing)
    except ValueError as exc:
        raise VbiError(str(exc)) from exc
    seeds = {r["case_id"]: CaseSpec.from_dict(r["case"]).seeds() for r in records}
    for stream in STREAM_AXES:
        table[f"seed.{stream}"] = [seeds[c][stream] for c in table["case_id"]]
    summary = impact.summarize(table)
    f1, f1_source = _resolve_f1(records, f1_hz)
    im0 = float(impact.jtg_d60_im(f1))
    spans = tuple(spans_m) if spans_m else _reported_spans(records) or bridge_spans()
    codes = impact.code_comparison(f1, spans)
    table5, fit, fit_note, rho_ref, path_ref = None, None, "", None, None
    try:
        table5 = impact.mu_table(summary, im0)
        rho_ref, path_ref = table5.attrs["rho"], table5.attrs["path"]
        invalid = invalid_years(table, rho_ref, path_ref)
        table5.attrs["invalid_years"] = invalid
        valid = ~table5.index.isin(list(invalid))
        fit_note = (
            f"fit to the mean over α of μ_t per year at ρ = {rho_ref:g} "
            f"({path_ref}), unweighted as in the paper"
        )
        if invalid:
            fit_note += (
                f"; years {', '.join(map(str, invalid))} left out (cases outside the case "
                "function's validity, see below)"
            )
        fit = impact.fit_mu(
            table5.index.to_numpy(float)[valid], table5["mean"].to_numpy(float)[valid]
        )
    except (ValueError, RuntimeError) as exc:
        fit_note = f"no fit: {exc}"
    table.to_csv(tables / "cases.csv", index=False)
    table.to_parquet(tables / "cases.parquet", index=False)
    summary.to_csv(tables / "summary.csv", index=False)
    summary.to_parquet(tables / "summary.parquet", index=False)
    if table5 is not None:
        t5 = table5.copy()
        paper = impact.PAPER_TABLE5
        for key in (0.0, 0.03, 0.05, "mean"):
            label = f"paper alpha={key:g}" if key != "mean" else "paper mean"
            t5[label] = [paper[key][y - 1] if 1 <= y <= 20 else math.nan for y in t5.index]
        t5["valid"] = ~t5.index.isin(list(table5.attrs.get("invalid_years", {})))
        t5.to_csv(tables / "table5.csv")
    import pandas as pd

    pd.DataFrame(codes).to_csv(tables / "codes.csv", index=False)
    write_json_atomic(
        tables / "fit.json",
        {
            "fit": fit.as_dict() if fit else None,
            "note": fit_note,
            "f1_hz": f1,
            "f1_source": f1_source,
            "IM0": im0,
            "paper_fit": dict(zip("abc", impact.PAPER_MU_FIT, strict=True)),
        },
    )
    histories = {
        r["case_id"]: r["result"]["histories"]
        for r in records
        if isinstance(r["result"].get("histories"), dict)
    }
    notes = sorted(
        {
            str(n)
            for r in records
            for n in r["result"].get("assumptions", [])
            if isinstance(r["result"].get("assumptions"), list)
        }
    )
    return Analysis(
        table,
        summary,
        table5,
        fit,
        fit_note,
        f1,
        f1_source,
        im0,
        codes,
        spans,
        governing,
        rho_ref,
        path_ref,
        histories,
        notes,
    )


# ------------------------------------------------------------------------------ the run
@dataclass
class StudyResult:
    """What ``run_study`` produced."""

    out_dir: Path
    sweep: SweepReport
    analysis: Analysis | None
    report: Path | None


def _check_study_file(out_dir: Path, grid: StudyGrid, fn_name: str) -> dict:
    """A folder holds one study: same study seed and case function, or an error."""
    path = out_dir / "study.json"
    if not path.exists():
        return {}
    try:
        old = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return {}  # damaged bookkeeping is rewritten; the case files carry their own checks
    if old.get("grid", {}).get("study_seed") not in (None, grid.study_seed):
        raise VbiError(
            f"{COMPONENT}: {out_dir} holds study seed {old['grid']['study_seed']}, not "
            f"{grid.study_seed}: choose another --name"
        )
    if old.get("case_function") not in (None, fn_name):
        raise VbiError(
            f"{COMPONENT}: {out_dir} was computed by {old['case_function']}, not {fn_name}: "
            "choose another --name"
        )
    return old


def run_study(
    grid: StudyGrid,
    case_function: Callable[[CaseSpec, Path], Mapping[str, Any]] | str,
    out_dir: Path,
    *,
    f1_hz: float | None = None,
    spans_m: Sequence[float] | None = None,
    governing: str = "static",
    serial: bool = False,
    scheduler: str | None = None,
    n_workers: int | None = None,
    progress: bool = True,
    report: bool = True,
    command: list[str] | None = None,
) -> StudyResult:
    """Run (or resume) a study into ``out_dir`` and write its tables and report.

    Parameters
    ----------
    grid : StudyGrid
        The cases.
    case_function : callable or "module:name"
        ``fn(spec, workdir) -> dict`` (module docstring and docs/study.md).
    out_dir : Path
        ``results/<study>``; finished cases there are reused, damaged ones recomputed.
    f1_hz : float, optional
        The bridge's first vertical frequency for IM0; default: as reported by the cases, else
        from ``fmus.bridge.model``.
    spans_m : sequence of float, optional
        Span lengths for the span-based code formulas (default: the bridge model's).
    governing : {"static", "dynamic"}
        The governing span has the largest Rs (default) or Rd.
    serial, scheduler, n_workers, progress
        How to run the cases (``orchestrator.sweep.run_sweep``).
    report : bool
        Write figures and ``report.html``.
    """
    from orchestrator.record import package_versions

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fn_name = function_name(case_function)
    old = _check_study_file(out_dir, grid, fn_name)
    cases = grid.cases()
    info = {
        "name": out_dir.name,
        "grid": grid.as_dict(),
        "case_function": fn_name,
        "n_cases": len(cases),
        "command": command or sys.argv,
        "packages": package_versions(),
        "runs": old.get("runs", []),
        "status": "running",
    }
    write_json_atomic(out_dir / "study.json", info)
    t0 = time.time()
    _prepare(case_function, cases, serial, n_workers)
    sweep = run_sweep(
        cases,
        case_function,
        out_dir,
        serial=serial,
        scheduler=scheduler,
        n_workers=n_workers,
        progress=progress,
        desc=out_dir.name,
    )
    info["runs"].append(
        {
            "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(t0)),
            "mode": sweep.mode,
            "computed": len(sweep.computed),
            "reused": len(sweep.reused),
            "failed": sweep.failed,
            "corrupt": sweep.corrupt,
            "wall_time_s": sweep.wall_time_s,
        }
    )
    records = sweep.records()
    analysis = path = None
    if records:
        analysis = analyse(out_dir, records, f1_hz, spans_m, governing)
        if report:
            from orchestrator.studies.report import write_report

            path = write_report(out_dir, analysis, sweep, info)
    info["status"] = "complete" if sweep.complete else "incomplete"
    write_json_atomic(out_dir / "study.json", info)
    return StudyResult(out_dir, sweep, analysis, path)


def _prepare(case_function: Any, cases: list[CaseSpec], serial: bool, n_workers: int | None):
    """Run the case function module's ``prepare(cases, serial, n_workers)`` if it has one.

    Work shared by many cases (the EDWL databases of orchestrator.studies.cases) is done once,
    here, before the sweep, rather than by whichever worker needs it first.
    """
    import importlib

    module = getattr(resolve_function(case_function), "__module__", None)
    hook = getattr(importlib.import_module(module), "prepare", None) if module else None
    if callable(hook):
        hook(cases, serial=serial, n_workers=n_workers)


# ------------------------------------------------------------------------------ command line
def parse_int_list(text: str, name: str = "list") -> tuple[int, ...]:
    """``"1-20"``, ``"1,5,10"`` or ``"1-5,10"`` -> tuple of ints."""
    out: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)\s*-\s*(\d+)", part)
        try:
            if m:
                lo, hi = int(m.group(1)), int(m.group(2))
                if hi < lo:
                    raise ValueError
                out.extend(range(lo, hi + 1))
            else:
                out.append(int(part))
        except ValueError:
            raise StudyError(
                f"{COMPONENT}: --{name} {text!r}: {part!r} is not an integer or a-b"
            ) from None
    return tuple(dict.fromkeys(out))


def parse_float_list(text: str, name: str = "list") -> tuple[float, ...]:
    """``"0,0.03,5%"`` -> (0.0, 0.03, 0.05): a trailing % divides by 100."""
    out = []
    for part in str(text).split(","):
        part = part.strip()
        try:
            out.append(float(part[:-1]) / 100 if part.endswith("%") else float(part))
        except ValueError:
            raise StudyError(f"{COMPONENT}: --{name} {text!r}: {part!r} is not a number") from None
    return tuple(dict.fromkeys(_norm(v) for v in out))


def _parse_option(text: str) -> tuple[str, Any]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise VbiError(f"{COMPONENT}: --option {text!r} is not KEY=VALUE")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def configure_parser(p: argparse.ArgumentParser) -> None:
    """Arguments of ``vbi study``."""
    d = StudyGrid()
    p.add_argument(
        "--name",
        default=None,
        help="study folder results/<name> (default: 'study', 'quick' with --quick)",
    )
    p.add_argument("--out", type=Path, default=None, help="study folder (overrides --name)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="the README's quick study: years 1,4,7,10, alpha 0, rho 0.15, 2 seeds",
    )
    p.add_argument(
        "--years",
        default=None,
        help=f"years, e.g. 1-20 or 1,10,20 (default {d.years[0]}-{d.years[-1]})",
    )
    p.add_argument(
        "--alphas", default=None, help="traffic growth rates, e.g. 0,3%%,5%% (default 0,0.03,0.05)"
    )
    p.add_argument("--rhos", default=None, help="occupancies (default 0.07,0.15,0.30)")
    p.add_argument(
        "--seeds",
        type=int,
        default=None,
        help=f"Monte-Carlo replicates per case (default {len(d.seeds)})",
    )
    p.add_argument(
        "--seed-indices",
        default=None,
        help="explicit replicate indices, e.g. 0,3 or 2-4 (overrides --seeds)",
    )
    p.add_argument("--study-seed", type=int, default=d.study_seed, help="the master seed")
    p.add_argument(
        "--path",
        choices=PATHS,
        default="edwl",
        help="equivalent dynamic wheel loads (default) or fully coupled",
    )
    p.add_argument(
        "--option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="extra case option (JSON value; repeatable; part of the case id)",
    )
    p.add_argument(
        "--case-function",
        default=DEFAULT_CASE_FUNCTION,
        metavar="MODULE:NAME",
        help=f"the case function (default {DEFAULT_CASE_FUNCTION})",
    )
    p.add_argument(
        "--f1",
        type=float,
        default=None,
        help="first vertical frequency of the bridge, Hz (default: from the model)",
    )
    p.add_argument(
        "--governing",
        choices=("static", "dynamic"),
        default="static",
        help="governing span: largest static (default) or dynamic response",
    )
    p.add_argument(
        "--scheduler",
        type=scheduler_address,
        default=None,
        metavar="ADDRESS",
        help="an existing Dask scheduler (default: a local cluster)",
    )
    p.add_argument(
        "--workers",
        type=worker_count,
        default=None,
        help="local cluster worker processes (default: CPU count)",
    )
    p.add_argument("--serial", action="store_true", help="run in this process, without Dask")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-report", action="store_true", help="tables only, no figures/report")


def grid_from_args(args: argparse.Namespace) -> StudyGrid:
    """The grid the arguments ask for (``--quick`` first, then each axis narrowed)."""
    base = QUICK_GRID if args.quick else StudyGrid()
    seeds = base.seeds
    if args.seed_indices:
        seeds = parse_int_list(args.seed_indices, "seed-indices")
    elif args.seeds is not None:
        if args.seeds < 1:
            raise VbiError(f"{COMPONENT}: --seeds {args.seeds} must be >= 1")
        seeds = tuple(range(args.seeds))
    return StudyGrid(
        years=parse_int_list(args.years, "years") if args.years else base.years,
        alphas=parse_float_list(args.alphas, "alphas") if args.alphas else base.alphas,
        rhos=parse_float_list(args.rhos, "rhos") if args.rhos else base.rhos,
        seeds=seeds,
        path=args.path,
        options={**base.options, **dict(_parse_option(o) for o in args.option)},
        study_seed=args.study_seed,
    )


def run_command(args: argparse.Namespace) -> int:
    """``vbi study``: run or resume, then print where the report is."""
    grid = grid_from_args(args)
    out = args.out or RESULTS / (args.name or ("quick" if args.quick else "study"))
    logging.basicConfig(level=logging.WARNING, format="vbi: %(message)s")
    if not args.serial:
        # distributed sets its own loggers' levels when first imported: import it first, so
        # the cluster's connection chatter stays out of the user's terminal
        import distributed  # noqa: F401
    for noisy in ("distributed", "tornado"):  # connection chatter of the Dask cluster
        logging.getLogger(noisy).setLevel(logging.ERROR)
    result = run_study(
        grid,
        args.case_function,
        out,
        f1_hz=args.f1,
        governing=args.governing,
        serial=args.serial,
        scheduler=args.scheduler,
        n_workers=args.workers,
        progress=not args.no_progress,
        report=not args.no_report,
    )
    s = result.sweep
    print(
        f"{len(s.planned)} cases: {len(s.computed)} computed, {len(s.reused)} reused, "
        f"{len(s.failed)} failed, {len(s.corrupt)} damaged and recomputed "
        f"in {s.wall_time_s:.1f} s -> {out}"
    )
    for cid, reason in s.corrupt.items():
        print(f"  damaged: {cid}: {reason}")
    for cid, message in s.failed.items():
        print(f"  failed: {cid}: {message}")
    if result.report:
        print(f"report: {result.report}")
    return 0 if s.complete else 1
