"""The service-year study: run the grid of cases, then its tables, report and command line.

This file owns the study layer on top of the generic sweep (``orchestrator.sweep``):

- ``run_study``: runs a ``StudyGrid`` (``orchestrator.studies.grid``) through the sweep (Dask
  by default, resumable), then ``orchestrator.studies.analysis.analyse`` writes the tables (all
  cases, means and CIs, table 5, the μ_t fit, the codes) and ``orchestrator.studies.report``
  the figures and the one-file HTML report;
- ``configure_parser`` / ``run_command``: the ``vbi study`` command line.

The case function contract (docs/study.md): ``fn(spec: CaseSpec, workdir: Path) -> dict``,
a pure function of ``spec`` that writes nothing that must survive (``workdir`` is scratch) and
returns ``span[j].w_mid.max_abs`` and ``span[j].w_mid_static.max_abs`` (m) for every span j,
optionally other scalar numbers (e.g. ``bridge.f1_vertical_hz``), ``bridge.spans_m`` (list of
span lengths, m), ``assumptions`` (list of sentences for the report), ``histories``
(``{"t": [...], "span[j].w_mid": [...], ...}``, a few thousand samples at most) and
``invalid_reason`` (a sentence, when the case lies outside the case function's validity: its
year is then left out of the μ_t fit, and the report says why). The default is the project's
own, ``orchestrator.studies.cases.run_case``; ``--case-function`` names another.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import importlib
import json
import logging
import os
import re
import socket
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.errors import VbiError
from orchestrator.paths import results_dir
from orchestrator.record import package_versions
from orchestrator.studies.analysis import Analysis, analyse
from orchestrator.studies.cases import run_case
from orchestrator.studies.grid import (
    COMPONENT,
    QUICK_GRID,
    CaseSpec,
    StudyError,
    StudyGrid,
    canonical_number,
)
from orchestrator.studies.report import write_report
from orchestrator.sweep import (
    SweepReport,
    function_name,
    resolve_function,
    run_sweep,
    write_json_atomic,
)

CaseFunction = Callable[[CaseSpec, Path], Mapping[str, Any]]
DEFAULT_CASE_FUNCTION = function_name(run_case)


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
    case_function: CaseFunction | str,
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
    cases = grid.cases()  # a bad grid is one line before anything is written
    _check_options(case_function, grid.options)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with _folder_lock(out_dir):
        return _run_locked(
            grid, cases, case_function, out_dir, f1_hz=f1_hz, spans_m=spans_m,
            governing=governing, serial=serial, scheduler=scheduler, n_workers=n_workers,
            progress=progress, report=report, command=command,
        )  # fmt: skip


@contextlib.contextmanager
def _folder_lock(out_dir: Path) -> Iterator[None]:
    """Hold ``out_dir/.lock`` for the whole study: a second study on the same folder is
    refused at once (it would compute the same cases again) instead of racing the first."""
    path = out_dir / ".lock"
    with open(path, "a+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            raise VbiError(
                f"{COMPONENT}: {out_dir} is in use by another vbi study ({holder}); wait for "
                "it to finish or choose another --name"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()} on {socket.gethostname()}")
        handle.flush()
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _run_locked(
    grid: StudyGrid,
    cases: list[CaseSpec],
    case_function: CaseFunction | str,
    out_dir: Path,
    *,
    f1_hz: float | None,
    spans_m: Sequence[float] | None,
    governing: str,
    serial: bool,
    scheduler: str | None,
    n_workers: int | None,
    progress: bool,
    report: bool,
    command: list[str] | None,
) -> StudyResult:
    """``run_study`` once its folder is held."""
    fn_name = function_name(case_function)
    old = _check_study_file(out_dir, grid, fn_name)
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
    version = _code_version(case_function)
    sweep = run_sweep(
        cases,
        case_function,
        out_dir,
        serial=serial,
        scheduler=scheduler,
        n_workers=n_workers,
        progress=progress,
        desc=out_dir.name,
        version=version,
    )
    info["runs"].append(
        {
            "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(t0)),
            "mode": sweep.mode,
            "computed": len(sweep.computed),
            "reused": len(sweep.reused),
            "stale": len(sweep.stale),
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
            path = write_report(out_dir, analysis, sweep, info)
    info["status"] = "complete" if sweep.complete else "incomplete"
    write_json_atomic(out_dir / "study.json", info)
    return StudyResult(out_dir, sweep, analysis, path)


def _hook(case_function: CaseFunction | str, name: str) -> Callable[..., Any] | None:
    """The function ``name`` of the case function's module, if it has one."""
    module = getattr(resolve_function(case_function), "__module__", None)
    hook = getattr(importlib.import_module(module), name, None) if module else None
    return hook if callable(hook) else None


