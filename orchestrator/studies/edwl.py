"""The EDWL database: dynamic wheel loads of single-vehicle runs, stored for reuse.

Chen & Cai's (2007) equivalent dynamic wheel load approach, as the paper uses it: every vehicle
type crosses the bridge alone, on each lane, at each speed of a grid, with a few tyre-path seeds
for the truck. The truck runs fully coupled (vehicle FMU + Road FMU + Bridge FMU through the
master); the quarter cars drive the same road over a rigid deck (``COUPLED_TYPES``: the bridge
moves their loads by 1-2 % rms). Each wheel's contact force minus its static load is stored
against the front-axle position on a uniform grid over the deck. The WheelLoads FMU
(fmus/wheelloads) then places static + dynamic loads of every traffic vehicle on the bridge,
which is the only dynamic model left in the loop.

This file owns:

- ``vehicle_defaults`` / ``write_vehicle_defaults``: the wheels of the three types from their
  parameter sets through the vehicles' own physics (fmus/wheelloads/vehicle_defaults.json);
- ``EdwlCase`` and ``run_edwl_case``: one single-vehicle run (the sweep's case function);
- ``build_database(out, road, ...)``: all cases through ``orchestrator.sweep.run_sweep``
  (resumable, serial or on a Dask LocalCluster), assembled into one NPZ (``EdwlTable``);
  idempotent: returns at once when ``out`` exists with the same metadata;
- ``load_database(path)``; ``road_phi`` and ``scale_for`` (WheelLoads' ``scale`` for a road of
  another roughness); ``lift_off_shares`` and ``LIFT_OFF_LIMIT`` (where that scaling stops being
  valid); ``subset``, ``QUICK`` and ``GRIDS`` (coarser grids).

docs/traffic_on_bridge.md gives the choices (approach length, step, speed grid) and their cost.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fmus.wheelloads.model import (
    DEFAULTS_FILE,
    SCHEMA,
    TYPE_NAMES,
    EdwlTable,
    VehicleGeometry,
)
from orchestrator.errors import VbiError

log = logging.getLogger("vbi.edwl")

#: vehicle type -> (model of orchestrator.studies.systems, parameter set in ssp/params)
TYPES = {1: ("truck18", "truck18"), 2: ("quarter_car", "light_truck"), 3: ("quarter_car", "sedan")}
#: how a case runs: "direct" steps the FMUs' physics in process (orchestrator.studies.
#: edwl_direct, 2-3x faster), "fmu" the FMUs through the master (the reference, and the way
#: for a vehicle, road or bridge FMU of another tool)
ENGINES = ("direct", "fmu")
#: the CA's speeds (1..5 cells of 7.5 m per 1 s step)
SPEEDS = (7.5, 15.0, 22.5, 30.0, 37.5)
TYRE_SEEDS = (101, 102)
STEP = 1e-3  # s: 2 ms changes the dynamic loads by 1-8 % (docs/traffic_on_bridge.md)
DX = 0.05  # m, front-axle grid
#: approach road of a single-vehicle run, m: the traffic zone's start (systems.TRAFFIC_ZONE),
#: so a vehicle driving at constant speed in traffic has the history of its database run
APPROACH = 150.0
#: types also run on a smooth road (D0): the truck, whose "S" path and bridge-deflection loads
#: are 27 % of its rms dynamic load on a class-A road; the quarter cars' are < 0.4 %
SMOOTH_TYPES = (1,)
#: types whose runs cross the bridge fully coupled; the others drive the road over a rigid deck
#: (no Bridge FMU). The bridge changes a quarter car's loads by 1-2 % rms on the class-A study
#: road and the quick study's IM by <= 0.001 (docs/traffic_on_bridge.md section 3); their D0 is
#: zero, so a coupled run would only scale the deck's part with the roughness as if the road
#: caused it; and the bridge was two thirds of their run time
COUPLED_TYPES = (1,)
#: keys of the Road FMU that set the roughness level only; the rest fix the road's phases
ROUGHNESS_KEYS = {
    "roughness_mode",
    "phi_n0_given",
    "class_given",
    "year",
    "alpha",
    "iri0",
    "eta",
    "snc",
    "esal0",
    "deterioration_form",
    "phi_n0_max",
}


# ------------------------------------------------------------------------ vehicle wheels
def _vehicle_parameters(vtype: int) -> dict[str, Any]:
    from orchestrator.studies.systems import ssv

    return ssv(TYPES[vtype][1])


def vehicle_defaults() -> dict[int, VehicleGeometry]:
    """Static wheel loads and wheel positions of the three types, from the vehicle physics.

    Truck18 (type 1) from ssp/params/truck18.ssv: ``Truck18Model.static_load`` (lever arms),
    ``wheel_offsets`` and ``wheel_lateral``; light truck (2) and sedan (3) from their SSVs:
    ``QuarterCarModel.t0`` on one wheel under the front axle on the lane centre.
    """
    from fmus.vehicles.quarter_car import QuarterCarModel, QuarterCarParams
    from fmus.vehicles.truck18_model import Truck18Model, Truck18Params

    out = {}
    for vtype, (model, _) in TYPES.items():
        params = _vehicle_parameters(vtype)
        if model == "truck18":
            truck = Truck18Model(Truck18Params(**params))
            out[vtype] = VehicleGeometry(
                truck.static_load.copy(), truck.wheel_offsets.copy(), truck.wheel_lateral.copy()
            )
        else:
            car = QuarterCarModel(QuarterCarParams(**params))
            out[vtype] = VehicleGeometry(
                np.array([car.t0]), car.wheel_offsets.copy(), car.wheel_lateral.copy()
            )
    return out


def vehicle_defaults_json() -> dict[str, Any]:
    """The content of fmus/wheelloads/vehicle_defaults.json."""
    types = {}
    for vtype, g in vehicle_defaults().items():
        types[str(vtype)] = {
            "name": TYPE_NAMES[vtype],
            "model": TYPES[vtype][0],
            "parameters": f"ssp/params/{TYPES[vtype][1]}.ssv",
            "static_load": g.static_load.tolist(),
            "offset": g.offset.tolist(),
            "lateral": g.lateral.tolist(),
        }
    return {
        "source": "written by orchestrator.studies.edwl.write_vehicle_defaults() from the "
        "parameter sets through fmus/vehicles (static_load N + down, offset m behind the front "
        "axle, lateral m left of the lane centre)",
        "types": types,
    }


def write_vehicle_defaults(path: Path = DEFAULTS_FILE) -> Path:
    """Regenerate fmus/wheelloads/vehicle_defaults.json (after a vehicle parameter change)."""
    path.write_text(json.dumps(vehicle_defaults_json(), indent=2) + "\n")
    return path


# ------------------------------------------------------------------------ one case
def _canonical(data: Any) -> str:
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


@dataclass(frozen=True)
class EdwlCase:
    """One single-vehicle run of the database.

    ``road`` and ``bridge`` are canonical JSON of the Road and Bridge FMU parameters (so the
    case is hashable and its record shows them); ``entry`` is the tyre-path entry index and
    ``tyre_seed`` the Truck18 ``seed`` of that entry (unused by the quarter cars); a
    ``smooth`` case runs without the Road FMU (a perfectly smooth road: the loads D0 of the
    bridge's deflection and the truck's "S" path alone); a ``rigid_deck`` case runs without the
    Bridge FMU (the vehicle on the road alone, its deck inputs zero: ``COUPLED_TYPES``);
    ``engine`` is how it runs (``ENGINES``).
    """

    vtype: int
    lane: int
    speed: float
    entry: int
    tyre_seed: int
    road: str
    bridge: str
    spans: tuple[float, ...]
    step: float
    dx: float
    x_lo: float
    n_x: int
    approach: float
    smooth: bool = False
    engine: str = "direct"
    rigid_deck: bool = False

    @property
    def case_id(self) -> str:
        tail = "-smooth" if self.smooth else ""
        return f"t{self.vtype}-l{self.lane}-v{self.speed:g}-e{self.entry}{tail}"

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["spans"] = list(self.spans)
        return d

    @property
    def grid(self) -> np.ndarray:
        return self.x_lo + self.dx * np.arange(self.n_x)

    @property
    def stop_time(self) -> float:
        """Run length, s: from the approach's start until the front axle passes the grid's end."""
        return (float(self.grid[-1]) + self.approach) / self.speed + self.step


def single_vehicle_system(case: EdwlCase) -> Any:
    """The SystemBuilder of one case: one vehicle, the road, the bridge (convoy_system)."""
    from orchestrator.studies.systems import Vehicle, convoy_system

    model, _ = TYPES[case.vtype]
    params = _vehicle_parameters(case.vtype)
    if model == "truck18":
        params["seed"] = int(case.tyre_seed)
    x0 = -case.approach
    x_end = float(case.grid[-1])
    vehicle = Vehicle(model, params, lane=case.lane, speed=case.speed, x0=x0, vtype=case.vtype)
    return convoy_system(
        f"edwl_{case.case_id}",
        [vehicle],
        stop=case.stop_time,
        step=case.step,
        spans=list(case.spans),
        bridge_parameters=json.loads(case.bridge),
        road_parameters=None if case.smooth else json.loads(case.road),
        zone=(x0 - 1.0, x_end + 1.0),
        deck=not case.rigid_deck,
    )


def run_edwl_case(case: EdwlCase, workdir: Path | None = None) -> dict[str, Any]:
    """Run one vehicle over the bridge (fully coupled, or over a rigid deck if
    ``case.rigid_deck``); return its dynamic loads on the grid.

    ``case.engine`` "direct" steps the FMUs' physics in this process
    (``orchestrator.studies.edwl_direct``), "fmu" the FMUs through the master; both give the
    same loads to 5e-5 of their peak (tests/system/test_edwl_direct.py).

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
    if case.engine == "direct":
        from orchestrator.studies.edwl_direct import run_direct

        run = run_direct(case)
    elif case.engine == "fmu":
        run = _run_fmu(case)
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


