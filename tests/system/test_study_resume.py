"""A whole study with a stand-in case function: outputs, resume after a kill, damaged files.

The stand-in ``standin_case`` is a closed-form moving force on three simply supported spans
(Frýba's series at mid-span), with a dynamic part growing with the service year and noise from
the case's seeds; it reports the bridge frequency so that no bridge model is needed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from orchestrator.errors import VbiError
from orchestrator.studies import impact
from orchestrator.studies.commands import configure_study
from orchestrator.studies.grid import CaseSpec, StudyGrid
from orchestrator.studies.study import run_command, run_study
from orchestrator.sweep import case_path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SPANS = (30.0, 40.0, 30.0)
F1 = 2.2


def standin_case(spec: CaseSpec, workdir: Path) -> dict:
    """Mid-span deflections of three spans under one crossing force, with a year-growing wobble.

    Closed form, not physics of our bridge: each span is a simply supported beam of f1 = 2.2 Hz
    (scaled by span), crossed at a speed drawn from the traffic seed; the "road" adds a
    sinusoid at the span frequency whose amplitude grows like 0.02 e^(0.15 t).
    """
    delay = float(spec.options.get("sleep", 0.0))
    if delay:
        time.sleep(delay)
    rng_t, rng_r = spec.rng("traffic"), spec.rng("road")
    v = 20.0 + 10.0 * rng_t.random() * (1 - spec.rho)
    wobble = 0.02 * math.exp(0.15 * spec.year) * (1 + 2 * spec.alpha) * (0.8 + 0.4 * rng_r.random())
    n_t = 400
    out_dyn, out_sta = [], []
    for j, span in enumerate(SPANS):
        f1 = F1 * (40.0 / span) ** 2
        alpha = v / (2 * f1 * span)
        tau = np.linspace(0, math.pi, n_t)
        k = np.arange(1, 16)[:, None]
        mid = np.sin(k * math.pi / 2)
        dyn = np.sum(
            (np.sin(k * tau) - alpha / k * np.sin(k**2 * tau / alpha))
            / (k**2 * (k**2 - alpha**2))
            * mid,
            axis=0,
        )
        sta = np.sum(np.sin(k * tau) / k**4 * mid, axis=0)
        w0 = 0.01 * (span / 40.0) ** 3 * (1 + 0.1 * j)
        phase = 2 * math.pi * rng_r.random()
        dyn = dyn + wobble * np.sin(2 * math.pi * f1 * tau * span / (math.pi * v) + phase) * sta
        out_dyn.append(-w0 * dyn)
        out_sta.append(-w0 * sta)
    result = impact.response_summary(np.array(out_dyn), np.array(out_sta))
    t = np.linspace(0, SPANS[0] / v, n_t)
    result.update(
        {
            "bridge.f1_vertical_hz": F1,
            "bridge.spans_m": list(SPANS),
            "traffic.speed": v,
            "histories": {"t": t[::4], "span[2].w_mid": out_dyn[1][::4]},
            "assumptions": ["stand-in: closed-form moving force, not the bridge model"],
        }
    )
    return result


GRID = StudyGrid(years=(1, 4, 8, 12, 16), alphas=(0.0, 0.03), rhos=(0.15,), seeds=(0, 1))


def test_study_outputs_and_report(tmp_path):
    out = tmp_path / "s"
    res = run_study(GRID, standin_case, out, serial=True, progress=False)
    assert res.sweep.complete and len(res.sweep.computed) == 20
    tables = out / "tables"
    csv = pd.read_csv(tables / "cases.csv")
    # CSV cannot tell "" from missing: an all-valid column comes back as NaN floats
    csv["invalid_reason"] = csv["invalid_reason"].astype(object).fillna("")
    pq = pd.read_parquet(tables / "cases.parquet")
    assert len(csv) == len(pq) == 20 * 4  # three spans + governing
    pd.testing.assert_frame_equal(csv, pq, check_dtype=False)
    # IM recomputed here from the raw case files equals the table's
    one = json.loads(case_path(out, "y08-a3-r0.15-s001-fleet").read_text())["result"]
    gov_rows = csv[(csv["case_id"] == "y08-a3-r0.15-s001-fleet") & (csv["location"] == "governing")]
    rs = {j: one[f"span[{j}].w_mid_static.max_abs"] for j in (1, 2, 3)}
    g = max(rs, key=rs.get)
    assert gov_rows["span"].item() == g
    spec = CaseSpec(8, 0.03, 0.15, 1, study_seed=GRID.study_seed)
    assert gov_rows["seed.road"].item() == spec.seeds()["road"]  # how to reproduce it
    assert gov_rows["IM"].item() == pytest.approx(one[f"span[{g}].w_mid.max_abs"] / rs[g] - 1)
    t5 = pd.read_csv(tables / "table5.csv", index_col=0)
    assert list(t5.index) == [1, 4, 8, 12, 16] and "paper mean" in t5.columns
    im0 = impact.jtg_d60_im(F1)
    summary = pd.read_csv(tables / "summary.csv")
    cell = summary[
        (summary["location"] == "governing") & (summary["year"] == 12) & (summary["alpha"] == 0.0)
    ]
    assert t5.loc[12, "alpha=0"] == pytest.approx(cell["IM_mean"].item() / im0)
    codes = pd.read_csv(tables / "codes.csv")
    assert "span 2, L = 40 m" in set(codes["basis"])  # the spans the case function reported
    fit = json.loads((tables / "fit.json").read_text())
    assert fit["fit"] is not None and fit["IM0"] == pytest.approx(im0)
    assert fit["f1_source"].startswith("reported by the case function")
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 4
    assert 'src="http' not in html and "<link" not in html  # one self-contained file
    for text in ("0.107", "0.00345", "Table 5", "stand-in: closed-form", "vbi study --name s"):
        assert text in html
    assert (out / "figures" / "fig15_im.png").stat().st_size > 10_000
    study = json.loads((out / "study.json").read_text())
    assert study["status"] == "complete" and study["runs"][-1]["computed"] == 20
    # IM grows with the year in the stand-in: the table shows it
    assert t5["mean"].iloc[-1] > t5["mean"].iloc[0]


def flagging_case(spec: CaseSpec, workdir: Path) -> dict:
    """The stand-in, with year 16 outside its validity."""
    result = standin_case(spec, workdir)
    if spec.year == 16:
        result["invalid_reason"] = "stand-in: year 16 is outside this model's validity"
    return result


def test_years_outside_the_case_functions_validity_are_left_out_of_the_fit(tmp_path):
    out = tmp_path / "flagged"
    res = run_study(GRID, flagging_case, out, serial=True, progress=False)
    a = res.analysis
    assert a.table5.attrs["invalid_years"] == {
        16: "stand-in: year 16 is outside this model's validity"
    }
    t5 = pd.read_csv(out / "tables" / "table5.csv", index_col=0)
    assert list(t5["valid"]) == [True, True, True, True, False]
    assert "years 16 left out" in a.fit_note
    valid = t5.index != 16
    expected = impact.fit_mu(t5.index[valid].to_numpy(float), t5["mean"][valid].to_numpy(float))
    assert (a.fit.a, a.fit.b, a.fit.c) == pytest.approx((expected.a, expected.b, expected.c))
    html = (out / "report.html").read_text()
    assert "16 (outside validity, not fitted)" in html and "year 16 is outside" in html


def test_one_corrupted_case_is_reported_and_only_it_recomputed(tmp_path):
    out = tmp_path / "s"
    first = run_study(GRID, standin_case, out, serial=True, progress=False, report=False)
    victim = case_path(out, "y04-a0-r0.15-s001-fleet")
    original = json.loads(victim.read_text())
    others = {
        p: (p.read_bytes(), p.stat().st_mtime_ns)
        for p in (out / "cases").glob("*.json")
        if p != victim
    }
    victim.write_bytes(victim.read_bytes()[:-40])  # a truncated file
    again = run_study(GRID, standin_case, out, serial=True, progress=False, report=False)
    assert list(again.sweep.corrupt) == ["y04-a0-r0.15-s001-fleet"]
    assert "unreadable" in again.sweep.corrupt["y04-a0-r0.15-s001-fleet"]
    assert again.sweep.computed == ["y04-a0-r0.15-s001-fleet"]
    assert len(again.sweep.reused) == len(first.sweep.computed) - 1
    for p, (data, mtime) in others.items():
        assert p.read_bytes() == data and p.stat().st_mtime_ns == mtime
    assert json.loads(victim.read_text())["result"] == original["result"]
    assert len(list((out / "cases" / "corrupt").iterdir())) == 1  # kept aside for a look
    runs = json.loads((out / "study.json").read_text())["runs"]
    assert list(runs[-1]["corrupt"]) == ["y04-a0-r0.15-s001-fleet"]


def test_cli_reports_the_damaged_case(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    configure_study(parser)
    argv = [
        "--out",
        str(tmp_path / "c"),
        "--years",
        "1-4",
        "--alphas",
        "0,3%",
        "--rhos",
        "0.15",
        "--seeds",
        "1",
        "--case-function",
        "test_study_resume:standin_case",
        "--serial",
        "--no-progress",
        "--no-report",
    ]
    assert run_command(parser.parse_args(argv)) == 0
    case = case_path(tmp_path / "c", "y02-a3-r0.15-s000-fleet")
    text = case.read_text()
    case.write_text(text.replace('"traffic.speed": 2', '"traffic.speed": 3'))  # an edited value
    capsys.readouterr()
    assert run_command(parser.parse_args(argv)) == 0
    printed = capsys.readouterr().out
    assert "8 cases: 1 computed, 7 reused, 0 failed (recomputed: 1 damaged" in printed
    assert "damaged: y02-a3-r0.15-s000-fleet: checksum does not match" in printed


def test_a_folder_holds_one_study_seed(tmp_path):
    small = StudyGrid(years=(1,), alphas=(0.0,), rhos=(0.15,), seeds=(0,))
    run_study(small, standin_case, tmp_path, serial=True, progress=False, report=False)
    other = StudyGrid(years=(1,), alphas=(0.0,), rhos=(0.15,), seeds=(0,), study_seed=1)
    with pytest.raises(VbiError, match="holds study seed 20140501, not 1"):
        run_study(other, standin_case, tmp_path, serial=True, progress=False, report=False)


KILL_SCRIPT = """
import sys
sys.path.insert(0, {here!r})
from test_study_resume import standin_case
from orchestrator.studies.study import StudyGrid, run_study
grid = StudyGrid(years=tuple(range(1, 13)), alphas=(0.0,), rhos=(0.15,), seeds=(0,),
                 options={{"sleep": {sleep}}})
