"""Building an EDWL database: its single-vehicle runs, on the sweep, assembled into one file.

``build_database(out, road, grid)`` runs every case of a ``edwl.DatabaseGrid`` on ``road``
through ``orchestrator.sweep.run_sweep`` (resumable, serial or on a Dask LocalCluster) and
writes one NPZ (``fmus.wheelloads.model.EdwlTable``); it returns at once when ``out`` exists
with the same metadata. ``run_edwl_case`` is one run (the sweep's case function): the system
of ``systems.single_vehicle_system`` through the master, by its in-process engine ("direct":
our FMUs' Python code called in this process) or through FMI ("fmu"), the same numbers bit
for bit (tests/system/test_edwl_direct.py).
"""

from __future__ import annotations

import json
import logging
import shutil
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from fmus.wheelloads.model import EdwlTable
from orchestrator.errors import VbiError
from orchestrator.simulate import simulate
from orchestrator.studies.catalogue import TYPES
from orchestrator.studies.edwl import (
    ENGINES,
    Database,
    DatabaseGrid,
    EdwlCase,
    assemble,
    differing_keys,
    vehicle_defaults,
)
from orchestrator.studies.systems import single_vehicle_system
from orchestrator.sweep import run_sweep

log = logging.getLogger("vbi.edwl")


def run_edwl_case(case: EdwlCase, workdir: Path | None = None) -> dict[str, Any]:
    """Run one vehicle over the bridge (fully coupled, or over a rigid deck if
    ``case.rigid_deck``); return its dynamic loads on the grid.

    Returns
    -------
    dict
        ``dFz``, ``dFy``: (n_wheels, n_x) lists, N, contact force minus static load against
        the front-axle position ``case.grid`` (linear interpolation of the 1 ms samples);
        ``s_path``: [amplitude m, wavelength m, phase rad] of the truck's drawn path (zeros
        for a quarter car); ``w_mid_max_abs``: max |w_mid| of each span, m (zeros on a rigid
        deck); ``steps``, ``wall_time_s``.
    """
    started = time.perf_counter()
    if case.engine in ENGINES:
        run = run_fmu(case, engine="in-process" if case.engine == "direct" else "fmi")
    else:
        raise VbiError(f"EDWL case {case.case_id}: engine {case.engine!r} is not one of "
                       f"{ENGINES}")  # fmt: skip
    geometry = vehicle_defaults()[case.vtype]
    x = run["x"]
    grid = case.grid
    if x[0] > grid[0] or x[-1] < grid[-1]:
        raise VbiError(f"EDWL case {case.case_id}: run covers x {x[0]:.2f}..{x[-1]:.2f} m, "
                       f"not the grid {grid[0]:.2f}..{grid[-1]:.2f} m")  # fmt: skip
    dfz = [
        np.interp(grid, x, run["Fz"][i] - geometry.static_load[i]) for i in range(geometry.n_wheels)
    ]
    dfy = [np.interp(grid, x, run["Fy"][i]) for i in range(geometry.n_wheels)]
    return {
        "dFz": np.array(dfz),
        "dFy": np.array(dfy),
        "s_path": [float(a) for a in run["s_path"]],
        "w_mid_max_abs": [float(a) for a in np.max(np.abs(run["w_mid"]), axis=1)],
        "steps": run["steps"],
        "wall_time_s": time.perf_counter() - started,
    }


def run_fmu(case: EdwlCase, engine: str = "fmi") -> dict[str, Any]:
    """One case through the master: every FMU through FMI, or (``engine="in-process"``, the
    "direct" engine) our FMUs' own Python code called in this process, the same numbers.

    Returns ``x`` (n,) front-axle position, m; ``Fz``, ``Fy`` (n_wheels, n) wheel loads on
    the deck, N (+ down, + left); ``w_mid`` (n_spans, n) mid-span deflections, m; ``s_path``
    [amplitude m, wavelength m, phase rad] (zeros for a quarter car); ``steps``.
    """
    truck = TYPES[case.vtype].model == "truck18"
    record = ["traffic.slot[1].x", "vehicle1.wheel[*].Fz", "vehicle1.wheel[*].Fy"]
    if not case.rigid_deck:
        record.append("bridge.span[*].w_mid")
    if truck:
        record += ["vehicle1.s_amplitude", "vehicle1.s_wavelength", "vehicle1.s_phase"]
    run = simulate(single_vehicle_system(case), record, step=case.step, engine=engine)
    s_path = [0.0, 0.0, 0.0]
    if truck:
        s_path = [float(run[f"vehicle1.s_{k}"][-1]) for k in ("amplitude", "wavelength", "phase")]
    if case.rigid_deck:  # no bridge in the run: the deck stayed where it was
        w_mid = np.zeros((len(case.spans), run.times.size))
    else:
        w_mid = run.stack("bridge.span[{}].w_mid")
    return {
        "x": run["traffic.slot[1].x"],
        "Fz": run.stack("vehicle1.wheel[{}].Fz"),
        "Fy": run.stack("vehicle1.wheel[{}].Fy"),
        "w_mid": w_mid,
        "s_path": s_path,
        "steps": run.steps,
    }


