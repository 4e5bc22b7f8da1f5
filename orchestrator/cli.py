"""The ``vbi`` command line: build FMUs, inspect and run SSP systems, and the domain commands.

Every user error, and a co-simulation that fails, ends as one line ``vbi: error: ...`` on
stderr with exit code 2, and no traceback unless ``--debug``. Domain subcommands
(``system``, ``edwl``, ``study``, figures) live in ``orchestrator.studies`` and register here.
A SYSTEM argument is a path or the name of a shipped system (``orchestrator.paths``).
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from orchestrator.errors import VbiError, describe_os_error
from orchestrator.paths import FMU_CACHE, find_system, results_dir

# One BLAS thread per process (before numpy loads): the FE and modal solves are small and on a
# 2-core machine threads only contend; sweeps get their parallelism from processes.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

SYSTEM_HELP = ".ssd file, .ssp archive or folder, or a shipped system's name (e.g. two_mass)"
_COMMANDS: dict[str, tuple[Callable[[argparse.ArgumentParser], None], Callable]] = {}


# ---------------------------------------------------------------------------------- build
def _configure_build(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out", type=Path, default=None, help=f"output folder (default the cache, {FMU_CACHE})"
    )
    p.add_argument("--force", action="store_true", help="rebuild even if sources did not change")
    p.add_argument("--validate", action="store_true", help="run fmpy's validation on each FMU")


def _run_build(args: argparse.Namespace) -> int:
    from orchestrator.build import build_all

    out = args.out or FMU_CACHE
    for result in build_all(out, force=args.force):
        state = "built" if result.rebuilt else "up to date"
        shown = result.path
        if shown.is_relative_to(Path.cwd()):
            shown = shown.relative_to(Path.cwd())
        print(f"{shown}: {state}")
        if args.validate:
            from fmpy.validation import validate_fmu

            problems = validate_fmu(str(result.path))
            if problems:
                raise VbiError(f"{result.path}: fmpy validate: {'; '.join(problems)}")
    return 0


# ---------------------------------------------------------------------------------- info
def _configure_info(p: argparse.ArgumentParser) -> None:
    p.add_argument("system", type=Path, help=SYSTEM_HELP)
    p.add_argument("--variables", action="store_true", help="list every variable")


def _run_info(args: argparse.Namespace) -> int:
    from orchestrator.compose import ensure_fmus
    from orchestrator.fmu import FmuDescription
    from orchestrator.ssp import read_system

    system = read_system(find_system(args.system))
    ensure_fmus(system)
    print(f"system {system.name}  ({system.source})")
    print(
        f"  experiment: start {system.start_time} s, stop {system.stop_time} s, "
        f"step {system.step_size} s"
    )
    print(f"  components ({len(system.components)}):")
    for name, comp in system.components.items():
        desc = FmuDescription(comp.source_path) if comp.source_path else None
        if desc is None:
            print(f"    {name}: {comp.source} (missing)")
            continue
        counts: dict[str, int] = {}
        for v in desc.variables.values():
            counts[v.causality] = counts.get(v.causality, 0) + 1
        summary = ", ".join(f"{n} {c}" for c, n in sorted(counts.items()))
        print(
            f"    {name}: {comp.source} (FMI {desc.fmi_version}, {desc.model_identifier}; "
            f"{summary}; {len(comp.parameters)} parameters bound)"
        )
        if args.variables:
            for v in desc.variables.values():
                print(
                    f"      {v.causality:>10} {v.type:<8} {v.name} [{v.unit or ''}] {v.description}"
                )
    print(f"  connections ({len(system.connections)}):")
    for c in system.connections:
        print(f"    {c.start_element}.{c.start_connector} -> {c.end_element}.{c.end_connector}")
    return 0


# ---------------------------------------------------------------------------------- run
def _configure_run(p: argparse.ArgumentParser) -> None:
    p.add_argument("system", type=Path, help=SYSTEM_HELP)
    p.add_argument("--start", type=float, default=None, help="start time, s")
    p.add_argument("--stop", type=float, default=None, help="stop time, s (default: the SSD's)")
    p.add_argument("--step", type=float, default=None, help="communication step, s")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="INSTANCE.VARIABLE=VALUE",
        help="override a parameter or start value (repeatable)",
    )
    p.add_argument(
        "--record",
        action="append",
        default=[],
        metavar="PATTERN",
        help="glob over instance.variable to record (repeatable; default: outputs)",
    )
    p.add_argument("--output-interval", type=float, default=None, help="recording interval, s")
    p.add_argument(
        "--out", type=Path, default=None, help="run folder (default results/<name>-<time>)"
    )
    p.add_argument("--algorithm", choices=["gauss-seidel", "jacobi"], default="gauss-seidel")
    p.add_argument("--extrapolation", choices=["none", "linear"], default="none")
    p.add_argument(
        "--iterations",
        type=int,
        default=0,
        help="fixed-point iterations per step with state rollback (0: none)",
    )
    p.add_argument("--order", default=None, help="comma-separated Gauss-Seidel order")
    p.add_argument(
        "--engine",
        choices=["fmi", "in-process"],
        default="fmi",
        help="fmi: every FMU through its FMI functions (default); in-process: our own FMUs' "
        "Python code called directly (the same numbers; faster where FMUs exchange long "
        "arrays, as on the fleet path), other FMUs through FMI",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_system(
    system_path: Path,
    out: Path,
    stop: float | None = None,
    step: float | None = None,
    start: float | None = None,
    sets: list[str] | None = None,
    record: list[str] | None = None,
    output_interval: float | None = None,
    algorithm: str = "gauss-seidel",
    extrapolation: str = "none",
    iterations: int = 0,
    order: list[str] | None = None,
    progress: bool = False,
    engine: str = "fmi",
) -> dict[str, Any]:
    """Run one system into ``out``: results.csv/.parquet, summary.json, manifest.json.

    The folder holds one run (``orchestrator.record.RunFolder``): this run's files replace the
    previous run's, including after a failure in the co-simulation (its partial results and a
    failed manifest). A run that fails before recording its first row leaves an earlier run in
    ``out`` as it was; so does a run that cannot write its files (a full disk).

    The manifest's ``status`` is "ok" (stop reached), "terminated" (an FMU ended the
    simulation: ``terminated`` says which and when; not an error), "discarded" (an FMU
    refused a step), "failed" or "interrupted".
    """
    from orchestrator.compose import ensure_fmus
    from orchestrator.fmu import StepDiscarded
    from orchestrator.interrupt import Interrupted, check, deferred_signals
    from orchestrator.master import CoSimulation, MasterOptions, parse_assignment
    from orchestrator.record import Recorder, RunFolder, file_hash, write_manifest
    from orchestrator.ssp import read_system

    if output_interval is not None and not (math.isfinite(output_interval) and output_interval > 0):
        raise VbiError(f"--output-interval {output_interval!r}: must be a positive time in s")
    started = time.perf_counter()
    manifest: dict[str, Any] = {"system": str(system_path), "status": "failed"}
    out = Path(out)
    folder = RunFolder(out)
    recorder = None
    write_error: OSError | None = None
    try:
        with deferred_signals():
            system = read_system(system_path)
            ensure_fmus(system)
            manifest["ssp_hash"] = file_hash(Path(system.source)) if system.source else None
            manifest["fmu_hashes"] = {
                n: file_hash(Path(c.source_path))
                for n, c in system.components.items()
                if c.source_path and Path(c.source_path).is_file()
            }
            overrides = {}
            for text in sets or []:
                inst, var, value = parse_assignment(text)
                overrides[(inst, var)] = value
            options = MasterOptions(
                step=step if step is not None else (system.step_size or 1e-3),
                start=start if start is not None else system.start_time,
                stop=stop if stop is not None else (system.stop_time or 1.0),
                algorithm=algorithm,
                extrapolation=extrapolation,
                iterations=iterations,
                order=order,
                engine=engine,
            )
            manifest["options"] = vars(options)
            sim = CoSimulation(system, options, overrides)
            manifest["order"] = sim.order
            patterns = record or [
                f"{i}.{v.name}"
                for i in sim.order
                for v in sim.descriptions[i].variables.values()
                if v.causality == "output"
            ]
            bar = None
            if progress:
                from tqdm import tqdm

                bar = tqdm(
                    total=options.stop - options.start,
                    unit="s",
                    desc=system.name,
                    bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]",
                )

            def callback(t: float) -> None:
                if bar is not None:
                    bar.update(t - options.start - bar.n)
                check()  # between steps: where a signal may stop the run (orchestrator.interrupt)

            recorder = Recorder(folder.staging)
            try:
                stats = sim.run(patterns, recorder, output_interval, callback)
            finally:
                manifest["parameters"] = sim.parameters_used
                manifest["seeds"] = {k: v for k, v in sim.parameters_used.items() if "seed" in k}
                manifest["steps"] = sim.steps_done
                manifest["time_reached"] = sim.time
                manifest["seconds_per_instance"] = {n: round(s, 6) for n, s in sim.seconds.items()}
                manifest["compiled_step"] = sim.compiled_reason or "yes"
                if bar is not None:
                    bar.close()
        manifest.update(status=stats["status"], steps=stats["steps"])
        for key in ("terminated", "warnings", "unconverged_steps"):
            if stats[key]:
                manifest[key] = stats[key]
        return manifest
    except StepDiscarded as exc:
        manifest.update(status="discarded", error=str(exc))
        raise
    except VbiError as exc:
        manifest["error"] = str(exc)
        raise
    except Interrupted as exc:
        manifest.update(status="interrupted", error=str(exc))
        raise
    except OSError as exc:
        write_error = exc
        raise VbiError(_unwritten(exc, folder)) from exc
    finally:
        manifest["wall_time_s"] = time.perf_counter() - started
        recorded = recorder is not None and recorder.n_rows > 0
        if write_error is None and (recorded or not folder.holds_run()):
            try:
                manifest["files"] = folder.files()
                write_manifest(folder.staging, **manifest)
                folder.commit()
            except OSError as exc:
                folder.discard()
                raise VbiError(_unwritten(exc, folder)) from exc
        else:
            folder.discard()


def _unwritten(exc: OSError, folder: Any) -> str:
    """The one line for a run whose files could not be written, named as in the run folder."""
    text = describe_os_error(exc).replace(str(folder.staging), str(folder.out))
    return f"{text}; {folder.out} was left as it was"


def _run_run(args: argparse.Namespace) -> int:
    system = find_system(args.system)
    out = args.out or results_dir() / f"{system.stem}-{dt.datetime.now():%Y%m%d-%H%M%S}"
    manifest = run_system(
        system,
        out,
        args.stop,
        args.step,
        args.start,
        args.set,
        args.record,
        args.output_interval,
        args.algorithm,
        args.extrapolation,
        args.iterations,
        args.order.split(",") if args.order else None,
        progress=not args.no_progress,
        engine=args.engine,
    )
    simulated = manifest["time_reached"] - manifest["options"]["start"]
    wall = manifest["wall_time_s"]
    ended = manifest.get("terminated")
    print(
        f"{manifest['steps']} steps ({simulated:g} s simulated) in {wall:.2f} s "
        f"({simulated / wall:.3g}x real time) -> {out}"
        + (
            f"; component '{ended['instance']}' ended the simulation at "
            f"t={ended['last_successful_time']:g} s"
            if ended
            else ""
        )
    )
    return 0


# ---------------------------------------------------------------------------------- plot
def _configure_plot(p: argparse.ArgumentParser) -> None:
    p.add_argument("run", type=Path, help="a run folder written by `vbi run`")
    p.add_argument("--variables", nargs="*", default=None, help="columns (default: all)")
    p.add_argument("--out", type=Path, default=None, help="image file (default <run>/plot.png)")


def _run_plot(args: argparse.Namespace) -> int:
    from orchestrator.figures import plot_run

    path = plot_run(args.run, args.variables, args.out)
    print(f"figure: {path}")
    return 0


# ---------------------------------------------------------------------------------- validate
def _configure_validate(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", type=Path, help="an .fmu, or an .ssd/.ssp (every FMU in it)")
    p.add_argument(
        "--role",
        choices=["vehicle", "road", "bridge", "traffic"],
        default=None,
        help="interface contract to check (default: from name or variables)",
    )


def _run_validate(args: argparse.Namespace) -> int:
    from orchestrator.validate import validate_path

    problems = validate_path(args.path, args.role)
    for line in problems:
        print(line)
    print(f"{args.path}: " + ("OK" if not problems else f"{len(problems)} problem(s)"))
    return 1 if problems else 0


# ---------------------------------------------------------------------------------- export
def _configure_export(p: argparse.ArgumentParser) -> None:
    p.add_argument("system", type=Path, help=SYSTEM_HELP)
    p.add_argument("--out", type=Path, default=None, help="FMU file (default <system>.fmu)")
    p.add_argument("--step", type=float, default=None, help="fixed step of the container, s")


def _run_export(args: argparse.Namespace) -> int:
    from orchestrator.compose import ensure_fmus
    from orchestrator.export import export_fmu
    from orchestrator.ssp import read_system

    system = read_system(find_system(args.system))
    ensure_fmus(system)
    print(export_fmu(system, args.out or Path(f"{args.system.stem}.fmu"), step=args.step))
    return 0


_COMMANDS.update(
    {
        "build": (
            "build every FMU under fmus/ into the cache (skips unchanged ones)",
            (_configure_build, _run_build),
        ),
        "info": (
            "list components, variables and connections of a system",
            (_configure_info, _run_info),
        ),
        "run": ("run a co-simulation of an SSP system", (_configure_run, _run_run)),
        "plot": ("plot the recorded variables of a run", (_configure_plot, _run_plot)),
        "validate": (
            "fmpy validation and our interface contract, for an FMU or every FMU of an SSP",
            (_configure_validate, _run_validate),
        ),
        "export-fmu": (
            "pack an SSP system into one co-simulation FMU (fmpy's FMU container)",
            (_configure_export, _run_export),
        ),
    }
)


def _command_names() -> set[str]:
    _load_domain_commands()
    return set(_COMMANDS)


def _load_domain_commands() -> None:
    """Merge the domain subcommands of orchestrator.studies.commands."""
    from orchestrator.studies.commands import COMMANDS

    _COMMANDS.update(COMMANDS)


class _Parser(argparse.ArgumentParser):
    """argparse with a bad command line reported as every other user error: one line."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"vbi: error: {self.prog}: {message} (see {self.prog} --help)\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argparse tree of ``vbi``; with ``only``, the options of that command alone (the
    others are listed, not configured: a domain command's options import its modules)."""
    _load_domain_commands()
    parser = _Parser(prog="vbi", description="Vehicle-bridge interaction as an FMI co-simulation.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (help_text, (configure, _)) in _COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument(
            "--debug",
            action="store_true",
            default=argparse.SUPPRESS,
            help="show tracebacks of errors",
        )
        if only is None or name == only:
            configure(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``vbi`` console script."""
    from orchestrator.interrupt import Interrupted

    words = sys.argv[1:] if argv is None else list(argv)
    command = next((w for w in words if not w.startswith("-")), None)
    parser = build_parser(command if command in _command_names() else None)
    args = parser.parse_args(argv)  # a bad command line exits 2 here (_Parser.error)
    _, (_, run) = _COMMANDS[args.command]
    try:
        return run(args)
    except (VbiError, OSError) as exc:
        # an OSError that reaches here is the environment's (an output folder that is
        # read-only or full), not a bug: one line too
        if args.debug:
            raise
        text = describe_os_error(exc) if isinstance(exc, OSError) else str(exc)
        print(f"vbi: error: {text}", file=sys.stderr)
        return 2
    except Interrupted as exc:
        print(f"vbi: {exc}", file=sys.stderr)
        return 128 + exc.signum
    except KeyboardInterrupt:
        print("vbi: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
