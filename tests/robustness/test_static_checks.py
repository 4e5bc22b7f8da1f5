"""A system the FMUs contradict is one line before anything runs (orchestrator.checks).

Each case edits the shipped two_mass system (two real Oscillator FMUs) in tmp_path: a connector
declared with another type or unit than the FMU's variable, a value of the wrong type in an
.ssv or on ``--set``, and an algebraic loop between direct feed-through outputs.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from orchestrator.cli import main
from orchestrator.paths import PACKAGE_ROOT as REPO_ROOT

TWO_MASS = (REPO_ROOT / "ssp" / "examples" / "two_mass.ssd").read_text()
SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="mass2"><ssv:Parameters>{}</ssv:Parameters></ssv:ParameterSet>"""


@pytest.fixture
def system(tmp_path, fmu_builder):
    """``system(*edits) -> Path``: two_mass.ssd with text replacements, on the real FMU."""
    uri = fmu_builder("fmus/examples/Oscillator.py").as_uri()

    def make(*edits: tuple[str, str]) -> Path:
        text = TWO_MASS
        for old, new in edits:
            assert old in text, old
            text = text.replace(old, new)
        path = tmp_path / "s.ssd"
        path.write_text(text.replace("../../build/fmus/Oscillator.fmu", uri))
        return path

    return make


def run(capsys, ssd: Path, *args: str) -> str:
    code = main(["run", str(ssd), "--stop", "0.01", "--no-progress",
                 "--out", str(ssd.parent / "run"), *args])  # fmt: skip
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("vbi: error: "), lines
    return lines[0]


def test_a_connector_declared_integer_on_a_real_variable(system, tmp_path, capsys):
    f_out = '<ssd:Connector name="F_out" kind="output"><ssc:Real unit="N"/></ssd:Connector>'
    f_in = '<ssd:Connector name="F_in" kind="input"><ssc:Real unit="N"/></ssd:Connector>'
    ssd = system(
        (f_out, f_out.replace('<ssc:Real unit="N"/>', "<ssc:Integer/>")),
        (f_in, f_in.replace('<ssc:Real unit="N"/>', "<ssc:Integer/>")),
    )
    line = run(capsys, ssd)
    for fragment in (str(ssd), "'mass1'", "'F_out'", "declared Integer", "as Real"):
        assert fragment in line, line


def test_a_connector_with_another_unit_than_the_fmu(system, tmp_path, capsys):
    x_out = '<ssd:Connector name="x" kind="output"><ssc:Real unit="m"/></ssd:Connector>'
    x_in = '<ssd:Connector name="x_in" kind="input"><ssc:Real unit="m"/></ssd:Connector>'
    ssd = system((x_out, x_out.replace('"m"', '"mm"')),
                 (x_in, x_in.replace('"m"', '"mm"')))  # fmt: skip
    line = run(capsys, ssd)
    assert "'mm'" in line and "'m'" in line and "'x" in line, line


def test_a_connector_that_names_no_variable(system, tmp_path, capsys):
    v = '<ssd:Connector name="v" kind="output"><ssc:Real unit="m/s"/></ssd:Connector>'
    ssd = system((v, v.replace('name="v"', 'name="speed"')))
    assert "'speed'" in run(capsys, ssd)


def _mass2_from_ssv(system, tmp_path: Path, parameters: str) -> Path:
    (tmp_path / "mass2.ssv").write_text(SSV.format(parameters))
    inline = re.search(r'(<ssd:Component name="mass2".*?)<ssd:ParameterBindings>.*?'
                       r"</ssd:ParameterBindings>", TWO_MASS, re.S)  # fmt: skip
    head = inline.group(1)
    binding = '<ssd:ParameterBindings><ssd:ParameterBinding source="mass2.ssv"/>'
    return system((inline.group(0), head + binding + "</ssd:ParameterBindings>"))


def test_a_boolean_value_for_a_real_parameter_in_an_ssv(system, tmp_path, capsys):
    ssd = _mass2_from_ssv(
        system, tmp_path, '<ssv:Parameter name="k"><ssv:Boolean value="true"/></ssv:Parameter>'
    )
    line = run(capsys, ssd)
    for fragment in (str(tmp_path / "mass2.ssv"), "'mass2'", "'k'", "True", "Boolean", "Real"):
        assert fragment in line, line


def test_a_value_for_a_parameter_the_fmu_does_not_have(system, tmp_path, capsys):
    ssd = _mass2_from_ssv(
        system, tmp_path, '<ssv:Parameter name="stiffness"><ssv:Real value="3"/></ssv:Parameter>'
    )
    assert "'stiffness'" in run(capsys, ssd)


