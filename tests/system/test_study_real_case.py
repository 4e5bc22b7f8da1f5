"""``vbi study`` end to end with the real case function (orchestrator.studies.cases:run_case).

The other study tests use a closed-form stand-in; these run the product's own chain, as a user
types it: the command line, the EDWL database (the cheapest grid, ``one_speed``: eight
single-vehicle coupled runs on the 5-span bridge, built by ``cases.ensure_database`` as the
study's prepare step does; the session fixture shares it), CA traffic on the bridge through
the master on Dask workers, the tables and the report. Independent checks: the Dask run's
numbers equal a serial call of the case function in this process (same seeds, so the same
numbers); on the class-A road of year 1 no wheel of the scaled database lifts off and the case
is valid, while year 20's road (the class-E cap, 20 times the amplitude) makes wheels lift off
and the year is left out of the fit; the coupled path runs the same grid cell with every
vehicle its own FMU.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from fmus.wheelloads.model import EdwlTable
from orchestrator.studies import cases, edwl
from orchestrator.studies.cases import run_case
from orchestrator.studies.grid import CaseSpec

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[2]
OPTIONS = {"edwl_grid": "one_speed", "duration": 4.0, "one_road": True}


def vbi_study(out: Path, *args: str, cache: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "VBI_EDWL_CACHE": str(cache), "OPENBLAS_NUM_THREADS": "1"}
    command = [sys.executable, "-m", "orchestrator.cli", "study", "--out", str(out), "--alphas",
               "0", "--rhos", "0.07", "--seeds", "1", "--no-progress", *args]  # fmt: skip
    return subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True, timeout=1800)


@pytest.fixture(scope="module")
def edwl_study(tmp_path_factory: pytest.TempPathFactory, one_speed_database) -> tuple[Path, Path]:
    """The study on the session's one-speed database (the study would build the same)."""
    out = tmp_path_factory.mktemp("real-study") / "study"
    cache = one_speed_database[0].path.parent
    options = [a for k, v in OPTIONS.items() for a in ("--option", f"{k}={json.dumps(v)}")]
    done = vbi_study(out, "--years", "1,20", "--workers", "2", *options, cache=cache)
    assert done.returncode == 0, done.stderr[-3000:]
    return out, cache


def test_the_command_writes_cases_tables_and_report(edwl_study):
    out, cache = edwl_study
    info = json.loads((out / "study.json").read_text())
    assert info["status"] == "complete" and info["n_cases"] == 2
    assert info["case_function"] == "orchestrator.studies.cases:run_case"
    assert len(list((out / "cases").glob("*.json"))) == 2
    for name in ("cases.csv", "cases.parquet", "summary.csv", "table5.csv", "fit.json"):
        assert (out / "tables" / name).is_file(), name
    assert len(list(cache.glob("edwl-road*-one_speed.npz"))) == 1
    html = (out / "report.html").read_text()
    assert "outside validity" in html and "lift off" in html
    table = pd.read_csv(out / "tables" / "cases.csv")
    gov = table[table["location"] == "governing"].set_index("year")
    # a 350 m bridge under a few cars and trucks: millimetres, Rd and Rs of one order
    assert 1e-4 < gov.loc[1, "Rs"] < 0.05
    assert 0.5 < gov.loc[1, "Rd"] / gov.loc[1, "Rs"] < 1.5


def test_lift_off_marks_year_20_and_not_year_1(edwl_study):
    out, _ = edwl_study
    table = pd.read_csv(out / "tables" / "cases.csv", keep_default_na=False)
    gov = table[table["location"] == "governing"].set_index("year")
    assert gov.loc[1, "edwl.lift_off_share"] == 0.0 and gov.loc[1, "invalid_reason"] == ""
    assert gov.loc[20, "edwl.lift_off_share"] > edwl.LIFT_OFF_LIMIT
    assert gov.loc[20, "invalid_reason"].startswith("EDWL outside its validity")
    t5 = pd.read_csv(out / "tables" / "table5.csv", index_col=0)
    assert bool(t5.loc[1, "valid"]) and not bool(t5.loc[20, "valid"])


def test_dask_numbers_equal_a_serial_call_of_the_case_function(edwl_study, tmp_path, monkeypatch):
    out, cache = edwl_study
    monkeypatch.setattr(cases, "CACHE", cache)  # the database the study built
    record = json.loads(next((out / "cases").glob("y01-*.json")).read_text())
    spec = CaseSpec.from_dict(record["case"])
    readers = []  # the file that read the database, at each read
    load = EdwlTable.load.__func__

    def counted(cls, path, *args, **kwargs):
        readers.append(Path(sys._getframe(1).f_code.co_filename).name)
        return load(cls, path, *args, **kwargs)

    monkeypatch.setattr(EdwlTable, "load", classmethod(counted))
    serial = run_case(spec, tmp_path)
    for key, value in record["result"].items():
        if key.startswith("span[") and isinstance(value, float):
            assert serial[key] == value, key  # same seeds, same numbers, bit for bit
    # the case reads its database once; the WheelLoads FMU reads the file it is given
    assert sorted(readers) == ["WheelLoads.py", "edwl_build.py"]


def test_the_coupled_path_runs_the_same_cell(tmp_path):
    out = tmp_path / "coupled"
    done = vbi_study(out, "--years", "1", "--path", "coupled", "--serial", "--option",
                     "duration=1.0", "--no-report", cache=tmp_path / "edwl")  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    table = pd.read_csv(out / "tables" / "cases.csv")
    gov = table[table["location"] == "governing"].iloc[0]
    assert gov["path"] == "coupled" and 1e-4 < gov["Rs"] < 0.05
    assert abs(gov["IM"]) < 0.5
    assert not (tmp_path / "edwl").exists()  # the coupled path needs no database