def _index(name: str) -> int:
    return int(name.split("[", 1)[1].split("]", 1)[0])


def _run_fmu(case: EdwlCase) -> dict[str, Any]:
    """One case through the FMUs and the master: the series ``run_direct`` returns."""
    from orchestrator.master import CoSimulation, MasterOptions
    from orchestrator.record import MemoryRecorder

    system = single_vehicle_system(case).system()
    truck = TYPES[case.vtype][0] == "truck18"
    record = ["traffic.slot[1].x", "vehicle1.wheel[*].Fz", "vehicle1.wheel[*].Fy"]
    if not case.rigid_deck:
        record.append("bridge.span[*].w_mid")
    if truck:
        record += ["vehicle1.s_amplitude", "vehicle1.s_wavelength", "vehicle1.s_phase"]
    rec = MemoryRecorder()
    stats = CoSimulation(system, MasterOptions(step=case.step, stop=system.stop_time)).run(
        record, rec
    )
    data = rec.data
    n_wheels = vehicle_defaults()[case.vtype].n_wheels
    s_path = [0.0, 0.0, 0.0]
    if truck:
        s_path = [float(data[f"vehicle1.s_{k}"][-1]) for k in ("amplitude", "wavelength", "phase")]
    spans = sorted((k for k in data if k.startswith("bridge.span[")), key=_index)
    w_mid = np.array([data[k] for k in spans])
    if case.rigid_deck:  # no bridge in the run: the deck stayed where it was
        w_mid = np.zeros((len(case.spans), len(data["traffic.slot[1].x"])))
    return {
        "x": data["traffic.slot[1].x"],
        "Fz": np.array([data[f"vehicle1.wheel[{i + 1}].Fz"] for i in range(n_wheels)]),
        "Fy": np.array([data[f"vehicle1.wheel[{i + 1}].Fy"] for i in range(n_wheels)]),
        "w_mid": w_mid,
        "s_path": s_path,
        "steps": stats["steps"],
    }


