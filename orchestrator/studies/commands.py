"""The domain subcommands of ``vbi``: figures, traffic-bridge systems, the study.

Each entry of ``COMMANDS`` is ``name: (help, (configure(parser), run(args) -> exit code))``,
merged into the CLI by ``orchestrator.cli``. The arguments are declared here; each command's
work is done by the module it concerns, imported when the command runs (the only
function-local imports of the domain layer): those modules load numpy, scipy and fmpy, and the
figures matplotlib, which ``vbi --help`` and the generic commands do not need (0.1 s to start
instead of about 1.5 s).
"""

from __future__ import annotations

import argparse
import importlib
import math
from pathlib import Path

from orchestrator.errors import VbiError
from orchestrator.paths import results_dir
from orchestrator.ssp import write_ssv
from orchestrator.studies.grid import MAX_SEED, PATHS, StudyGrid
from orchestrator.sweep import scheduler_address, worker_count

FIGURES = {
    "road": "orchestrator.studies.road_figures:write_road_figures",
    "traffic": "orchestrator.studies.traffic_figures:write_traffic_figures",
}


def _configure_figures(p: argparse.ArgumentParser) -> None:
    p.add_argument("component", choices=sorted(FIGURES), help="whose figures")
    p.add_argument("--out", type=Path, default=None, help="folder (default ./results/figures-<c>)")


def _run_figures(args: argparse.Namespace) -> int:
    module, func = FIGURES[args.component].split(":")  # matplotlib, when asked for
    out = args.out or results_dir() / f"figures-{args.component}"
    out.mkdir(parents=True, exist_ok=True)
    for path in getattr(importlib.import_module(module), func)(out):
        print(path)
    return 0


# ------------------------------------------------------------------ vbi system traffic
def _road_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--road-seed", type=int, default=1, help="seed of the road's phases")
    level = p.add_mutually_exclusive_group()
    level.add_argument("--phi", type=float, default=None, help="phi(n0), m^3 (n0 = 1/(2 pi))")
    level.add_argument("--year", type=float, default=None, help="service year (eq. 24)")
    level.add_argument("--road-class", type=int, default=None, help="class 1..5 = A..E")
    p.add_argument("--alpha", type=float, default=0.0, help="traffic growth rate (with --year)")


def _road(args: argparse.Namespace, default_phi: float | None = 5e-6) -> dict:
    road: dict = {"seed": args.road_seed}
    if args.year is not None:
        road.update(roughness_mode=1, year=args.year, alpha=args.alpha)
    elif args.road_class is not None:
        road.update(roughness_mode=3, class_given=args.road_class)
    elif args.phi is not None or default_phi is not None:
        road.update(roughness_mode=2, phi_n0_given=args.phi or default_phi)
    return road


def _configure_system(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="kind", required=True, metavar="KIND")
    t = sub.add_parser(
        "traffic",
        help="stochastic traffic on the 5-span bridge (fleet, one-way EDWL, or per vehicle)",
        description="Write the SSD of a traffic-bridge system (run it with `vbi run`).",
    )
    level = t.add_mutually_exclusive_group()
    level.add_argument("--scenario", choices=["smooth", "median", "busy"], default=None,
                       help="occupancy 0.07, 0.15, 0.30 (default median)")  # fmt: skip
    level.add_argument("--rho", type=float, default=None, help="occupancy of the CA")
    t.add_argument("--seed", type=int, default=1, help="traffic seed")
    t.add_argument("--traffic-set", default="traffic_paper",
                   help="the CA's parameter set in ssp/params: traffic_paper (calibrated to the "
                        "paper's table 1, default) or traffic_uncalibrated")  # fmt: skip
    t.add_argument("--path", choices=PATHS, default="fleet",
                   help="fleet: every vehicle in the WheelLoads FMU, two-way coupled (default); "
                        "edwl: the same one-way; coupled: one FMU per vehicle")  # fmt: skip
    _road_arguments(t)
    t.add_argument("--tyre-seed", type=int, default=1, help="seed of the trucks' S paths")
    t.add_argument("--stop", type=float, default=60.0, help="stop time, s")
    t.add_argument("--step", type=float, default=None,
                   help="communication step, s (default 1 ms coupled, else 5 ms)")  # fmt: skip
    for name in ("heavy", "light", "car"):
        t.add_argument(f"--slots-{name}", type=int, default=None,
                       help=f"{name} slots (default: sized for the run)")  # fmt: skip
    t.add_argument("--out", type=Path, default=None, help="SSD (default ./results/systems/...)")


