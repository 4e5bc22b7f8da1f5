"""The service-year study's case function: one (year, α, ρ, replicate) of traffic on the bridge.

``run_case(spec, workdir)`` is what ``vbi study`` maps over the grid (docs/study.md):

1. the road of the year: φ(n0) of the calibrated deterioration model (ssp/params/
   road_deterioration.ssv, eq. 24) at ``spec.year`` and ``spec.alpha``, capped at the top of
   class E as the Road FMU caps it; the road's random phases come from the replicate's road seed,
   so year t's road is year 1's road scaled (common random numbers, docs/road.md);
2. EDWL path (default): the database of that road seed, built once at the reference level
   ``PHI_REF`` (``prepare`` builds them all before the sweep), scaled by sqrt(φ_t/φ_ref)
   (a linear-vehicle assumption, quantified in docs/traffic_on_bridge.md);
   coupled path: every vehicle its own FMU on the road of the year;
3. two-lane CA traffic at occupancy ``spec.rho`` with the replicate's traffic seed, for
   ``DURATION`` s on the 5-span bridge; recorded: Rd(t) = span[j].w_mid and Rs(t) = the static
   response to the static wheel loads, of every span;
4. returned: the peaks per span (``impact.response_summary``), the first vertical frequency of
   the bridge, the road level, short histories for the figures, and on the EDWL path the share
   of the scaled database where wheels would lift off (``Database.lift_off_shares``, per type
   too) with an ``invalid_reason`` when it exceeds ``edwl.LIFT_OFF_LIMIT``: the linear scaling
   holds only for wheels that stay on the road.

A case process reads its database once (``ensure_database`` returns it read); the WheelLoads
FMU then reads the file it is given.
"""

from __future__ import annotations

import fcntl
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.paths import EDWL_CACHE
from orchestrator.simulate import simulate
from orchestrator.studies.catalogue import bridge_first_vertical_frequency, ssv
from orchestrator.studies.edwl import GRIDS, LIFT_OFF_LIMIT, Database, road_phi
from orchestrator.studies.edwl_build import build_database
from orchestrator.studies.grid import CaseSpec, StudyError, derive_seed
from orchestrator.studies.impact import response_summary
from orchestrator.studies.systems import traffic_record_patterns, traffic_system

PHI_REF = 5e-6  # m^3, class A (paper convention, n0 = 1/(2π)): the databases' road level
DURATION = 40.0  # s of traffic per case (after the CA's own warm-up)
STEP_EDWL = 5e-3  # s: the bridge is the only dynamic model (docs/traffic_on_bridge.md)
STEP_COUPLED = 1e-3  # s: the vehicle–bridge loop
HISTORY_POINTS = 400
#: where the databases are kept (``orchestrator.paths``: VBI_EDWL_CACHE moves it, for a
#: benchmark's fresh cache or a shared disk for the workers of a remote cluster)
CACHE = EDWL_CACHE


def road_parameters(road_seed: int) -> dict[str, Any]:
    """Road FMU parameters of a replicate, roughness from the deterioration model."""
    return {**ssv("road_deterioration"), "seed": int(road_seed), "roughness_mode": 1}


def database_road(road_seed: int) -> dict[str, Any]:
    """The road a database is built on: the replicate's phases at the reference level."""
    return {
        **road_parameters(road_seed),
        "roughness_mode": 2,
        "phi_n0_given": PHI_REF,
    }


def database_path(road_seed: int, grid: str) -> Path:
    return CACHE / f"edwl-road{road_seed}-{grid}.npz"


def ensure_database(
    road_seed: int, grid: str = "full", serial: bool = True, n_workers: int = 2
) -> Database:
    """The replicate's database, built unless it exists (one builder at a time, file lock).

    ``grid`` names one of ``edwl.GRIDS``: "full" (edwl's default speed grid and tyre
    entries), "quick" (``edwl.QUICK``) or "one_speed" (tests).
    """
    if grid not in GRIDS:
        raise StudyError(f"study: case option edwl_grid = {grid!r} is not one of "
                         f"{sorted(GRIDS)}")  # fmt: skip
    out = database_path(road_seed, grid)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        return build_database(
            out, database_road(road_seed), GRIDS[grid], serial=serial, n_workers=n_workers
        )


