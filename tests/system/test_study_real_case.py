"""``vbi study`` end to end with the real case function (orchestrator.studies.cases:run_case).

The other study tests use a closed-form stand-in; these run the product's own chain as a user
types it: the command line, CA traffic on the 5-span bridge on the road of each year (every
vehicle driven by the WheelLoads FMU, the deck's motion fed back), the master on Dask
workers, the tables and the report. Independent checks: the Dask run's numbers equal a serial
call of the case function in this process (same seeds, so the same numbers, with one BLAS
thread per process as scripts/test.sh sets: threaded BLAS sums in another order); year 1's road
(class A) lifts no wheel while year 20's (the class-E cap) does, and both years are valid and
fitted (the vehicles drive the road itself: nothing is extrapolated); a stored case computed
by other code is computed again, and the command says so; the case on the in-process engine
equals the case through the FMI calls (the default engine) bit for bit; the coupled path (one
FMU per vehicle) runs the same grid cell.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from orchestrator.studies.cases import run_case
from orchestrator.studies.grid import CaseSpec
from orchestrator.sweep import checksum

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[2]
OPTIONS = {"duration": 4.0, "one_road": True}


def vbi_study(out: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    command = [sys.executable, "-m", "orchestrator.cli", "study", "--out", str(out), "--alphas",
               "0", "--rhos", "0.07", "--seeds", "1", "--no-progress", *args]  # fmt: skip
    return subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True, timeout=900)


def option_args(options: dict) -> list[str]:
    return [a for k, v in options.items() for a in ("--option", f"{k}={json.dumps(v)}")]


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("real-study") / "study"
    done = vbi_study(out, "--years", "1,20", "--workers", "2", *option_args(OPTIONS))
    assert done.returncode == 0, done.stderr[-3000:]
    return out


def test_the_command_writes_cases_tables_and_report(study):
    info = json.loads((study / "study.json").read_text())
    assert info["status"] == "complete" and info["n_cases"] == 2
    assert info["case_function"] == "orchestrator.studies.cases:run_case"
    assert info["grid"]["path"] == "fleet"
    assert len(list((study / "cases").glob("*.json"))) == 2
    for name in ("cases.csv", "cases.parquet", "summary.csv", "table5.csv", "fit.json"):
        assert (study / "tables" / name).is_file(), name
    assert "Road class by year" in (study / "report.html").read_text()
    table = pd.read_csv(study / "tables" / "cases.csv")
    gov = table[table["location"] == "governing"].set_index("year")
    # a 350 m bridge under a few cars and trucks: millimetres, Rd and Rs of one order
    assert 1e-4 < gov.loc[1, "Rs"] < 0.05
    assert 0.5 < gov.loc[1, "Rd"] / gov.loc[1, "Rs"] < 1.5


def test_every_year_is_valid_and_the_rough_road_lifts_wheels(study):
    table = pd.read_csv(study / "tables" / "cases.csv", keep_default_na=False)
    gov = table[table["location"] == "governing"].set_index("year")
    assert gov.loc[1, "lift_off_share"] == 0.0 and gov.loc[20, "lift_off_share"] > 0.0
    assert (gov["invalid_reason"] == "").all()
    assert gov.loc[1, "road.class"] == 1 and gov.loc[20, "road.class"] == 5
    t5 = pd.read_csv(study / "tables" / "table5.csv", index_col=0)
    assert t5["valid"].all()
    assert list(t5["alpha=0 road class"]) == [1, 5]


def test_dask_numbers_equal_a_serial_call_of_the_case_function(study, tmp_path):
    record = json.loads(next((study / "cases").glob("y20-*.json")).read_text())
    serial = run_case(CaseSpec.from_dict(record["case"]), tmp_path)
    compared = 0
    for key, value in record["result"].items():
        if key.startswith("span[") and isinstance(value, float):
            assert serial[key] == value, key  # same seeds, same numbers, bit for bit
            compared += 1
    assert compared >= 10


def test_the_case_in_process_equals_the_case_through_fmi(study, tmp_path):
    record = json.loads(next((study / "cases").glob("y20-*.json")).read_text())
    spec = CaseSpec.from_dict(record["case"])
    assert "engine" not in spec.options  # the study ran on the default engine
    options = {**spec.options, "engine": "in-process"}
    in_process = CaseSpec.from_dict({**record["case"], "options": options})
    result = run_case(in_process, tmp_path)
    compared = 0
    for key, value in record["result"].items():
        if key.startswith("span[") and isinstance(value, float):
            assert result[key] == value, key
            compared += 1
    assert compared >= 10
    assert result["histories"] == record["result"]["histories"]


def test_a_case_stored_by_other_code_is_computed_again(study, tmp_path):
    copy = tmp_path / "study"
    subprocess.run(["cp", "-r", str(study), str(copy)], check=True)
    path = next((copy / "cases").glob("y01-*.json"))
    record = json.loads(path.read_text())
    record["version"] = "0" * 64  # as if an FMU or a parameter set had changed since
    record["checksum"] = checksum(record)
    path.write_text(json.dumps(record))
    done = vbi_study(copy, "--years", "1,20", "--serial", "--no-report", *option_args(OPTIONS))
    assert done.returncode == 0, done.stderr[-3000:]
    assert "1 computed, 1 reused" in done.stdout and "1 stored by other code" in done.stdout
    again = json.loads(path.read_text())
    assert (
        again["version"] == json.loads(next((study / "cases").glob("y20-*")).read_text())["version"]
    )
    assert again["result"] == json.loads((study / "cases" / path.name).read_text())["result"]
    assert len(list((copy / "cases" / "stale").iterdir())) == 1  # the old file is kept


def test_the_coupled_path_runs_the_same_cell(tmp_path):
    out = tmp_path / "coupled"
    done = vbi_study(out, "--years", "1", "--path", "coupled", "--serial", "--option",
                     "duration=1.0", "--no-report")  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    table = pd.read_csv(out / "tables" / "cases.csv")
    gov = table[table["location"] == "governing"].iloc[0]
    assert gov["path"] == "coupled" and 1e-4 < gov["Rs"] < 0.05
    assert abs(gov["IM"]) < 0.5