def _run_system(args: argparse.Namespace) -> int:
    from orchestrator.studies.catalogue import SCENARIOS
    from orchestrator.studies.systems import traffic_system

    rho = args.rho if args.rho is not None else SCENARIOS[args.scenario or "median"]
    road = _road(args)
    step = args.step if args.step is not None else (1e-3 if args.path == "coupled" else 5e-3)
    _check_system_arguments(rho, args.stop, step, road, args.seed, args.tyre_seed)
    counts = [args.slots_heavy, args.slots_light, args.slots_car]
    n_slots = None
    if any(c is not None for c in counts):
        if any(c is None for c in counts):
            raise VbiError("vbi system traffic: give all of --slots-heavy/-light/-car or none")
        n_slots = dict(zip(("n_slots_heavy", "n_slots_light", "n_slots_car"), counts, strict=True))
    name = f"traffic_r{rho:g}_s{args.seed}_{args.path}"
    builder = traffic_system(
        name, rho=rho, seed=args.seed, path=args.path, road=road, stop=args.stop, step=step,
        n_slots=n_slots, tyre_seed=args.tyre_seed, traffic_set=args.traffic_set,
    )  # fmt: skip
    out = args.out or results_dir() / "systems" / f"{name}.ssd"
    path = builder.write(out)
    ssv = write_scenario_ssv(builder, path.with_suffix(".ssv"))
    print(path)
    print(ssv)
    print(f"run it: vbi run {path} --record 'bridge.span[*].w_mid' ...")
    return 0


def _check_system_arguments(rho: float, stop: float, step: float, road: dict, *seeds: int) -> None:
    """A VbiError naming the first argument of ``vbi system traffic`` the system could not run
    with (checked here, before a file is written, rather than by ``vbi run`` later)."""
    from fmus.road.parameters import ROAD_PARAMETERS, road_model

    where = "vbi system traffic"
    if not (math.isfinite(rho) and 0.0 < rho < 1.0):
        raise VbiError(f"{where}: --rho {rho!r} must be an occupancy in (0, 1)")
    for name, value in (("--stop", stop), ("--step", step)):
        if not (math.isfinite(value) and value > 0):
            raise VbiError(f"{where}: {name} {value!r} s must be > 0")
    for name, value in zip(("--seed", "--tyre-seed", "--road-seed"),
                           (*seeds, road["seed"]), strict=True):  # fmt: skip
        if not 0 <= value <= MAX_SEED:
            raise VbiError(f"{where}: {name} {value} must be in [0, {MAX_SEED}] (FMI Integer)")
    defaults = {name: default for name, default, *_ in ROAD_PARAMETERS}
    try:
        road_model({**defaults, **road}, component=f"{where}: road")
    except ValueError as exc:
        raise VbiError(str(exc)) from None


def write_scenario_ssv(builder: object, path: Path) -> Path:
    """The scenario's parameters (instance.variable) as an SSV: traffic, road, WheelLoads.

    The SSD holds the same values inline; this set names them as ``vbi run --set`` takes them.
    """
    params = {}
    for inst in ("traffic", "road", "wheelloads"):
        comp = builder.components.get(inst)
        if comp is None:
            continue
        for key, value in comp.parameters.items():
            # the WheelLoads' own: its road and the trucks' seed (not the vehicle data sets)
            if inst != "wheelloads" or key == "seed" or key.startswith("road."):
                params[f"{inst}.{key}"] = value
    write_ssv(params, path, name=path.stem)
    return path


# ------------------------------------------------------------------ vbi study
def configure_study(p: argparse.ArgumentParser) -> None:
    """Arguments of ``vbi study``."""
    d = StudyGrid()
    p.add_argument(
        "--name",
        default=None,
        help="study folder ./results/<name> (default: 'study', 'quick' with --quick)",
    )
    p.add_argument("--out", type=Path, default=None, help="study folder (overrides --name)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="the main job, the paper's table 5: years 1-20, alpha 0,3%%,5%%, rho 0.15, 3 seeds",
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
        default="fleet",
        help="fleet: every vehicle in the WheelLoads FMU, two-way coupled (default); edwl: "
        "the same one-way (equivalent dynamic wheel loads); coupled: one FMU per vehicle",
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
        default=None,
        metavar="MODULE:NAME",
        help="the case function (default: the project's, orchestrator.studies.cases:run_case)",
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
        default=None,
        type=scheduler_address,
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


def _run_study(args: argparse.Namespace) -> int:
    from orchestrator.studies.study import run_command

    return run_command(args)


COMMANDS = {
    "figures": (
        "figures of a component: road (profiles, PSD, deterioration) or traffic (space-time)",
        (_configure_figures, _run_figures),
    ),
    "system": (
        "write the SSD of a system: traffic on the 5-span bridge (coupled, fleet or EDWL)",
        (_configure_system, _run_system),
    ),
    "study": (
        "the service-year impact-factor study (grid on Dask, resumable, HTML report)",
        (configure_study, _run_study),
    ),
}
