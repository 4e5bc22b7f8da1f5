"""Output problems and signals: one line and exit 2, run folders whole and never mixed.

A read-only output folder (a folder nobody may write into: mode 555, and the immutable flag
for root, whom modes do not stop), a full disk (a file size limit on the process,
RLIMIT_FSIZE: a write beyond it fails as on a full disk), SIGTERM and SIGINT during a run, a
failed run into a folder holding an earlier run, a damaged results.csv, and the recorder's
block interface, all on the shipped example systems and their real FMUs.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from orchestrator.cli import main
from orchestrator.paths import PACKAGE_ROOT as REPO_ROOT
from orchestrator.record import RUN_FILES, Recorder, write_json_atomic

TWO_MASS = REPO_ROOT / "ssp" / "examples" / "two_mass.ssd"
FAULTY = REPO_ROOT / "ssp" / "examples" / "faulty.ssd"
VBI = [sys.executable, "-m", "orchestrator.cli"]


def one_error_line(code: int, err: str, *fragments: str) -> str:
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("vbi: error: "), err
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0], lines[0]
    return lines[0]


def vbi(capsys, *argv) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    return code, capsys.readouterr().err


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def assert_whole_run(folder: Path, status: str) -> dict:
    """The folder holds one run: the files its manifest lists, with their sizes, no others."""
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["status"] == status
    present = {p.name for p in folder.iterdir()}
    assert present == set(manifest["files"]) | {"manifest.json"}, present
    for name, size in manifest["files"].items():
        assert (folder / name).stat().st_size == size
    if "results.csv" in present:
        rows = len((folder / "results.csv").read_text().splitlines()) - 1
        assert pq.read_table(folder / "results.parquet").num_rows == rows
        assert json.loads((folder / "summary.json").read_text())["samples"] == rows
    return manifest


@pytest.fixture
def read_only(tmp_path):
    """A folder no one can write into (skips where that cannot be made)."""
    folder = tmp_path / "read-only"
    folder.mkdir()
    folder.chmod(0o555)
    immutable = os.geteuid() == 0 and subprocess.run(["chattr", "+i", str(folder)]).returncode == 0
    try:
        (folder / "probe").touch()
    except OSError:
        yield folder
    else:
        pytest.skip("cannot make a read-only folder here")
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(folder)])
        folder.chmod(0o755)


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "two_mass"
    assert main(["run", str(TWO_MASS), "--stop", "0.05", "--no-progress", "--out", str(out)]) == 0
    return out


@pytest.mark.parametrize(
    "command",
    [
        ["run", TWO_MASS, "--stop", "0.01", "--no-progress", "--out", "{ro}/run"],
        ["run", TWO_MASS, "--stop", "0.01", "--no-progress", "--out", "{ro}"],
        ["export-fmu", TWO_MASS, "--out", "{ro}/two_mass.fmu"],
        ["plot", "{run}", "--out", "{ro}/plot.png"],
        ["figures", "road", "--out", "{ro}/figures"],
        ["build", "--out", "{ro}/fmus"],
    ],
    ids=["run-new", "run-into", "export-fmu", "plot", "figures", "build"],
)
def test_a_read_only_output_folder_is_one_line(command, read_only, finished_run, capsys):
    argv = [str(a).format(ro=read_only, run=finished_run) for a in command]
    one_error_line(*vbi(capsys, *argv), str(read_only), "cannot write")
    assert list(read_only.iterdir()) == []


def _limited(limit: int):
    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def test_a_full_disk_leaves_the_previous_run_as_it_was(finished_run, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(finished_run, out)
    before = snapshot(out)
    # 400 kB: the FMUs' binaries (350 kB) still extract, the results of every variable over
    # 5 s (950 kB of CSV) do not fit
    cmd = VBI + ["run", str(TWO_MASS), "--stop", "5", "--record", "*", "--no-progress"]
    done = subprocess.run(cmd + ["--out", str(out)], capture_output=True, text=True,
                          preexec_fn=_limited(400_000), cwd=REPO_ROOT, timeout=120)  # fmt: skip
    one_error_line(done.returncode, done.stderr, f"{out}/results.csv", "cannot write")
    assert snapshot(out) == before
    assert sorted(p.name for p in out.iterdir()) == sorted(before)  # no staging, no .tmp


def test_a_full_disk_in_a_new_folder_leaves_no_half_written_file(tmp_path):
    out = tmp_path / "run"
    cmd = VBI + ["run", str(TWO_MASS), "--stop", "5", "--record", "*", "--no-progress"]
    done = subprocess.run(cmd + ["--out", str(out)], capture_output=True, text=True,
                          preexec_fn=_limited(400_000), cwd=REPO_ROOT, timeout=120)  # fmt: skip
    one_error_line(done.returncode, done.stderr, "cannot write")
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_ends_the_run_with_whole_files(signum, tmp_path):
    out = tmp_path / "run"
    cmd = VBI + ["run", str(TWO_MASS), "--stop", "1000", "--no-progress", "--out", str(out)]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, cwd=REPO_ROOT)
    deadline = time.monotonic() + 60
    while not list(out.glob(".vbi-run-*/results.parquet")):  # a row group written: running
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.05)
    proc.send_signal(signum)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 128 + signum, err
    assert err.strip() == f"vbi: interrupted by {signal.Signals(signum).name}"
    manifest = assert_whole_run(out, "interrupted")
    assert 0 < manifest["time_reached"] < 1000


def test_a_failed_run_replaces_the_previous_run_whole(finished_run, tmp_path, capsys):
    out = tmp_path / "run"
    shutil.copytree(finished_run, out)
    assert main(["plot", str(out)]) == 0  # plot.png belongs to the first run
    code, err = vbi(capsys, "run", FAULTY, "--set", "faulty.fail_at=0.05", "--no-progress",
                    "--out", out)  # fmt: skip
    one_error_line(code, err, "failing on purpose")
    manifest = assert_whole_run(out, "failed")
    assert manifest["system"] == str(FAULTY)
    assert "faulty.F" in (out / "results.csv").read_text().splitlines()[0]


def test_a_run_failing_before_its_first_row_leaves_the_previous_run(finished_run, tmp_path,
                                                                     capsys):  # fmt: skip
    out = tmp_path / "run"
    shutil.copytree(finished_run, out)
    before = snapshot(out)
    code, err = vbi(capsys, "run", FAULTY, "--set", "faulty.gain=nan", "--no-progress",
                    "--out", out)  # fmt: skip
    one_error_line(code, err, "faulty", "gain", "nan")
    assert snapshot(out) == before
    assert sorted(p.name for p in out.iterdir()) == sorted(before)


def test_a_run_failing_in_a_new_folder_leaves_its_manifest(tmp_path, capsys):
    out = tmp_path / "run"
    code, err = vbi(capsys, "run", FAULTY, "--set", "faulty.gain=nan", "--no-progress",
                    "--out", out)  # fmt: skip
    one_error_line(code, err, "gain")
    assert "gain" in assert_whole_run(out, "failed")["error"]


@pytest.mark.parametrize(
    "content, fragment",
    [
        ('time,a\n0,1\n1,"x\n', "not a results table"),
        ("time,a\n0,1\n1,x\n", "column 'a' holds 'x'"),
        ("", "not a results table"),
        ("a,b\n1,2\n", "no 'time' column"),
        (b"\xff\xfe\x00", "not a results table"),
    ],
)
def test_a_damaged_results_table_is_one_line(finished_run, tmp_path, capsys, content, fragment):
    out = tmp_path / "run"
    shutil.copytree(finished_run, out)
    csv = out / "results.csv"
    csv.write_bytes(content if isinstance(content, bytes) else content.encode())
    one_error_line(*vbi(capsys, "plot", out), str(csv), fragment)
    assert not (out / "plot.png").exists()


@pytest.mark.parametrize("interval", ["0", "-1", "nan", "inf"])
def test_an_output_interval_that_is_not_a_positive_time(interval, tmp_path, capsys):
    code, err = vbi(capsys, "run", TWO_MASS, "--stop", "0.01", "--no-progress",
                    f"--output-interval={interval}", "--out", tmp_path / "r")  # fmt: skip
    one_error_line(code, err, "--output-interval")
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("interval", ["0.0015", "0.0005"])
def test_an_output_interval_that_is_not_a_whole_number_of_steps(interval, tmp_path, capsys):
    # rows are communication points: 1.5 or 0.5 steps would be recorded at other times
    code, err = vbi(capsys, "run", TWO_MASS, "--stop", "0.01", "--step", "0.001", "--no-progress",
                    f"--output-interval={interval}", "--out", tmp_path / "r")  # fmt: skip
    one_error_line(code, err, f"--output-interval {float(interval)!r}", "whole number of steps")
    assert not (tmp_path / "r" / "results.csv").exists()


def test_an_output_interval_of_whole_steps_records_every_so_many(tmp_path, capsys):
    out = tmp_path / "r"
    code, err = vbi(capsys, "run", TWO_MASS, "--stop", "0.0105", "--step", "0.001",
                    "--no-progress", "--output-interval=0.003", "--out", out)  # fmt: skip
    assert code == 0, err
    times = pq.read_table(out / "results.parquet")["time"].to_pylist()
    assert times == pytest.approx([0.0, 0.003, 0.006, 0.009, 0.0105])  # and the stop time


def test_samples_writes_what_sample_writes_row_by_row(tmp_path):
    rng = np.random.default_rng(3)
    times = np.arange(23) * 0.1
    values = rng.normal(size=(23, 3))
    values[4, 0] = values[9, 0] = values.max() + 1  # a tie: the first time counts
    values[:, 2] = np.nan
    values[7, 2] = -2.0
    names, units = ["a.x", "a.v", "b.F"], ["m", "m/s", None]
    rows = Recorder(tmp_path / "rows", row_group=5)
    rows.start(names, units)
    for t, v in zip(times, values, strict=True):
        rows.sample(t, v)
    rows.close("ok")
    blocks = Recorder(tmp_path / "blocks", row_group=5)
    blocks.start(names, units)
    for lo, hi in ((0, 3), (3, 4), (4, 17), (17, 23)):
        blocks.samples(times[lo:hi], values[lo:hi])
    blocks.close("ok")
    for name in RUN_FILES[:3]:
        assert (tmp_path / "rows" / name).read_bytes() == (tmp_path / "blocks" / name).read_bytes()
    summary = json.loads((tmp_path / "blocks" / "summary.json").read_text())["variables"]
    assert summary["a.x"]["time_of_max"] == pytest.approx(0.4)
    assert summary["b.F"]["max"] == -2.0 and summary["b.F"]["time_of_max"] == pytest.approx(0.7)
    assert pq.ParquetFile(tmp_path / "blocks" / "results.parquet").metadata.num_row_groups == 5


def test_a_json_write_that_fails_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "summary.json"
    path.write_text('{"old": true}')

    class Unwritable:
        def __str__(self) -> str:
            raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        write_json_atomic(path, {"a": 1, "b": Unwritable()})
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]
    assert path.read_text() == '{"old": true}'