run_study(grid, standin_case, {out!r}, serial={serial}, n_workers=2, progress=False,
          report=False)
"""


def _kill_midway(out: Path, serial: bool, sleep: float, wait_for: int) -> set[str]:
    """Start a study in its own process group, SIGKILL the group once cases are written."""
    script = KILL_SCRIPT.format(here=str(HERE), out=str(out), serial=serial, sleep=sleep)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, "-c", script],
        cwd=REPO,
        env=env,
        start_new_session=True,
        stderr=subprocess.PIPE,
    )
    try:
        deadline = time.time() + 120
        while time.time() < deadline:
            done = list((out / "cases").glob("y*.json")) if (out / "cases").exists() else []
            if len(done) >= wait_for or proc.poll() is not None:
                break
            time.sleep(0.05)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()[-2000:]
    return {p.stem for p in (out / "cases").glob("y*.json")}


@pytest.mark.parametrize("serial", [True, False], ids=["serial", "dask"])
def test_killed_study_resumes_without_recomputing(tmp_path, serial):
    out = tmp_path / "k"
    finished = _kill_midway(out, serial, sleep=0.4, wait_for=3)
    assert 3 <= len(finished) < 12
    # the same grid as the killed run (its options are part of the case ids)
    grid = StudyGrid(
        years=tuple(range(1, 13)), alphas=(0.0,), rhos=(0.15,), seeds=(0,), options={"sleep": 0.4}
    )
    res = run_study(grid, standin_case, out, serial=True, progress=False, report=False)
    assert res.sweep.complete and not res.sweep.corrupt
    assert set(res.sweep.reused) == finished
    assert set(res.sweep.computed) == {c.case_id for c in grid.cases()} - finished
    assert not list((out / "cases").glob(".*.tmp"))


def test_a_second_study_on_a_busy_folder_is_refused_and_nothing_is_computed_twice(tmp_path):
    out = tmp_path / "busy"
    script = KILL_SCRIPT.format(here=str(HERE), out=str(out), serial=True, sleep=0.3)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    first = subprocess.Popen([sys.executable, "-c", script], cwd=REPO, env=env,
                             stderr=subprocess.PIPE)  # fmt: skip
    try:
        deadline = time.time() + 60
        while not list((out / "cases").glob("y*.json")) if (out / "cases").exists() else True:
            assert time.time() < deadline and first.poll() is None
            time.sleep(0.05)
        grid = StudyGrid(years=tuple(range(1, 13)), alphas=(0.0,), rhos=(0.15,), seeds=(0,),
                         options={"sleep": 0.3})  # fmt: skip
        with pytest.raises(VbiError, match=r"busy is in use by another vbi study \(pid \d+"):
            run_study(grid, standin_case, out, serial=True, progress=False, report=False)
    finally:
        assert first.wait(timeout=120) == 0, first.stderr.read().decode()[-2000:]
    res = run_study(grid, standin_case, out, serial=True, progress=False, report=False)
    assert len(res.sweep.reused) == 12 and not res.sweep.computed  # the first did them all


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--years", ""], "--years '': an empty entry"),
        (["--years", "0"], "year = 0 must be a service year >= 1"),
        (["--rhos", "1"], "rho = 1.0 must be an occupancy in (0, 1)"),
        (["--study-seed", str(2**32)], "must be in [0, 2147483647]"),
        (["--option", "duraton=4"], "--option duraton=4: unknown option; known: duration"),
        (["--option", "duration=-1"], "--option duration=-1: must be > 0"),
        (["--option", "one_road=3"], "--option one_road=3: must be every replicate"),
    ],
)
def test_bad_study_input_is_one_line_before_anything_is_written(tmp_path, argv, words):
    parser = argparse.ArgumentParser()
    configure_study(parser)
    args = parser.parse_args(["--out", str(tmp_path / "s"), "--serial", *argv])
    with pytest.raises(VbiError) as caught:
        run_command(args)
    assert words in str(caught.value) and "\n" not in str(caught.value)
    assert not (tmp_path / "s").exists()