# ------------------------------------------------------------------------ the database
def _fmu_hashes(cases: list[EdwlCase]) -> dict[str, str]:
    """Build every FMU the cases use (here, once, before any worker starts); their hashes.

    The hashes go into the metadata, so a database is rebuilt when the physics changes. The
    Traffic FMU is left out: in these runs it only moves the vehicle at x0 + v t (the direct
    engine does not run it), and its code changes with the automaton's.
    """
    import zipfile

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


def plan(
    road: dict[str, Any],
    *,
    speeds: tuple[float, ...] = SPEEDS,
    lanes: tuple[int, ...] = (1, 2),
    types: tuple[int, ...] = (1, 2, 3),
    tyre_seeds: tuple[int, ...] = TYRE_SEEDS,
    spans: tuple[float, ...] | None = None,
    bridge: dict[str, Any] | None = None,
    step: float = STEP,
    dx: float = DX,
    approach: float = APPROACH,
    smooth_types: tuple[int, ...] = SMOOTH_TYPES,
    coupled_types: tuple[int, ...] = COUPLED_TYPES,
    engine: str = "direct",
) -> list[EdwlCase]:
    """The cases of a database (see ``build_database`` for the arguments)."""
    from orchestrator.studies.systems import FIVE_SPANS, ssv

    spans = tuple(float(s) for s in (spans or FIVE_SPANS))
    bridge = dict(ssv("bridge_5span") if bridge is None else bridge)
    where = "edwl.build_database"
    speeds = tuple(float(v) for v in speeds)
    if not speeds or any(not (math.isfinite(v) and v > 0) for v in speeds):
        raise VbiError(f"{where}: speeds {speeds} must be finite and > 0")
    if list(speeds) != sorted(set(speeds)):
        raise VbiError(f"{where}: speeds {speeds} must be strictly ascending")
    if not set(types) <= set(TYPES) or not types:
        raise VbiError(f"{where}: types {types} must be among 1, 2, 3")
    if not set(coupled_types) <= set(TYPES):
        raise VbiError(f"{where}: coupled_types {coupled_types} must be among 1, 2, 3")
    if not set(lanes) <= {1, 2} or not lanes:
        raise VbiError(f"{where}: lanes {lanes} must be among 1, 2")
    if not tyre_seeds:
        raise VbiError(f"{where}: tyre_seeds must name at least one seed")
    if engine not in ENGINES:
        raise VbiError(f"{where}: engine {engine!r} is not one of {ENGINES}")
    for name, value in (("step", step), ("dx", dx), ("approach", approach)):
        if not (math.isfinite(value) and value > 0):
            raise VbiError(f"{where}: {name} = {value!r} must be > 0")
    length = sum(spans)
    reach = max(float(vehicle_defaults()[t].offset.max()) for t in types)
    x_lo = -2.0
    n_x = int(math.ceil((length + reach + 2.0 - x_lo) / dx)) + 1
    road_json, bridge_json = _canonical(dict(road)), _canonical(bridge)
    cases = []
    for vtype in sorted(types):
        seeds = list(tyre_seeds) if TYPES[vtype][0] == "truck18" else [0]
        for lane in sorted(lanes):
            for entry, seed in enumerate(seeds):
                for v in speeds:
                    for smooth in (False, True) if vtype in smooth_types else (False,):
                        cases.append(
                            EdwlCase(vtype, lane, v, entry, int(seed), road_json, bridge_json,
                                     spans, step, dx, x_lo, n_x, approach, smooth, engine,
                                     rigid_deck=vtype not in coupled_types)
                        )  # fmt: skip
    return cases