@pytest.mark.parametrize("value", ["true", "False"])
def test_a_boolean_value_for_a_real_parameter_on_the_command_line(system, tmp_path, capsys, value):
    line = run(capsys, system(), "--set", f"mass1.k={value}")
    assert f"--set mass1.k={value}" in line and "Boolean" in line, line


def _loop(system, factor: float) -> Path:
    """two_mass with each mass's F_out = kc (x - x_in), a direct feed-through output, driving
    the other's x_in (times ``factor``): an algebraic loop."""
    x_in = '<ssd:Connector name="x_in" kind="input"><ssc:Real unit="m"/></ssd:Connector>'
    no_unit = x_in.replace(' unit="m"', "")
    f_in = '<ssd:Connector name="F_in" kind="input"><ssc:Real unit="N"/></ssd:Connector>'
    f_out = '<ssd:Connector name="F_out" kind="output"><ssc:Real unit="N"/></ssd:Connector>'
    connections = TWO_MASS[
        TWO_MASS.index("<ssd:Connections>") : TWO_MASS.index("</ssd:Connections>")
    ]
    link = '<ssd:Connection startElement="{}" startConnector="F_out" endElement="{}" '
    link += f'endConnector="x_in"><ssc:LinearTransformation factor="{factor}"/></ssd:Connection>'
    loop = "<ssd:Connections>" + link.format("mass1", "mass2") + link.format("mass2", "mass1")
    return system((x_in, no_unit), (f_in, f_in + f_out + no_unit), (connections, loop))


def test_an_algebraic_loop_between_feed_through_outputs(system, tmp_path, capsys):
    ssd = _loop(system, 0.001)
    line = run(capsys, ssd)
    assert "algebraic loop" in line and str(ssd) in line, line
    assert "mass1.F_out -> mass2.x_in" in line and "mass2.F_out -> mass1.x_in" in line, line
    assert "--iterations" in line, line


def test_a_loop_is_found_after_the_same_fmus_ran_loop_free(system, tmp_path, capsys):
    """The check keeps the structures it found loop-free (a study's cases repeat one): the
    same FMUs wired into a loop after a loop-free run are refused all the same."""
    for out in ("free", "free again"):
        code = main(["run", str(system()), "--stop", "0.01", "--no-progress",
                     "--out", str(tmp_path / out)])  # fmt: skip
        assert code == 0, capsys.readouterr().err
    line = run(capsys, _loop(system, 0.001))
    assert "algebraic loop" in line and "mass1.F_out -> mass2.x_in" in line, line


def test_fixed_point_iteration_resolves_an_algebraic_loop(system, tmp_path, capsys):
    # F1 = 5 (x1 - 0.05 F2) and F2 = 8 (x2 - 0.05 F1) hold at every row: each iteration of a
    # step re-evaluates both feed-through outputs (a contraction by 0.25 * 0.4 per pass)
    ssd, out = _loop(system, 0.05), tmp_path / "iterated"
    args = ["run", str(ssd), "--stop", "0.05", "--no-progress", "--set", "mass2.kc=8",
            "--record", "mass*.x", "--record", "mass*.F_out"]  # fmt: skip
    assert main([*args, "--iterations", "20", "--out", str(out)]) == 0, capsys.readouterr().err
    rows = pq.read_table(out / "results.parquet").to_pydict()
    x1, x2 = np.array(rows["mass1.x"]), np.array(rows["mass2.x"])
    f1, f2 = np.array(rows["mass1.F_out"]), np.array(rows["mass2.F_out"])
    assert len(x1) == 51 and np.ptp(x2) > 1e-4  # the masses move
    np.testing.assert_allclose(f1, 5 * (x1 - 0.05 * f2), rtol=0, atol=1e-9)
    np.testing.assert_allclose(f2, 8 * (x2 - 0.05 * f1), rtol=0, atol=1e-9)
    assert "unconverged_steps" not in json.loads((out / "manifest.json").read_text())
    # one repetition of each step does not reach the tolerance: the manifest counts them
    out = tmp_path / "once"
    assert main([*args, "--iterations", "1", "--out", str(out)]) == 0
    assert json.loads((out / "manifest.json").read_text())["unconverged_steps"] == 50


def test_the_shipped_systems_pass(tmp_path, capsys):
    for ssd in sorted((REPO_ROOT / "ssp").glob("*/*.ssd")):
        code = main(["run", str(ssd), "--stop", "0.02", "--no-progress",
                     "--out", str(tmp_path / ssd.stem)])  # fmt: skip
        assert code == 0, capsys.readouterr().err