def _fmu_hashes(cases: list[EdwlCase]) -> dict[str, str]:
    """Build every FMU the cases use (here, once, before any worker starts); their hashes.

    The hashes go into the metadata, so a database is rebuilt when the physics changes. The
    Traffic FMU is left out: in these runs it only moves the vehicle at x0 + v t (the direct
    engine does not run it), and its code changes with the automaton's.
    """
    hashes = {}
    for vtype in sorted({c.vtype for c in cases}):
        builder = single_vehicle_system(next(c for c in cases if c.vtype == vtype))
        for name, comp in builder.components.items():
            if name == "traffic":
                continue
            with zipfile.ZipFile(comp.source_path) as zf:
                info = json.loads(zf.read("resources/build_info.json"))
            hashes[Path(comp.source_path).name] = info["content_hash"]
    return dict(sorted(hashes.items()))


def build_database(
    out: Path,
    road: dict[str, Any],
    grid: DatabaseGrid,
    *,
    serial: bool = False,
    n_workers: int = 2,
    progress: bool = False,
    keep_cases: bool = False,
    engine: str = "direct",
) -> Database:
    """Build (or find) the EDWL database of one road on ``grid``; return it, read once.

    Parameters
    ----------
    out : Path
        The NPZ file. If it exists and its metadata equal this build's, it is returned at
        once; if they differ it is rebuilt (the differing keys are logged).
    road : dict
        Road FMU parameters (seed, roughness as ``phi_n0_given`` with ``roughness_mode`` 2,
        ...): the road of the runs. Reuse for another roughness of the same seed through
        WheelLoads' ``scale`` = sqrt(phi / phi_ref).
    grid : DatabaseGrid
        Speeds, lanes, types, tyre seeds, bridge, step of the runs (``edwl.GRIDS["full"]``
        is the paper's grid).
    serial, n_workers : bool, int
        In this process, or on a Dask LocalCluster of ``n_workers`` processes.
    progress : bool
        Progress bar of the sweep.
    keep_cases : bool
        Keep the per-case records (``<out>.cases/``) after assembling the NPZ.
    engine : str
        How the runs are made (``edwl.ENGINES``): "direct" (default) or "fmu". Both give the
        same loads (to 5e-5 of their peak), so a database is reused whichever engine built it.
    """
    out = Path(out)
    cases = grid.cases(road, engine)
    meta = grid.metadata(road, _fmu_hashes(cases))
    if out.is_file():
        try:
            old = EdwlTable.load(out)
        except ValueError as exc:
            log.warning("edwl: %s is unreadable (%s); rebuilding it", out, exc)
        else:
            differ = differing_keys(old.meta, meta)
            if not differ:
                return Database(out, old)
            log.warning("edwl: %s was built with other %s; rebuilding it", out, differ)
    work = out.with_name(out.name + ".cases")
    started = time.perf_counter()
    report = run_sweep(
        cases,
        run_edwl_case,
        work,
        serial=serial,
        n_workers=n_workers,
        progress=progress,
        desc=f"EDWL {out.name}",
    )
    if not report.complete:
        first = next(iter(report.failed.items()), ("?", "incomplete"))
        raise VbiError(f"edwl: {len(report.failed)} of {len(cases)} cases failed "
                       f"(first: {first[0]}: {first[1]}); see {work}")  # fmt: skip
    results = {r["case_id"]: r["result"] for r in report.records()}
    meta["build"] = {
        "wall_time_s": time.perf_counter() - started,
        "case_wall_time_s": {cid: r["wall_time_s"] for cid, r in results.items()},
        "single_vehicle_w_mid_max_abs": {cid: r["w_mid_max_abs"] for cid, r in results.items()},
        "mode": report.mode,
        "engine": engine,
    }
    table = assemble(cases, results, meta)
    table.save(out)
    if not keep_cases:
        shutil.rmtree(work, ignore_errors=True)
    return Database(out, table)
