"""Bad input to `vbi run`: one clear line naming what and where, exit code 2, no traceback.

Each case writes a small broken system into tmp_path around the real Oscillator/Faulty FMUs.
"""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from orchestrator.cli import main

REPO_ROOT = Path(__file__).resolve().parents[2]

CONNECTOR = '<ssd:Connector name="{n}" kind="{k}"><ssc:{t}{u}/></ssd:Connector>'


def write_ssd(path: Path, components: dict, connections: list, stop: float = 0.1) -> Path:
    """components: name -> (fmu path, [(connector, kind, type, unit)], {param: value})."""
    elems = []
    for name, (fmu, connectors, params) in components.items():
        conns = "".join(
            CONNECTOR.format(n=n, k=k, t=t, u=f' unit="{u}"' if u else "")
            for n, k, t, u in connectors
        )
        bindings = ""
        if params:
            ps = "".join(
                f'<ssv:Parameter name="{p}"><ssv:Real value="{v}"/></ssv:Parameter>'
                for p, v in params.items()
            )
            bindings = (
                "<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
                f'<ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>{ps}'
                "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>"
                "</ssd:ParameterBinding></ssd:ParameterBindings>"
            )
        elems.append(
            f'<ssd:Component name="{name}" source="{fmu}"><ssd:Connectors>{conns}'
            f"</ssd:Connectors>{bindings}</ssd:Component>"
        )
    links = "".join(
        f'<ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" '
        f'endConnector="{d}"/>'
        for a, b, c, d in connections
    )
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssd:SystemStructureDescription version="1.0" name="broken" '
        'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
        'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">'
        f'<ssd:System name="broken"><ssd:Elements>{"".join(elems)}</ssd:Elements>'
        f"<ssd:Connections>{links}</ssd:Connections></ssd:System>"
        f'<ssd:DefaultExperiment startTime="0" stopTime="{stop}"/>'
        "</ssd:SystemStructureDescription>"
    )
    return path


@pytest.fixture(scope="module")
def fmus(fmu_builder):
    return {
        "osc": fmu_builder("fmus/examples/Oscillator.py"),
        "faulty": fmu_builder("fmus/examples/Faulty.py"),
    }


OSC_OUT = [("x", "output", "Real", "m"), ("F_out", "output", "Real", "N")]
OSC_IN = [("x_in", "input", "Real", "m"), ("F_in", "input", "Real", "N")]


def two_osc(tmp_path, fmus, connections, connectors=None, name="s.ssd"):
    conns = connectors or OSC_OUT + OSC_IN
    comps = {"a": (fmus["osc"], conns, {"kc": 1.0}), "b": (fmus["osc"], conns, {})}
    return write_ssd(tmp_path / name, comps, connections)


