"""``vbi system traffic``: the SSD of a traffic-bridge system, and its bad input.

A system written by the command must be one ``vbi run`` can run: every argument it could not
run with is a one-line error naming it, exit 2, and no file is written.
"""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from orchestrator.cli import main
from orchestrator.ssp import read_ssv, read_system


@dataclass
class Done:
    returncode: int
    stderr: str


@pytest.fixture
def vbi_system(capsys):
    """``vbi system traffic ARGS`` through the console script's entry point, in process."""

    def run(*args: str) -> Done:
        capsys.readouterr()
        try:
            code = main(["system", "traffic", *args])
        except SystemExit as exc:  # argparse's own errors
            code = int(exc.code)
        return Done(code, capsys.readouterr().err)

    return run


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--rho", "1.5"], "--rho 1.5 must be an occupancy in (0, 1)"),
        (["--rho", "1"], "--rho 1.0 must be an occupancy in (0, 1)"),
        (["--stop=-5"], "--stop -5.0 s must be > 0"),
        (["--step", "0"], "--step 0.0 s must be > 0"),
        (["--road-class", "7"], "road: class_given = 7 must be 1..5"),
        (["--phi=-1e-6"], "road: phi_n0_given = -1e-06 m^3 must be finite and > 0"),
        (["--phi", "nan"], "road: phi_n0_given = nan m^3"),
        (["--year=-3"], "road: year = -3.0 must be finite and >= 0"),
        (["--seed", str(2**32)], "--seed 4294967296 must be in [0, 2147483647]"),
        (["--tyre-seed=-1"], "--tyre-seed -1 must be in [0, 2147483647]"),
    ],
)
def test_an_argument_the_system_could_not_run_with_is_one_line(vbi_system, tmp_path, argv, words):
    out = tmp_path / "bad.ssd"
    done = vbi_system("--out", str(out), *argv)
    assert done.returncode == 2, done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith("vbi: error: vbi system traffic: ") and words in line
    assert "Traceback" not in done.stderr and not out.exists()


def test_the_fleet_system_feeds_the_deck_back_to_the_vehicles(vbi_system, tmp_path):
    out = tmp_path / "fleet.ssd"
    done = vbi_system("--out", str(out), "--stop", "2", "--road-class", "3", "--seed", "4")
    assert done.returncode == 0, done.stderr
    system = read_system(out)
    ends = {(c.start_element, c.start_connector, c.end_element, c.end_connector)
            for c in system.connections}  # fmt: skip
    n_wheels = sum(1 for c in ends if c[2:] == ("bridge", c[3]) and c[3].endswith(".Fz"))
    assert n_wheels > 0
    for j in range(1, n_wheels + 1):
        for var in ("w", "dwdt", "dwdx", "v"):
            assert ("bridge", f"slot[{j}].{var}", "wheelloads", f"wheel[{j}].deck_{var}") in ends
    params = read_ssv(out.with_suffix(".ssv"))
    assert params["traffic.seed"] == 4 and params["wheelloads.road.class_given"] == 3
