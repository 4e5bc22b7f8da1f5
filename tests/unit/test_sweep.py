"""The generic sweep and the study's case contract: ids, seeds, atomic files, Dask.

The case functions here are stand-ins defined in this file (Dask workers import it by name):
closed-form numbers, a deliberately failing case, a worker that dies mid-case, and a real
co-simulation of the two-mass oscillator FMU checked against its exact solution.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from orchestrator import sweep
from orchestrator.errors import VbiError
from orchestrator.studies.grid import STREAM_AXES, CaseSpec, StudyGrid

REPO_ROOT = Path(__file__).resolve().parents[2]

SSD = REPO_ROOT / "ssp" / "examples" / "two_mass.ssd"


# ------------------------------------------------------------------------------ stand-ins
@dataclass(frozen=True)
class Point:
    """A generic case (nothing about bridges): a number and a seed."""

    x: float
    seed: int
    fail: bool = False
    die_marker: str = ""  # a file: if absent, the first attempt kills its worker

    @property
    def case_id(self) -> str:
        return f"x{self.x:g}-s{self.seed}"

    def to_dict(self) -> dict:
        return asdict(self)


CALLS: list[str] = []


def closed_form(case: Point, workdir: Path) -> dict:
    """sin(x) plus noise from the seed; numpy types and arrays on purpose."""
    CALLS.append(case.case_id)
    assert workdir.is_dir() and not any(workdir.iterdir())
    (workdir / "scratch.txt").write_text("scratch")  # allowed, and deleted afterwards
    if case.fail:
        raise RuntimeError(f"stand-in failure for {case.case_id}")
    if case.die_marker and not Path(case.die_marker).exists():
        Path(case.die_marker).write_text(str(os.getpid()))
        os._exit(3)  # the worker process dies mid-case
    rng = np.random.default_rng(case.seed)
    return {
        "y": np.float64(math.sin(case.x) + 1e-3 * rng.standard_normal()),
        "n": np.int64(case.seed),
        "series": rng.random(4),
        "pid": os.getpid(),
    }


def returns_list(case: Point, workdir: Path) -> list:
    return [1, 2]


# ------------------------------------------------------------------------------ CaseSpec
def test_case_id_is_stable_and_normalised():
    a = CaseSpec(5, 3 / 100, 0.15, 2)
    assert a.case_id == "y05-a3-r0.15-s002-fleet"
    assert CaseSpec(5, 0.03, 0.15, 2).case_id == a.case_id
    assert CaseSpec(5, 0.03, 0.15, 2) == a
    b = CaseSpec(5, 0.03, 0.15, 2, "coupled", {"dt": 1e-3})
    assert b.case_id.startswith("y05-a3-r0.15-s002-coupled-o") and len(b.case_id) == 37
    assert CaseSpec(5, 0.03, 0.15, 2, "coupled", {"dt": 2e-3}).case_id != b.case_id
    assert CaseSpec.from_dict(b.to_dict()) == b
    grid = StudyGrid()
    ids = [c.case_id for c in grid.cases()]
    assert len(ids) == 20 * 3 * 3 * 5 == len(set(ids))


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"path": "fast"}, "path = 'fast'"),
        ({"rho": 0.0}, "rho = 0.0"),
        ({"alpha": 1.5}, "alpha"),
        ({"year": -1}, "year = -1"),
        ({"year": 1.5}, "year = 1.5"),
        ({"seed": -2}, "seed"),
        ({"options": {"f": object()}}, "options are not JSON"),
    ],
)
def test_case_spec_rejects_bad_input(kwargs, words):
    base = {"year": 1, "alpha": 0.0, "rho": 0.15, "seed": 0}
    with pytest.raises(ValueError, match=words.replace("(", r"\(")) as err:
        CaseSpec(**{**base, **kwargs})
    assert isinstance(err.value, VbiError) and str(err.value).startswith("study:")


def _documented_seed(study_seed: int, stream: str, key: dict) -> int:
    """docs/study.md's recipe, written out independently."""
    text = json.dumps(
        {"study_seed": study_seed, "stream": stream, "key": key},
        sort_keys=True,
        separators=(",", ":"),
    )
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little") & 0x7FFFFFFF


def test_seeds_follow_the_documented_recipe():
    c = CaseSpec(7, 0.05, 0.3, 4, study_seed=99)
    seeds = c.seeds()
    assert seeds["road"] == _documented_seed(99, "road", {"seed": 4})
    assert seeds["traffic"] == _documented_seed(99, "traffic", {"rho": 0.3, "seed": 4})
    full = c.to_dict()
    assert seeds["case"] == _documented_seed(99, "case", {k: full[k] for k in STREAM_AXES["case"]})
    assert all(0 <= s < 2**31 for s in seeds.values())