def _check_options(case_function: CaseFunction | str, options: Mapping[str, Any]) -> None:
    """The case function module's ``check_options(options)`` (a StudyError naming a bad or
    unknown option), if it has one."""
    hook = _hook(case_function, "check_options")
    if hook is not None:
        hook(options)


def _code_version(case_function: CaseFunction | str) -> str:
    """The case function module's ``code_version()`` (a digest of the code that computes a
    case, e.g. ``orchestrator.studies.cases.code_version``), or "" if it has none: stored
    cases are then reused whatever computed them."""
    hook = _hook(case_function, "code_version")
    return str(hook()) if hook is not None else ""


# ------------------------------------------------------------------------------ command line
def parse_int_list(text: str, name: str = "list") -> tuple[int, ...]:
    """``"1-20"``, ``"1,5,10"`` or ``"1-5,10"`` -> tuple of ints."""
    out: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            raise StudyError(f"{COMPONENT}: --{name} {text!r}: an empty entry (give e.g. 1-20)")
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
        if not part:
            raise StudyError(f"{COMPONENT}: --{name} {text!r}: an empty entry")
        try:
            out.append(float(part[:-1]) / 100 if part.endswith("%") else float(part))
        except ValueError:
            raise StudyError(f"{COMPONENT}: --{name} {text!r}: {part!r} is not a number") from None
    return tuple(dict.fromkeys(canonical_number(v) for v in out))


def _parse_option(text: str) -> tuple[str, Any]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise VbiError(f"{COMPONENT}: --option {text!r} is not KEY=VALUE")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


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
        years=parse_int_list(args.years, "years") if args.years is not None else base.years,
        alphas=parse_float_list(args.alphas, "alphas") if args.alphas is not None else base.alphas,
        rhos=parse_float_list(args.rhos, "rhos") if args.rhos is not None else base.rhos,
        seeds=seeds,
        path=args.path,
        options={**base.options, **dict(_parse_option(o) for o in args.option)},
        study_seed=args.study_seed,
    )


def run_command(args: argparse.Namespace) -> int:
    """``vbi study``: run or resume, then print where the report is."""
    grid = grid_from_args(args)
    out = args.out or results_dir() / (args.name or ("quick" if args.quick else "study"))
    logging.basicConfig(level=logging.WARNING, format="vbi: %(message)s")
    if not args.serial:
        # distributed sets its own loggers' levels when first imported: import it first, so
        # the cluster's connection chatter stays out of the user's terminal
        import distributed  # noqa: F401
    for noisy in ("distributed", "tornado"):  # connection chatter of the Dask cluster
        logging.getLogger(noisy).setLevel(logging.ERROR)
    result = run_study(
        grid,
        args.case_function or run_case,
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
        f"{len(s.failed)} failed (recomputed: {len(s.corrupt)} damaged, {len(s.stale)} stored "
        f"by other code) in {s.wall_time_s:.1f} s -> {out}"
    )
    for cid, reason in s.corrupt.items():
        print(f"  damaged: {cid}: {reason}")
    for cid, message in s.failed.items():
        print(f"  failed: {cid}: {message}")
    if result.report:
        print(f"report: {result.report}")
    return 0 if s.complete else 1
