"""The service-year study's case function: one (year, α, ρ, replicate) of traffic on the bridge.

``run_case(spec, workdir)`` is what ``vbi study`` maps over the grid (docs/study.md):

1. the road of the year: φ(n0) of the calibrated deterioration model (ssp/params/
   road_deterioration.ssv, eq. 24) at ``spec.year`` and ``spec.alpha``, capped at the top of
   class E as the Road FMU caps it; the road's random phases come from the replicate's road
   seed, so year t's road is year 1's road, rougher (common random numbers, docs/road.md);
2. fleet path (default): every vehicle of the traffic driven over that road by the WheelLoads
   FMU, each with its own speed history (its dynamic wheel loads, lift-off included), on the
   deck's motion under its wheels fed back from the bridge (fully coupled, every vehicle in one
   FMU); edwl path: the same without the feedback (the one-way equivalent dynamic wheel loads;
   docs/traffic_on_bridge.md measures what that misses); coupled path: every vehicle its own
   FMU on that road, the deck's motion fed back;
3. two-lane CA traffic at occupancy ``spec.rho`` with the replicate's traffic seed, for
   ``DURATION`` s on the 5-span bridge; recorded: Rd(t) = span[j].w_mid and Rs(t) = the static
   response to the static wheel loads, of every span;
4. returned: the peaks per span (``impact.response_summary``), the first vertical frequency of
   the bridge, the road's level and class, short histories for the figures, and on the fleet
   and edwl paths the share of the wheel-steps on the deck with a wheel in the air.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path
from typing import Any

import numpy as np

from fmus.road.model import Roughness
from fmus.road.parameters import ROAD_PARAMETERS, road_roughness
from orchestrator.build import content_hash
from orchestrator.paths import PACKAGE_ROOT, SSP_DIR
from orchestrator.simulate import simulate
from orchestrator.studies.catalogue import (
    ADAPTERS,
    BRIDGE,
    ROAD,
    TRAFFIC,
    WHEELLOADS,
    bridge_first_vertical_frequency,
    ssv,
)
from orchestrator.studies.grid import CaseSpec, StudyError, derive_seed
from orchestrator.studies.impact import response_summary
from orchestrator.studies.systems import traffic_record_patterns, traffic_system

DURATION = 40.0  # s of traffic per case (after the CA's own warm-up)
STEP_FLEET = 5e-3  # s: the bridge's step; the vehicles sub-step at 1 ms in the WheelLoads FMU
STEP_COUPLED = 1e-3  # s: the vehicle–bridge loop of one FMU per vehicle
#: the master's engine of a case: the FMUs through the FMI calls, made from the compiled
#: step, their array values moved by the pyshim in C; ``--option engine=in-process`` steps our
#: FMUs' slaves in this process instead, the same numbers to the bit
#: (tests/system/test_study_real_case.py) in about the same time (benchmarks/bench_headline.py)
ENGINE = "fmi"
HISTORY_POINTS = 400
PATH_ASSUMPTIONS = {
    "fleet": "fully coupled: every vehicle driven over the road of the year with its own "
    "speed history (vehicle sub-steps of 1 ms, lift-off included) on the deck's motion under "
    "its wheels, all vehicles in the WheelLoads FMU (docs/traffic_on_bridge.md)",
    "edwl": "EDWL, one-way: every vehicle driven over the road of the year with its own speed "
    "history (vehicle sub-steps of 1 ms, lift-off included), the deck rigid to the vehicles "
    "(docs/traffic_on_bridge.md measures what the missing feedback costs)",
    "coupled": "fully coupled: every vehicle its own FMU on the road of the year",
}


#: the modules that build, run and read a case's system (beside the FMUs and parameter sets)
CASE_MODULES = (
    "orchestrator/studies/cases.py", "orchestrator/studies/systems.py",
    "orchestrator/studies/catalogue.py", "orchestrator/studies/grid.py",
    "orchestrator/studies/impact.py", "orchestrator/master.py", "orchestrator/fmu.py",
    "orchestrator/inprocess.py", "orchestrator/simulate.py", "orchestrator/compose.py",
    "orchestrator/ssp.py",
)  # fmt: skip


def code_version() -> str:
    """A digest of everything that computes a case: the content of every FMU a case may use
    (``orchestrator.build.content_hash``: their Python, kernels, data), the parameter sets of
    ssp/params and the modules of ``CASE_MODULES``. A study reuses a stored case only if it
    was computed by this version (``orchestrator.sweep``)."""
    digest = hashlib.sha256()
    for adapter in sorted({BRIDGE, ROAD, TRAFFIC, WHEELLOADS, *ADAPTERS.values()}):
        digest.update(content_hash(PACKAGE_ROOT / adapter, {}).encode())
    for path in [*sorted((SSP_DIR / "params").glob("*.ssv")),
                 *(PACKAGE_ROOT / m for m in CASE_MODULES)]:  # fmt: skip
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


#: the options a case takes (``vbi study --option KEY=VALUE``): type, what it sets
CASE_OPTIONS: dict[str, tuple[type | tuple[type, ...], str]] = {
    "duration": ((int, float), f"s of traffic per case (> 0, default {DURATION:g})"),
    "step": ((int, float), "communication step, s (> 0; default 5 ms, 1 ms coupled)"),
    "one_road": (bool, "every replicate drives the study's one road (default false)"),
    "common_random_numbers": (bool, "replicates keep their road and traffic over years, α "
                              "(default true; orchestrator.studies.grid)"),
    "engine": (str, f"the master's engine: fmi or in-process (default {ENGINE})"),
    "traffic_set": (str, "the CA's parameter set in ssp/params (default traffic_paper)"),
}  # fmt: skip


def check_options(options: dict[str, Any]) -> None:
    """A StudyError naming the first unknown or bad option (``CASE_OPTIONS``)."""
    for key, value in options.items():
        if key not in CASE_OPTIONS:
            raise StudyError(
                f"study: --option {key}={value!r}: unknown option; known: "
                + ", ".join(CASE_OPTIONS)
            )
        kind, text = CASE_OPTIONS[key]
        if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
            raise StudyError(f"study: --option {key}={value!r}: must be {text}")
        if key in ("duration", "step") and not (math.isfinite(value) and value > 0):
            raise StudyError(f"study: --option {key}={value!r}: must be > 0")
        if key == "engine" and value not in ("fmi", "in-process"):
            raise StudyError(f"study: --option engine={value!r}: must be fmi or in-process")
        if key == "traffic_set" and not (SSP_DIR / "params" / f"{value}.ssv").is_file():
            raise StudyError(f"study: --option traffic_set={value!r}: no ssp/params/{value}.ssv")


def road_parameters(road_seed: int) -> dict[str, Any]:
    """Road FMU parameters of a replicate, roughness from the deterioration model."""
    return {**ssv("road_deterioration"), "seed": int(road_seed), "roughness_mode": 1}


def road_seed(spec: CaseSpec) -> int:
    """The road's seed: the replicate's, or with option ``one_road`` the study's own road
    (every replicate drives the same road; only traffic and tyre paths vary)."""
    if spec.options.get("one_road"):
        return derive_seed(spec.study_seed, "road", {})
    return spec.seeds()["road"]


def road_roughness_of(road: dict[str, Any]) -> Roughness:
    """The roughness (φ(n0), class) of the Road FMU's parameters ``road``, as the FMU makes it."""
    defaults = {name: default for name, default, *_ in ROAD_PARAMETERS}
    return road_roughness({**defaults, **road})