def run_cli(capsys, *argv) -> tuple[int, str]:
    code = main(["run", *map(str, argv), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    return code, err[-1] if err else ""


def assert_one_line(code, line, *fragments):
    assert code == 2
    assert line.startswith("vbi: error: ")
    for f in fragments:
        assert f in line, line


GOOD = [("a", "F_out", "b", "F_in"), ("b", "x", "a", "x_in")]


def test_good_system_runs(tmp_path, fmus, capsys):
    code, _ = run_cli(capsys, two_osc(tmp_path, fmus, GOOD), "--out", tmp_path / "r")
    assert code == 0
    assert json.loads((tmp_path / "r" / "manifest.json").read_text())["status"] == "ok"


def test_missing_ssd(tmp_path, capsys):
    code, line = run_cli(capsys, tmp_path / "nope.ssd", "--out", tmp_path / "r")
    assert_one_line(code, line, "nope.ssd")


def test_malformed_xml(tmp_path, capsys):
    bad = tmp_path / "bad.ssd"
    bad.write_text("<ssd:SystemStructureDescription><unclosed></ssd:SystemStructureDescription>")
    code, line = run_cli(capsys, bad, "--out", tmp_path / "r")
    assert_one_line(code, line, "bad.ssd")


def test_not_an_ssp_archive(tmp_path, capsys):
    bad = tmp_path / "bad.ssp"
    bad.write_bytes(b"\x00\x01 not a zip")
    code, line = run_cli(capsys, bad, "--out", tmp_path / "r")
    assert_one_line(code, line, "bad.ssp")


def test_missing_fmu(tmp_path, fmus, capsys):
    ssd = write_ssd(tmp_path / "s.ssd", {"a": (tmp_path / "gone.fmu", OSC_OUT, {})}, [])
    code, line = run_cli(capsys, ssd, "--out", tmp_path / "r")
    assert_one_line(code, line, "gone.fmu")


def test_fmu_that_is_not_a_zip(tmp_path, fmus, capsys):
    fake = tmp_path / "fake.fmu"
    fake.write_text("hello")
    ssd = write_ssd(tmp_path / "s.ssd", {"a": (fake, OSC_OUT, {})}, [])
    code, line = run_cli(capsys, ssd, "--out", tmp_path / "r")
    assert_one_line(code, line, "fake.fmu")


def test_unknown_component_in_connection(tmp_path, fmus, capsys):
    ssd = two_osc(tmp_path, fmus, GOOD + [("ghost", "x", "a", "F_in")])
    code, line = run_cli(capsys, ssd, "--out", tmp_path / "r")
    assert_one_line(code, line, "ghost")


def test_unknown_connector(tmp_path, fmus, capsys):
    ssd = two_osc(tmp_path, fmus, [("a", "nonesuch", "b", "F_in")])
    code, line = run_cli(capsys, ssd, "--out", tmp_path / "r")
    assert_one_line(code, line, "nonesuch")


def test_output_to_output(tmp_path, fmus, capsys):
    ssd = two_osc(tmp_path, fmus, [("a", "x", "b", "x")])
    code, line = run_cli(capsys, ssd, "--out", tmp_path / "r")
    assert_one_line(code, line, "a.x", "b.x")


def test_real_to_integer_type_mismatch(tmp_path, fmus, capsys):
    conns = OSC_OUT + [("x_in", "input", "Integer", None), ("F_in", "input", "Real", "N")]
    ssd = two_osc(tmp_path, fmus, [("a", "x", "b", "x_in")], connectors=conns)
    code, line = run_cli(capsys, ssd, "--out", tmp_path / "r")
    assert_one_line(code, line, "x_in")


def test_unit_mismatch(tmp_path, fmus, capsys):
    ssd = two_osc(tmp_path, fmus, [("a", "x", "b", "F_in")])  # m -> N
    code, line = run_cli(capsys, ssd, "--out", tmp_path / "r")
    assert_one_line(code, line, "unit", "a.x", "b.F_in")


def _rewrite_fmu(src: Path, dst: Path, edit) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            result = edit(item.filename, data)
            if result is not None:
                zout.writestr(item, result)
    return dst


def test_unconnected_input_without_start(tmp_path, fmus, capsys):
    def drop_start(name, data):
        if name != "modelDescription.xml":
            return data
        text = data.decode()
        head, tail = text.split('name="x_in"', 1)
        tail = tail.replace('<Real start="0" unit="m"/>', '<Real unit="m"/>', 1)
        return (head + 'name="x_in"' + tail).encode()

    fmu = _rewrite_fmu(fmus["osc"], tmp_path / "nostart.fmu", drop_start)
    ssd = write_ssd(tmp_path / "s.ssd", {"a": (fmu, OSC_OUT + OSC_IN, {})}, [])
    code, line = run_cli(capsys, ssd, "--out", tmp_path / "r")
    assert_one_line(code, line, "a.x_in", "not connected")


def test_fmu_for_another_platform(tmp_path, fmus, capsys):
    fmu = _rewrite_fmu(
        fmus["osc"], tmp_path / "win.fmu", lambda n, d: None if "linux64" in n else d
    )
    ssd = write_ssd(tmp_path / "s.ssd", {"a": (fmu, OSC_OUT, {})}, [])
    code, line = run_cli(capsys, ssd, "--out", tmp_path / "r")
    assert_one_line(code, line, "win.fmu", "linux64")


def test_fmu_of_unsupported_fmi_version(tmp_path, fmus, capsys):
    def fmi1(name, data):
        if name == "modelDescription.xml":
            return data.replace(b'fmiVersion="2.0"', b'fmiVersion="1.0"')
        return data

    fmu = _rewrite_fmu(fmus["osc"], tmp_path / "old.fmu", fmi1)
    ssd = write_ssd(tmp_path / "s.ssd", {"a": (fmu, OSC_OUT, {})}, [])
    code, line = run_cli(capsys, ssd, "--out", tmp_path / "r")
    assert_one_line(code, line, "old.fmu", "1.0")


@pytest.mark.parametrize(
    "args, fragments",
    [
        (["--set", "ghost.k=1"], ["ghost"]),
        (["--set", "a.nonesuch=1"], ["nonesuch"]),
        (["--set", "a.k=stiff"], ["a.k", "stiff"]),
        (["--set", "a.x=1"], ["a.x", "output"]),
        (["--set", "novalue"], ["novalue"]),
        (["--step", "0"], ["step"]),
        (["--step=-1e-3"], ["step"]),
        (["--stop", "0"], ["stop"]),
        (["--start", "1", "--stop", "0.5"], ["stop"]),
    ],
)
def test_bad_command_line_values(tmp_path, fmus, capsys, args, fragments):
    ssd = two_osc(tmp_path, fmus, GOOD)
    code, line = run_cli(capsys, ssd, "--out", tmp_path / "r", *args)
    assert_one_line(code, line, *fragments)


FAULTY_CONNS = [("u", "input", "Real", "m"), ("F", "output", "Real", "N")]


def faulty_system(tmp_path, fmus):
    comps = {
        "osc": (fmus["osc"], OSC_OUT + OSC_IN, {"x0": 1.0}),
        "faulty": (fmus["faulty"], FAULTY_CONNS, {}),
    }
    conns = [("osc", "x", "faulty", "u"), ("faulty", "F", "osc", "F_in")]
    return write_ssd(tmp_path / "f.ssd", comps, conns, stop=1.0)


def test_fmu_error_names_instance_and_time_and_keeps_partial_results(tmp_path, fmus, capsys):
    out = tmp_path / "r"
    code, line = run_cli(
        capsys, faulty_system(tmp_path, fmus), "--out", out, "--set", "faulty.fail_at=0.5"
    )
    assert_one_line(code, line, "faulty", "doStep", "t=0.499", "failing on purpose")
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "failed" and "failing on purpose" in manifest["error"]
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 500  # header, t = 0 and the 499 completed steps
    assert json.loads((out / "summary.json").read_text())["status"] == "failed"


@pytest.mark.parametrize(
    "setting, words",
    [
        pytest.param("faulty.nan_at=0.25", ("F", "not finite", "t=0.25"), id="non-finite coupling"),
        pytest.param("faulty.gain=nan", ("gain", "nan"), id="bad parameter at initialisation"),
    ],
)
def test_a_faulty_value_is_one_line_naming_it(tmp_path, fmus, capsys, setting, words):
    code, line = run_cli(
        capsys, faulty_system(tmp_path, fmus), "--out", tmp_path / "r", "--set", setting
    )
    assert_one_line(code, line, "faulty", *words)


def test_no_traceback_without_debug_and_traceback_with_it(tmp_path):
    cmd = [sys.executable, "-m", "orchestrator.cli", "run", str(tmp_path / "nope.ssd")]
    cmd += ["--out", str(tmp_path / "run")]
    plain = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO_ROOT)
    assert plain.returncode == 2
    assert "Traceback" not in plain.stderr and len(plain.stderr.strip().splitlines()) == 1
    debug = subprocess.run(cmd + ["--debug"], capture_output=True, text=True, cwd=REPO_ROOT)
    assert debug.returncode != 0 and "Traceback" in debug.stderr