def _metadata(cases: list[EdwlCase], road: dict, tyre_seeds: tuple[int, ...]) -> dict[str, Any]:
    first = cases[0]
    return {
        "schema": SCHEMA,
        "road": dict(road),
        "bridge": json.loads(first.bridge),
        "spans": list(first.spans),
        "speeds": sorted({c.speed for c in cases}),
        "lanes": sorted({c.lane for c in cases}),
        "types": sorted({c.vtype for c in cases}),
        "tyre_seeds": [int(s) for s in tyre_seeds],
        "smooth_types": sorted({c.vtype for c in cases if c.smooth}),
        "coupled_types": sorted({c.vtype for c in cases if not c.rigid_deck}),
        "step": first.step,
        "dx": first.dx,
        "x_lo": first.x_lo,
        "n_x": first.n_x,
        "approach_m": {c.case_id: c.approach for c in cases},
        "vehicles": {str(t): _vehicle_parameters(t) for t in sorted({c.vtype for c in cases})},
        "fmu_hashes": _fmu_hashes(cases),
    }


def differing_keys(a: dict, b: dict) -> list[str]:
    """Keys whose values differ (JSON-normalised)."""
    a, b = json.loads(_canonical(a)), json.loads(_canonical(b))
    return sorted(k for k in set(a) | set(b) if k != "build" and a.get(k) != b.get(k))