def test_common_random_numbers():
    a, b = CaseSpec(1, 0.0, 0.15, 3), CaseSpec(20, 0.05, 0.15, 3, "coupled")
    assert a.seeds()["road"] == b.seeds()["road"]  # same road, deteriorated
    assert a.seeds()["traffic"] == b.seeds()["traffic"]  # same traffic at this occupancy
    assert a.seeds()["case"] != b.seeds()["case"]
    c = CaseSpec(1, 0.0, 0.30, 3)
    assert c.seeds()["traffic"] != a.seeds()["traffic"] and c.seeds()["road"] == a.seeds()["road"]
    assert CaseSpec(1, 0.0, 0.15, 4).seeds()["road"] != a.seeds()["road"]
    assert CaseSpec(1, 0.0, 0.15, 3, study_seed=1).seeds()["road"] != a.seeds()["road"]
    no_crn = [CaseSpec(y, 0.0, 0.15, 3, options={"common_random_numbers": False}) for y in (1, 2)]
    assert no_crn[0].seeds()["road"] != no_crn[1].seeds()["road"]
    assert a.rng("road").random() == CaseSpec(1, 0.0, 0.15, 3).rng("road").random()


def test_seeds_are_the_same_in_another_process():
    c = CaseSpec(3, 0.03, 0.07, 1, study_seed=5)
    code = (
        "from orchestrator.studies.grid import CaseSpec;"
        "print(CaseSpec(3, 0.03, 0.07, 1, study_seed=5).seeds())"
    )
    env = {**os.environ, "PYTHONHASHSEED": "12345", "PYTHONPATH": str(REPO_ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=env,
        check=True,
        cwd=REPO_ROOT,
    ).stdout
    assert out.strip() == str(c.seeds())


# ------------------------------------------------------------------------------ case files
def test_record_checksum_detects_damage(tmp_path):
    (tmp_path / "cases").mkdir()
    case = Point(1.0, 0)
    outcome = sweep.execute_case(closed_form, case)
    assert outcome["status"] == "ok"
    path = sweep.case_path(tmp_path, case.case_id)
    sweep.write_json_atomic(path, sweep.make_record(case, outcome))
    record, reason = sweep.verify_record(path, case)
    assert reason is None and record["result"]["y"] == outcome["result"]["y"]
    assert not list((tmp_path / "cases").glob(".*.tmp"))
    text = path.read_text()
    y = repr(outcome["result"]["y"])
    path.write_text(text.replace(y, repr(outcome["result"]["y"] + 1e-12)))
    assert "checksum" in sweep.verify_record(path, case)[1]
    path.write_text(text[: len(text) // 2])
    assert "unreadable" in sweep.verify_record(path, case)[1]
    path.write_text(text)
    assert "differs" in sweep.verify_record(path, Point(1.0, 0, fail=True))[1]
    other = path.with_name("x2-s0.json")
    path.rename(other)
    assert "file name" in sweep.verify_record(other)[1]


def test_to_jsonable_names_the_bad_key():
    assert sweep.to_jsonable({"a": np.arange(2), "b": (np.float32(0.5),)}) == {
        "a": [0, 1],
        "b": [0.5],
    }
    with pytest.raises(TypeError, match=r"result\['h'\] = "):
        sweep.to_jsonable({"h": {1, 2}})


# ------------------------------------------------------------------------------ serial sweeps
def test_serial_sweep_writes_and_resumes(tmp_path):
    cases = [Point(x, s) for x in (0.0, 0.5, 1.0) for s in (0, 1)]
    CALLS.clear()
    rep = sweep.run_sweep(cases, closed_form, tmp_path, serial=True, progress=False)
    assert rep.complete and rep.computed == [c.case_id for c in cases] and not rep.reused
    assert sorted(CALLS) == sorted(c.case_id for c in cases)
    recs = rep.records()
    assert [r["case_id"] for r in recs] == [c.case_id for c in cases]
    assert recs[2]["result"]["y"] == pytest.approx(math.sin(0.5), abs=5e-3)
    CALLS.clear()
    again = sweep.run_sweep(
        cases + [Point(2.0, 0)], closed_form, tmp_path, serial=True, progress=False
    )
    assert CALLS == ["x2-s0"] and again.computed == ["x2-s0"] and len(again.reused) == 6
    assert json.loads((tmp_path / "sweep.json").read_text())["computed"] == ["x2-s0"]
    with pytest.raises(VbiError, match="not unique"):
        sweep.run_sweep([Point(1, 1), Point(1, 1)], closed_form, tmp_path, serial=True)


def test_a_case_computed_by_other_code_is_computed_again(tmp_path):
    cases = [Point(0.5, 0), Point(1.0, 0)]
    first = sweep.run_sweep(cases, closed_form, tmp_path, serial=True, progress=False,
                            version="v1")  # fmt: skip
    assert first.records()[0]["version"] == "v1"
    CALLS.clear()
    same = sweep.run_sweep(cases, closed_form, tmp_path, serial=True, progress=False,
                           version="v1")  # fmt: skip
    assert CALLS == [] and len(same.reused) == 2 and not same.stale
    other = sweep.run_sweep(cases, closed_form, tmp_path, serial=True, progress=False,
                            version="v2")  # fmt: skip
    assert sorted(CALLS) == sorted(c.case_id for c in cases) and not other.reused
    assert set(other.stale) == {c.case_id for c in cases}
    assert "version v1, now v2" in other.stale[cases[0].case_id]
    kept = list((tmp_path / "cases" / "stale").iterdir())  # the old results are not lost
    assert len(kept) == 2 and all(r["version"] == "v2" for r in other.records())
    assert json.loads((tmp_path / "sweep.json").read_text())["stale"] == other.stale


def test_a_failing_case_is_reported_and_retried_next_time(tmp_path):
    cases = [Point(0.1, 0), Point(0.2, 0, fail=True), Point(0.3, 0)]
    rep = sweep.run_sweep(cases, closed_form, tmp_path, serial=True, progress=False)
    assert not rep.complete and rep.computed == ["x0.1-s0", "x0.3-s0"]
    assert rep.failed == {"x0.2-s0": "RuntimeError: stand-in failure for x0.2-s0"}
    err = json.loads((tmp_path / "cases" / "x0.2-s0.error.json").read_text())
    assert "Traceback" in err["traceback"]
    assert not (tmp_path / "cases" / "x0.2-s0.json").exists()
    # the failing case's spec is fixed under the same id: only it runs, the error file goes
    rep2 = sweep.run_sweep(
        [Point(0.1, 0), Point(0.2, 0), Point(0.3, 0)],
        closed_form,
        tmp_path,
        serial=True,
        progress=False,
    )
    assert rep2.computed == ["x0.2-s0"] and rep2.complete
    assert not (tmp_path / "cases" / "x0.2-s0.error.json").exists()
    bad = sweep.run_sweep([Point(9, 9)], returns_list, tmp_path / "b", serial=True, progress=False)
    assert "not a dict" in bad.failed["x9-s9"]


def test_case_function_by_import_string(tmp_path):
    rep = sweep.run_sweep(
        [Point(1.0, 2)], "test_sweep:closed_form", tmp_path, serial=True, progress=False
    )
    assert rep.complete
    with pytest.raises(VbiError, match="cannot be imported"):
        sweep.resolve_function("no_such_module_xyz:f")
    with pytest.raises(VbiError, match="module:name"):
        sweep.resolve_function("nocolon")


# ------------------------------------------------------------------------------ Dask
@pytest.fixture(scope="module")
def cluster():
    import logging

    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    ) as c:
        yield c.scheduler_address


def _results(rep: sweep.SweepReport) -> dict:
    return {
        r["case_id"]: {k: v for k, v in r["result"].items() if k != "pid"} for r in rep.records()
    }


def test_dask_and_serial_give_identical_numbers(tmp_path, cluster):
    cases = [Point(x, s) for x in (0.3, 0.7) for s in (0, 1, 2)]
    serial = sweep.run_sweep(cases, closed_form, tmp_path / "serial", serial=True, progress=False)
    dask = sweep.run_sweep(cases, closed_form, tmp_path / "dask", scheduler=cluster, progress=False)
    assert dask.complete and dask.mode.startswith("dask")
    assert _results(dask) == _results(serial)
    assert {r["result"]["pid"] for r in dask.records()}.isdisjoint({os.getpid()})


def test_dask_worker_dying_mid_case_loses_and_duplicates_nothing(tmp_path, cluster):
    marker = tmp_path / "died.pid"
    cases = [Point(x, 0) for x in (0.1, 0.2, 0.3)] + [Point(0.4, 0, die_marker=str(marker))]
    rep = sweep.run_sweep(cases, closed_form, tmp_path / "out", scheduler=cluster, progress=False)
    assert marker.exists(), "the stand-in did not kill its worker"
    assert rep.complete and sorted(rep.computed) == sorted(c.case_id for c in cases)
    files = sorted(p.name for p in (tmp_path / "out" / "cases").glob("*.json"))
    assert files == sorted(f"{c.case_id}.json" for c in cases)  # each once, no error files
    died = next(r for r in rep.records() if r["case_id"] == "x0.4-s0")
    assert died["result"]["pid"] != int(marker.read_text())  # re-run by another process
    assert died["result"]["y"] == pytest.approx(math.sin(0.4), abs=5e-3)


def always_dies(case: Point, workdir: Path) -> dict:
    if case.x < 0:
        os._exit(4)
    return closed_form(case, workdir)


def test_dask_case_that_always_kills_its_worker_is_reported_failed(tmp_path, cluster):
    # The killer runs alone: Dask blames every task queued on a dying worker, so a good case
    # sharing the cluster with it can be marked failed too (seen on a loaded 2-core machine).
    rep = sweep.run_sweep([Point(-1.0, 0)], always_dies, tmp_path, scheduler=cluster,
                          progress=False)  # fmt: skip
    assert list(rep.failed) == ["x-1-s0"] and "KilledWorker" in rep.failed["x-1-s0"]
    assert (tmp_path / "cases" / "x-1-s0.error.json").exists()
    # the cluster has replaced its workers and runs the next sweep normally
    rep = sweep.run_sweep([Point(0.5, 0)], always_dies, tmp_path, scheduler=cluster,
                          progress=False)  # fmt: skip
    assert rep.computed == ["x0.5-s0"] and not rep.failed


@dataclass(frozen=True)
class TwoMass:
    """A co-simulation case: the two-mass oscillator with mass 1's spring drawn from the seed."""

    seed: int
    fmu: str

    @property
    def case_id(self) -> str:
        return f"twomass-s{self.seed}"

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def k1(self) -> float:
        return 8.0 + 8.0 * float(np.random.default_rng(self.seed).random())


def two_mass_case(case: TwoMass, workdir: Path) -> dict:
    from orchestrator.master import CoSimulation, MasterOptions
    from orchestrator.record import MemoryRecorder
    from orchestrator.ssp import read_system

    system = read_system(SSD)
    for comp in system.components.values():
        comp.source_path = Path(case.fmu)
    rec = MemoryRecorder()
    sim = CoSimulation(
        system, MasterOptions(step=1e-3, stop=2.0), overrides={("mass1", "k"): case.k1}
    )
    sim.run(["mass2.x"], rec)
    return {
        "k1": case.k1,
        "t": rec.times[::50],
        "x2": rec.data["mass2.x"][::50],
        "pid": os.getpid(),
    }


def exact_x2(times: np.ndarray, k1: float) -> np.ndarray:
    """Mass 2 of the coupled 4-state system of two_mass.ssd, by the matrix exponential."""
    m = np.diag([1.0, 2.0])
    k = np.array([[k1 + 5.0, -5.0], [-5.0, 20.0 + 5.0]])
    c = np.diag([0.1, 0.2])
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(m, k), -np.linalg.solve(m, c)]])
    z0 = np.array([0.1, 0.0, 0.0, 0.0])
    return np.array([(expm(a * t) @ z0)[1] for t in times])


def test_fmu_cases_run_on_dask_workers(tmp_path, cluster, fmu_builder):
    fmu = str(fmu_builder("fmus/examples/Oscillator.py"))
    cases = [TwoMass(s, fmu) for s in range(3)]
    dask = sweep.run_sweep(
        cases, two_mass_case, tmp_path / "dask", scheduler=cluster, progress=False
    )
    assert dask.complete, dask.failed
    serial = sweep.run_sweep(
        cases[:1], two_mass_case, tmp_path / "serial", serial=True, progress=False
    )
    assert _results(dask)["twomass-s0"] == _results(serial)["twomass-s0"]
    k1s = set()
    for rec in dask.records():
        r = rec["result"]
        k1s.add(r["k1"])
        exact = exact_x2(np.array(r["t"]), r["k1"])
        # Gauss-Seidel at 1 ms: a first-order coupling error of about 1e-4 m on a 0.1 m motion
        assert np.max(np.abs(np.array(r["x2"]) - exact)) < 5e-4
        assert np.max(np.abs(exact)) > 0.01  # mass 2 really moved
    assert len(k1s) == 3