def road_seed(spec: CaseSpec) -> int:
    """The road's seed: the replicate's, or with option ``one_road`` the study's own road
    (every replicate drives the same road; only traffic and tyre paths vary)."""
    if spec.options.get("one_road"):
        return derive_seed(spec.study_seed, "road", {})
    return spec.seeds()["road"]


def prepare(cases: Sequence[CaseSpec], serial: bool = False, n_workers: int | None = None) -> None:
    """Build the databases of every replicate the EDWL cases need, before the sweep."""
    needed = {
        (road_seed(c), str(c.options.get("edwl_grid", "full"))) for c in cases if c.path == "edwl"
    }
    for seed, grid in sorted(needed):
        ensure_database(seed, grid, serial=serial, n_workers=n_workers or 2)


def run_case(spec: CaseSpec, workdir: Path) -> dict[str, Any]:
    """One case of the study (module docstring); pure: the result depends on ``spec`` only."""
    seeds = spec.seeds()
    duration = float(spec.options.get("duration", DURATION))
    # the road of the year, as the Road FMU itself makes it (deterioration model and cap)
    year_road = {**road_parameters(road_seed(spec)), "year": float(spec.year),
                 "alpha": float(spec.alpha)}  # fmt: skip
    phi = road_phi(year_road)
    if spec.path == "edwl":
        step = float(spec.options.get("step", STEP_EDWL))
        grid = str(spec.options.get("edwl_grid", "full"))
        database = ensure_database(road_seed(spec), grid)
        road = database_road(road_seed(spec))
        scale = database.scale_for(year_road)
    else:
        step = float(spec.options.get("step", STEP_COUPLED))
        database, scale, road = None, 1.0, year_road
    builder = traffic_system(
        f"case-{spec.case_id}",
        rho=spec.rho,
        seed=seeds["traffic"],
        path=spec.path,
        road=road,
        database=database,
        scale=scale,
        stop=duration,
        step=step,
    )
    run = simulate(builder, traffic_record_patterns(), step=step, stop=duration)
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
    if database is not None:
        result.update(_edwl_validity(database, scale))
    result["bridge.f1_vertical_hz"] = bridge_first_vertical_frequency()
    result["road.phi_n0"] = phi
    result["road.scale"] = scale
    result["assumptions"] = [
        f"{duration:g} s of CA traffic per case after the automaton's warm-up; step {step:g} s",
        "EDWL databases at phi_ref = 5e-6 m^3 scaled by sqrt(phi_t/phi_ref) (linear vehicles);"
        " valid while the scaled loads keep the wheels on the road (lift-off share <= "
        f"{LIFT_OFF_LIMIT:g} of the deck samples), cases beyond are flagged, not fitted"
        if spec.path == "edwl"
        else "fully coupled: every vehicle its own FMU on the road of the year",
        "road roughness capped at the top of class E (2.048e-3 m^3) where eq. 24 exceeds it",
    ]
    if spec.path == "edwl" and grid.startswith("quick"):
        result["assumptions"].append(
            "quick EDWL grid (speeds 22.5-37.5 m/s, one tyre-path entry): slower vehicles get "
            "the 22.5 m/s loads scaled to zero at rest; max deflections within 0.03 % of the "
            "finer grid at rho 0.15, 1.3 % at rho 0.30 (docs/traffic_on_bridge.md section 7)"
        )
    if database is not None:
        rigid = sorted(set(database.table.types) - set(database.coupled_types))
        if rigid:
            result["assumptions"].append(
                f"database runs of vehicle types {rigid} over a rigid deck (their loads feel the "
                "bridge by 1-2 % rms; IM within 0.001 of coupled runs in the quick study, "
                "docs/traffic_on_bridge.md section 3)"
            )
    return result


def _edwl_validity(database: Database, scale: float) -> dict[str, Any]:
    """Lift-off shares of the scaled database and, above the limit, why the case is invalid."""
    shares = database.lift_off_shares(scale)
    out: dict[str, Any] = {"edwl.database": database.path.name}
    out.update({f"edwl.lift_off_share.{name}": v for name, v in shares.items()})
    worst = max(shares, key=shares.__getitem__)
    out["edwl.lift_off_share"] = shares[worst]
    if shares[worst] > LIFT_OFF_LIMIT:
        out["invalid_reason"] = (
            f"EDWL outside its validity: scaled by {scale:.3g} from the class-A database, the "
            f"{worst} wheels lift off in {shares[worst]:.1%} of the deck samples (clipped at "
            "zero, so their mean load exceeds their weight); use --path coupled here"
        )
    return out