def build_database(
    out: Path,
    road: dict[str, Any],
    *,
    speeds: tuple[float, ...] = SPEEDS,
    lanes: tuple[int, ...] = (1, 2),
    types: tuple[int, ...] = (1, 2, 3),
    tyre_seeds: tuple[int, ...] = TYRE_SEEDS,
    serial: bool = False,
    n_workers: int = 2,
    spans: tuple[float, ...] | None = None,
    bridge: dict[str, Any] | None = None,
    step: float = STEP,
    dx: float = DX,
    approach: float = APPROACH,
    smooth_types: tuple[int, ...] = SMOOTH_TYPES,
    coupled_types: tuple[int, ...] = COUPLED_TYPES,
    progress: bool = False,
    keep_cases: bool = False,
    engine: str = "direct",
) -> Path:
    """Build (or find) the EDWL database of one road; return the NPZ path.

    Parameters
    ----------
    out : Path
        The NPZ file. If it exists and its metadata equal this build's, it is returned at
        once; if they differ it is rebuilt (the differing keys are logged).
    road : dict
        Road FMU parameters (seed, roughness as ``phi_n0_given`` with ``roughness_mode`` 2,
        ...): the road of the runs. Reuse for another roughness of the same seed through
        WheelLoads' ``scale`` = sqrt(phi / phi_ref).
    speeds : tuple of float
        Speed grid, m/s, ascending (default the CA's 7.5 ... 37.5).
    lanes, types : tuple of int
        Lanes (1 right, 2 left) and vehicle types (1 heavy, 2 light, 3 car).
    tyre_seeds : tuple of int
        Truck18 ``seed`` of each tyre-path entry (a slot k truck uses entry k mod n).
    serial, n_workers : bool, int
        In this process, or on a Dask LocalCluster of ``n_workers`` processes.
    spans, bridge : optional
        Bridge structure and Bridge FMU parameters (default: the 5-span bridge).
    step : float
        Communication step of the runs, s (1 ms).
    dx : float
        Front-axle grid spacing, m.
    approach : float
        A vehicle starts this far (m) before the deck, on its quasi-static path, as a vehicle
        entering the traffic zone does (default the zone's 150 m).
    smooth_types : tuple of int
        Types also run on a smooth road, for the part D0 of their loads that does not scale
        with the roughness (default the truck; zeros for the others).
    coupled_types : tuple of int
        Types run over the bridge, fully coupled (default the truck); the others run on the
        road over a rigid deck.
    progress : bool
        Progress bar of the sweep.
    keep_cases : bool
        Keep the per-case records (``<out>.cases/``) after assembling the NPZ.
    engine : str
        How the runs are made (``ENGINES``): "direct" (default) or "fmu". Both give the same
        loads (to 5e-5 of their peak), so a database is reused whichever engine built it.
    """
    out = Path(out)
    cases = plan(
        road, speeds=speeds, lanes=lanes, types=types, tyre_seeds=tyre_seeds, spans=spans,
        bridge=bridge, step=step, dx=dx, approach=approach,
        smooth_types=smooth_types, coupled_types=coupled_types, engine=engine,
    )  # fmt: skip
    meta = _metadata(cases, road, tuple(tyre_seeds))
    if out.is_file():
        try:
            old = EdwlTable.load(out).meta
        except ValueError as exc:
            log.warning("edwl: %s is unreadable (%s); rebuilding it", out, exc)
        else:
            differ = differing_keys(old, meta)
            if not differ:
                return out
            log.warning("edwl: %s was built with other %s; rebuilding it", out, differ)
    from orchestrator.sweep import run_sweep

    work = out.with_name(out.name + ".cases")
    started = time.perf_counter()
    report = run_sweep(
        cases,
        "orchestrator.studies.edwl:run_edwl_case",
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
    return out


def assemble(cases: list[EdwlCase], results: dict[str, dict], meta: dict) -> EdwlTable:
    """The EdwlTable of finished cases (results keyed by case id)."""
    speeds = sorted({c.speed for c in cases})
    lanes = sorted({c.lane for c in cases})
    geometry = vehicle_defaults()
    tables: dict[str, dict[int, np.ndarray]] = {"dfz": {}, "dfy": {}, "dfz0": {}, "dfy0": {}}
    s_path = {}
    for vtype in sorted({c.vtype for c in cases}):
        mine = [c for c in cases if c.vtype == vtype]
        n_e = max(c.entry for c in mine) + 1
        shape = (len(lanes), n_e, len(speeds), geometry[vtype].n_wheels, cases[0].n_x)
        for t in tables.values():
            t[vtype] = np.zeros(shape)
        s_path[vtype] = np.zeros((n_e, 3))
        for c in mine:
            r = results[c.case_id]
            at = (lanes.index(c.lane), c.entry, speeds.index(c.speed))
            tail = "0" if c.smooth else ""
            tables["dfz" + tail][vtype][at] = np.asarray(r["dFz"], dtype=float)
            tables["dfy" + tail][vtype][at] = np.asarray(r["dFy"], dtype=float)
            if lanes.index(c.lane) == 0 and speeds.index(c.speed) == 0:
                s_path[vtype][c.entry] = r["s_path"]
    road = json.loads(cases[0].road)
    lane_y = _lane_centres(road)
    return EdwlTable(
        x=cases[0].grid,
        speeds=np.array(speeds),
        lane_y=np.array([lane_y[lane - 1] for lane in lanes]),
        **tables,
        s_path=s_path,
        geometry={t: geometry[t] for t in tables["dfz"]},
        meta=meta,
    )


def _lane_centres(road: dict[str, Any]) -> tuple[float, float]:
    """Lane centres the runs used: the Traffic FMU's lane_y_1, lane_y_2 (conventions)."""
    from fmus.traffic.model import TrafficConfig

    return TrafficConfig().lane_y


def load_database(path: str | Path) -> EdwlTable:
    """Read an EDWL database (VbiError naming the file if it is not one)."""
    try:
        return EdwlTable.load(path)
    except ValueError as exc:
        raise VbiError(str(exc)) from None


def road_differences(database_road: dict[str, Any], road: dict[str, Any]) -> list[str]:
    """Road parameters (other than the roughness level) in which two roads differ."""
    a = {k: v for k, v in database_road.items() if k not in ROUGHNESS_KEYS}
    b = {k: v for k, v in road.items() if k not in ROUGHNESS_KEYS}
    return differing_keys(a, b)


def road_phi(road: dict[str, Any]) -> float:
    """phi(n0) (m^3/cycle) of the profile the Road FMU makes from these parameters.

    Asked of the Road FMU itself (one step of a one-component system), so the roughness
    modes, the deterioration model and the cap are exactly the FMU's; kept per process (a
    study case asks it three times, for its year's road and the database's).
    """
    key = _canonical(dict(road))
    if key not in _ROAD_PHI:
        _ROAD_PHI[key] = _road_phi_of_the_fmu(road)
    return _ROAD_PHI[key]


_ROAD_PHI: dict[str, float] = {}


def _road_phi_of_the_fmu(road: dict[str, Any]) -> float:
    from orchestrator.compose import SystemBuilder
    from orchestrator.master import CoSimulation, MasterOptions
    from orchestrator.record import MemoryRecorder

    builder = SystemBuilder("road_phi", stop=1e-3, step=1e-3)
    builder.add("road", "fmus/road/Road.py", dict(road), {"n_points": 1})
    rec = MemoryRecorder()
    CoSimulation(builder.system(), MasterOptions(step=1e-3, stop=1e-3)).run(["road.phi_n0"], rec)
    return float(rec.data["road.phi_n0"][-1])


def scale_for(road: dict[str, Any], database: str | Path | EdwlTable) -> float:
    """WheelLoads ``scale`` for a road: sqrt(phi(road) / phi(the database's road)).

    The two roads must have the same phases (seed, grid, tracks): only the level may differ.
    """
    table = database if isinstance(database, EdwlTable) else load_database(database)
    differ = road_differences(table.meta["road"], road)
    if differ:
        raise VbiError(f"edwl: road differs from the database's in {differ}: another road, "
                       "not another roughness of the same road")  # fmt: skip
    return math.sqrt(road_phi(road) / road_phi(table.meta["road"]))


#: share of a database's on-deck samples allowed to lift off under scaling (``lift_off_shares``)
#: before a case is outside EDWL's validity: the scaling is exact only for wheels on the road
LIFT_OFF_LIMIT = 1e-3


def lift_off_shares(database: str | Path | EdwlTable, scale: float) -> dict[str, float]:
    """Per type name: share of the scaled database's on-deck samples where a wheel lifts off.

    ``EdwlTable.lift_off_share`` over the bridge the database was built on; above
    ``LIFT_OFF_LIMIT`` the loads WheelLoads clips at zero are no longer the vehicle's.
    """
    table = database if isinstance(database, EdwlTable) else load_database(database)
    deck = float(sum(table.meta["spans"]))
    return {TYPE_NAMES[t]: table.lift_off_share(t, scale, deck) for t in table.types}


#: a cheaper grid for quick studies: the CA's speeds from 22.5 m/s (below: linear to zero load
#: at rest) and one tyre-path entry. In median traffic (rho 0.15, the quick study's) 1-2 % of
#: the vehicle-samples on the deck are slower than 22.5 m/s and none slower than 15 m/s, in busy
#: traffic (0.30) about a third: docs/traffic_on_bridge.md gives its cost and its error
QUICK = {"speeds": (22.5, 30.0, 37.5), "tyre_seeds": (TYRE_SEEDS[0],)}
#: the databases a study can name (option ``edwl_grid``), as build options: "one_speed" is the
#: cheapest database the traffic can use (every vehicle's loads from its 37.5 m/s run, scaled by
#: speed below it), for end-to-end tests of the study, not for numbers; "quick_coupled" is the
#: quick grid with the quarter cars over the bridge too, the reference of their rigid deck
#: (scripts/compare_rigid_deck.py)
GRIDS = {
    "full": {},
    "quick": QUICK,
    "quick_coupled": {**QUICK, "coupled_types": tuple(TYPES)},
    "one_speed": {"speeds": (37.5,), "tyre_seeds": TYRE_SEEDS[:1]},
}


def subset(table: EdwlTable, speeds: tuple[float, ...], n_entries: int) -> EdwlTable:
    """The part of a table at some of its speeds and its first ``n_entries`` tyre entries.

    What a build on that smaller grid would hold (the cases are the same runs), for measuring
    what a coarser grid costs in accuracy without running it again.
    """
    pick = [int(np.flatnonzero(np.isclose(table.speeds, v))[0]) for v in speeds]
    cut = {}
    for name in ("dfz", "dfy", "dfz0", "dfy0"):
        cut[name] = {t: a[:, :n_entries][:, :, pick] for t, a in getattr(table, name).items()}
    kept = {c.case_id for c in _cases_of(table) if c.speed in set(speeds) and c.entry < n_entries}
    meta = {
        **table.meta,
        "speeds": list(speeds),
        "tyre_seeds": table.meta["tyre_seeds"][:n_entries],
        "approach_m": {k: v for k, v in table.meta["approach_m"].items() if k in kept},
    }
    return EdwlTable(
        table.x, table.speeds[pick], table.lane_y, **cut,
        s_path={t: s[:n_entries] for t, s in table.s_path.items()},
        geometry=table.geometry, meta=meta,
    )  # fmt: skip


def coupled_types_of(table: EdwlTable) -> tuple[int, ...]:
    """The types whose runs crossed the bridge (tables from before rigid-deck runs: all)."""
    return tuple(table.meta.get("coupled_types", table.meta["types"]))


def _cases_of(table: EdwlTable) -> list[EdwlCase]:
    """The cases a table was built from (its metadata's grid, on its road and bridge)."""
    m = table.meta
    return plan(m["road"], speeds=tuple(m["speeds"]), lanes=tuple(m["lanes"]),
                types=tuple(m["types"]), tyre_seeds=tuple(m["tyre_seeds"]),
                spans=tuple(m["spans"]), bridge=m["bridge"], step=m["step"], dx=m["dx"],
                smooth_types=tuple(m["smooth_types"]),
                coupled_types=coupled_types_of(table))  # fmt: skip