def run_case(spec: CaseSpec, workdir: Path) -> dict[str, Any]:
    """One case of the study (module docstring); pure: the result depends on ``spec`` only."""
    check_options(dict(spec.options))
    seeds = spec.seeds()
    duration = float(spec.options.get("duration", DURATION))
    # the road of the year, as the Road FMU itself makes it (deterioration model and cap)
    road = {**road_parameters(road_seed(spec)), "year": float(spec.year),
            "alpha": float(spec.alpha)}  # fmt: skip
    rough = road_roughness_of(road)
    fleet = spec.path in ("fleet", "edwl")  # the WheelLoads FMU drives the vehicles
    default_step = STEP_FLEET if fleet else STEP_COUPLED
    step = float(spec.options.get("step", default_step))
    builder = traffic_system(
        f"case-{spec.case_id}",
        rho=spec.rho,
        seed=seeds["traffic"],
        path=spec.path,
        road=road,
        stop=duration,
        step=step,
        tyre_seed=seeds["tyre"],
        traffic_set=str(spec.options.get("traffic_set", "traffic_paper")),
    )
    record = traffic_record_patterns()
    if fleet:
        record += ["wheelloads.lift_off_steps", "wheelloads.wheel_steps"]
    run = simulate(
        builder, record, step=step, stop=duration, engine=spec.options.get("engine", ENGINE)
    )
    w = run.stack("bridge.span[{}].w_mid")
    ws = run.stack("bridge_static.span[{}].w_mid_static")
    v = run.stack("bridge.span[{}].v_mid")
    spans = range(1, w.shape[0] + 1)
    result: dict[str, Any] = response_summary(w, ws, run.times)
    for j in spans:
        result[f"span[{j}].v_mid.max_abs"] = float(np.max(np.abs(v[j - 1])))
    every = max(1, len(run.times) // HISTORY_POINTS)
    result["histories"] = {
        "t": run.times[::every].tolist(),
        **{f"span[{j}].w_mid": w[j - 1, ::every].tolist() for j in spans},
        **{f"span[{j}].v_mid": v[j - 1, ::every].tolist() for j in spans},
    }
    if fleet:
        in_air = float(run["wheelloads.lift_off_steps"][-1])
        counted = float(run["wheelloads.wheel_steps"][-1])
        result["lift_off_share"] = in_air / counted if counted else 0.0
    result["bridge.f1_vertical_hz"] = bridge_first_vertical_frequency()
    result["road.phi_n0"] = rough.phi_n0
    result["road.phi_n0_model"] = rough.phi_n0_model
    result["road.class"] = rough.road_class
    result["assumptions"] = [
        f"{duration:g} s of CA traffic per case after the automaton's warm-up; step {step:g} s",
        PATH_ASSUMPTIONS[spec.path],
        "road roughness capped at the top of class E (2.048e-3 m^3) where eq. 24 exceeds it"
        + (
            f": capped in this year (eq. 24 gives {rough.phi_n0_model:.3g} m^3)"
            if rough.capped
            else ""
        ),  # fmt: skip
    ]
    return result
