"""What a run does with the stop time, every FMI status of doStep, and every variable type.

Real C FMUs (tests/exchange/c_fmus), run through `vbi run` and the real master:

- CounterC counts its steps and, at its limit, returns the status its parameter ``on_limit``
  names: fmi2Discard with fmi2Terminated (the FMU ends the simulation), fmi2Discard alone,
  fmi2Error, fmi2Fatal, fmi2Warning, fmi2Pending. It aborts the process when a master calls
  it against FMI's rules (anything after fmi2Fatal, fmi2Terminate after fmi2Error), so those
  runs go through a child process.
- TypesC has an input, an output and a parameter of every type; two of them are connected by
  Integer, Boolean, String and Real, recorded by default, and set with ``--set``.
- fmpy's ``simulate_fmu`` is the reference for the stop time and for the end of a run an FMU
  terminates.
"""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from c_tools import build_c_fmu, gcc
from fmpy import simulate_fmu

from orchestrator.cli import main
from orchestrator.master import MasterOptions
from orchestrator.ssp import Component, Connection, Connector, System, write_ssd

try:
    gcc()
except FileNotFoundError:  # pragma: no cover - the project's machines have gcc
    pytest.skip("gcc is needed to compile the C FMUs", allow_module_level=True)

COUNTER_OUT = [Connector("count", "output", "Integer"), Connector("time", "output", "Real"),
               Connector("done", "output", "Boolean")]  # fmt: skip
TYPES_OUT = [Connector(n, "output", t) for n, t in
             (("r", "Real"), ("n", "Integer"), ("b", "Boolean"), ("s", "String"))]  # fmt: skip
TYPES_IN = [Connector(f"{n}_in", "input", t) for n, t in
            (("r", "Real"), ("n", "Integer"), ("b", "Boolean"), ("s", "String"))]  # fmt: skip


def ssd(path: Path, components: dict[str, tuple[Path, list, dict]], connections=(),
        stop: float = 0.01, step: float = 1e-3) -> Path:  # fmt: skip
    """An SSD of C FMUs: {name: (fmu, connectors, parameters)}."""
    comps = {n: Component(n, str(f), f, list(c), dict(p)) for n, (f, c, p) in components.items()}
    write_ssd(System("s", comps, list(connections), 0.0, stop, step), path, fmu_dir_rel=None)
    return path


def vbi(capsys, *argv) -> tuple[int, str, str]:
    code = main(["run", *map(str, argv), "--no-progress"])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def vbi_child(*argv) -> subprocess.CompletedProcess:
    """`vbi run` in a child process: an FMU that aborts cannot take the test run with it."""
    cmd = [sys.executable, "-m", "orchestrator.cli", "run", *map(str, argv), "--no-progress"]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def one_error_line(code: int, err: str, *fragments: str) -> str:
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("vbi: error: "), err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def table(out: Path) -> dict[str, np.ndarray]:
    return {k: np.asarray(v) for k, v in pq.read_table(out / "results.parquet").to_pydict().items()}


def manifest(out: Path) -> dict:
    return json.loads((out / "manifest.json").read_text())


def with_fixed_step(fmu: Path, out: Path) -> Path:
    """A copy of ``fmu`` that declares canHandleVariableCommunicationStepSize false."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                old = b'canHandleVariableCommunicationStepSize="true"'
                assert old in data
                data = data.replace(old, b'canHandleVariableCommunicationStepSize="false"')
            dst.writestr(info, data)
    return out


@pytest.fixture(scope="module")
def counter() -> Path:
    return build_c_fmu("CounterC")


@pytest.fixture(scope="module")
def oscillator() -> Path:
    return build_c_fmu("OscillatorC")


@pytest.fixture(scope="module")
def types() -> Path:
    return build_c_fmu("TypesC")


# ------------------------------------------------------------------------------ stop time
def test_schedule_whole_steps_and_a_last_shorter_one():
    assert MasterOptions(step=1e-3, stop=5e-4).schedule() == (0, 5e-4)
    whole, last = MasterOptions(step=1e-3, stop=1.5e-3).schedule()
    assert whole == 1 and last == pytest.approx(5e-4, rel=1e-12)
    assert MasterOptions(step=0.1, stop=0.3).schedule() == (3, 0.0)  # 0.3/0.1 = 2.9999999999999996
    assert MasterOptions(step=1e-3, stop=1.0).schedule() == (1000, 0.0)


@pytest.mark.parametrize("stop, times", [(0.0005, [0.0, 0.0005]),
                                         (0.0015, [0.0, 0.001, 0.0015])])  # fmt: skip
def test_a_stop_between_two_steps_is_reached_by_a_last_shorter_step(
    counter, tmp_path, capsys, stop, times
):
    system = ssd(tmp_path / "c.ssd", {"c": (counter, COUNTER_OUT, {"limit": 100})})
    code, _, err = vbi(capsys, system, "--stop", stop, "--step", 0.001, "--out", tmp_path / "r")
    assert code == 0, err
    rows = table(tmp_path / "r")
    np.testing.assert_array_equal(rows["time"], times)
    # the FMU was stepped to stop exactly: its own clock says so
    np.testing.assert_array_equal(rows["c.time"], times)
    np.testing.assert_array_equal(rows["c.count"], np.arange(len(times)))
    m = manifest(tmp_path / "r")
    assert (m["status"], m["steps"], m["time_reached"]) == ("ok", len(times) - 1, stop)
    # fmpy's simulate_fmu lands on the stop time the same way
    reference = simulate_fmu(str(counter), stop_time=stop, output_interval=0.001,
                             fmi_type="CoSimulation", start_values={"limit": 100})  # fmt: skip
    np.testing.assert_array_equal(reference["time"], times)
    np.testing.assert_array_equal(reference["count"], rows["c.count"])


def test_the_last_shorter_step_of_a_coupled_system_equals_a_run_with_that_step(
    oscillator, tmp_path, capsys
):
    osc = [Connector("x", "output", "Real"), Connector("F_out", "output", "Real"),
           Connector("x_in", "input", "Real"), Connector("F_in", "input", "Real")]  # fmt: skip
    system = ssd(
        tmp_path / "o.ssd",
        {"a": (oscillator, osc, {"x0": 0.1, "k": 10.0, "kc": 5.0}), "b": (oscillator, osc, {})},
        [Connection("a", "F_out", "b", "F_in"), Connection("b", "x", "a", "x_in")],
    )
    for name, step in (("short", 0.001), ("whole", 0.0005)):
        code, _, err = vbi(capsys, system, "--stop", 0.0005, "--step", step,
                           "--record", "*.x", "--out", tmp_path / name)  # fmt: skip
        assert code == 0, err
    short, whole = table(tmp_path / "short"), table(tmp_path / "whole")
    assert list(short["time"]) == [0.0, 0.0005]
    for column in ("a.x", "b.x"):
        np.testing.assert_array_equal(short[column], whole[column])


def test_a_last_shorter_step_an_fmu_cannot_take_is_refused_before_the_run(
    counter, tmp_path, capsys
):
    fixed = with_fixed_step(counter, tmp_path / "fixed.fmu")
    system = ssd(tmp_path / "c.ssd", {"c": (fixed, COUNTER_OUT, {})})
    code, _, err = vbi(capsys, system, "--stop", 0.0015, "--step", 0.001, "--out", tmp_path / "r")
    one_error_line(code, err, str(system), "component 'c'", "fixed.fmu", "0.0015",
                   "canHandleVariableCommunicationStepSize", "0.001 or 0.002")  # fmt: skip
    assert not (tmp_path / "r" / "results.csv").exists()
    # a whole number of steps needs no shorter one
    code, _, err = vbi(capsys, system, "--stop", 0.002, "--step", 0.001, "--out", tmp_path / "r")
    assert code == 0, err


# ------------------------------------------------------------------------------ FMI status
@pytest.mark.parametrize("fraction", [0.0, 0.5])
def test_an_fmu_that_ends_the_simulation_ends_the_run_cleanly(counter, tmp_path, capsys, fraction):
    params = {"limit": 3, "on_limit": 0, "fraction": fraction}
    system = ssd(tmp_path / "c.ssd", {"c": (counter, COUNTER_OUT, params)})
    out = tmp_path / "r"
    code, printed, err = vbi(capsys, system, "--out", out)
    reached = 0.003 + fraction * 0.001
    assert code == 0 and err == "", err
    assert f"component 'c' ended the simulation at t={reached:g} s" in printed
    m = manifest(out)
    assert m["status"] == "terminated" and m["time_reached"] == pytest.approx(reached)
    assert m["terminated"]["instance"] == "c"
    assert m["terminated"]["step_from"] == pytest.approx(0.003)
    assert m["terminated"]["last_successful_time"] == pytest.approx(reached)
    assert "count reached its limit 3" in m["terminated"]["message"]
    assert json.loads((out / "summary.json").read_text())["status"] == "terminated"
    rows = table(out)
    # fmpy ends it at the same time with the same rows (it records the last one twice)
    reference = simulate_fmu(str(counter), stop_time=0.01, output_interval=0.001,
                             fmi_type="CoSimulation", start_values=params)  # fmt: skip
    times, first = np.unique(reference["time"], return_index=True)
    np.testing.assert_allclose(rows["time"], times, rtol=1e-12)
    np.testing.assert_array_equal(rows["c.count"], reference["count"][first])
    np.testing.assert_array_equal(rows["c.done"], reference["done"][first])


def test_an_fmu_ending_a_coupled_run_leaves_the_rows_where_every_fmu_was(
    counter, oscillator, tmp_path, capsys
):
    params = {"limit": 3, "on_limit": 0, "fraction": 0.5}
    system = ssd(tmp_path / "c.ssd", {"c": (counter, COUNTER_OUT, params),
                                      "o": (oscillator, [Connector("x", "output", "Real")],
                                            {"x0": 0.1})})  # fmt: skip
    out = tmp_path / "r"
    code, _, err = vbi(capsys, system, "--out", out)
    assert code == 0, err
    m = manifest(out)
    assert m["status"] == "terminated" and m["steps"] == 3
    assert m["time_reached"] == pytest.approx(0.003)  # the last time both FMUs reached
    assert m["terminated"]["last_successful_time"] == pytest.approx(0.0035)
    np.testing.assert_allclose(table(out)["time"], [0.0, 0.001, 0.002, 0.003], rtol=1e-12)


def test_a_discarded_step_is_reported_as_not_taken(counter, tmp_path):
    system = ssd(tmp_path / "c.ssd", {"c": (counter, COUNTER_OUT, {"limit": 3, "on_limit": 1})})
    done = vbi_child(system, "--out", tmp_path / "r")
    line = one_error_line(done.returncode, done.stderr, "instance 'c'", "discarded the step",
                          "t=0.003 s to 0.004 s", "not taken", "cannot count past 3")  # fmt: skip
    assert "failed" not in line
    m = manifest(tmp_path / "r")
    assert m["status"] == "discarded" and m["time_reached"] == pytest.approx(0.003)
    assert list(table(tmp_path / "r")["c.count"]) == [0, 1, 2, 3]


@pytest.mark.parametrize("on_limit, status", [(2, "fmi2Error"), (3, "fmi2Fatal"),
                                              (5, "fmi2Pending")])  # fmt: skip
def test_error_fatal_and_pending_stop_the_run_within_fmis_rules(
    counter, tmp_path, on_limit, status
):
    # CounterC aborts on fmi2Terminate after fmi2Error and on any call after fmi2Fatal
    system = ssd(tmp_path / "c.ssd", {"c": (counter, COUNTER_OUT,
                                            {"limit": 3, "on_limit": on_limit})})  # fmt: skip
    done = vbi_child(system, "--out", tmp_path / "r")
    assert "called after" not in done.stderr, done.stderr
    one_error_line(done.returncode, done.stderr, "instance 'c'", "doStep", "t=0.003", status)
    m = manifest(tmp_path / "r")
    assert m["status"] == "failed" and status in m["error"]
    assert list(table(tmp_path / "r")["c.count"]) == [0, 1, 2, 3]


def test_an_error_during_an_iterated_step_frees_no_saved_state(counter, tmp_path):
    system = ssd(tmp_path / "c.ssd", {"c": (counter, COUNTER_OUT, {"limit": 3, "on_limit": 2})})
    done = vbi_child(system, "--iterations", 2, "--out", tmp_path / "r")
    assert "called after" not in done.stderr, done.stderr
    one_error_line(done.returncode, done.stderr, "instance 'c'", "fmi2Error")


def test_warnings_go_on_and_are_counted_in_the_manifest(counter, tmp_path, capsys):
    system = ssd(tmp_path / "c.ssd", {"c": (counter, COUNTER_OUT, {"limit": 3, "on_limit": 4})})
    code, _, err = vbi(capsys, system, "--out", tmp_path / "r")
    assert code == 0, err
    m = manifest(tmp_path / "r")
    assert m["status"] == "ok" and m["steps"] == 10
    assert m["warnings"] == {"c": {"count": 7, "last": "count 10 is past its limit 3"}}


# ------------------------------------------------------------------------------ types
def two_types(path: Path, fmu: Path, **b_params) -> Path:
    """a -> b: TypesC's Integer, Boolean, String and Real outputs into the other's inputs."""
    links = [Connection("a", x, "b", f"{x}_in") for x in ("r", "n", "b", "s")]
    return ssd(path, {"a": (fmu, TYPES_OUT, {"prefix": "a", "offset": 10}),
                      "b": (fmu, TYPES_IN + TYPES_OUT, {"prefix": "b", **b_params})},
               links, stop=0.005)  # fmt: skip


def expected(k: np.ndarray, n_in, b_in, s_in, r_in, offset, invert, prefix) -> dict:
    """TypesC's outputs after its k-th step from the inputs it held (see TypesC.c)."""
    return {
        "n": n_in + offset + k,
        "b": np.asarray(b_in, bool) ^ bool(invert) ^ (k % 2 == 1),
        "s": np.array([f"{prefix}{kk}[{si}]" for kk, si in zip(k, s_in, strict=True)]),
        "r": r_in + k,
    }


def test_integer_boolean_and_string_are_connected_and_recorded_with_their_types(
    types, tmp_path, capsys
):
    system = two_types(tmp_path / "t.ssd", types, invert=True)
    out = tmp_path / "r"
    code, _, err = vbi(capsys, system, "--out", out)  # the default recording: every output
    assert code == 0, err
    rows = table(out)
    k = np.arange(6)
    a = expected(k, 0, False, [""] * 6, 0.0, 10, False, "a")
    # b steps after a (Gauss-Seidel): it holds a's outputs of the same step
    b = expected(k, a["n"], a["b"], a["s"], a["r"], 0, True, "b")
    b["n"][0], b["b"][0], b["s"][0], b["r"][0] = 0, True, "b0[]", 0.0  # initialised from starts
    for name, want in [*(("a." + v, a[v]) for v in a), *(("b." + v, b[v]) for v in b)]:
        np.testing.assert_array_equal(rows[name], want, err_msg=name)
    schema = pq.read_schema(out / "results.parquet")
    assert [str(schema.field(f"a.{v}").type) for v in ("r", "n", "b", "s", "level_out")] == [
        "double", "int32", "bool", "string", "int32"]  # fmt: skip
    lines = (out / "results.csv").read_text().splitlines()
    head = lines[0].split(",")
    second = dict(zip(head, lines[2].split(","), strict=True))
    assert (second["a.n"], second["a.b"], second["a.s"], second["b.s"]) == (
        "11", "true", '"a1[]"', '"b1[a1[]]"')  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())["variables"]
    assert summary["a.n"]["type"] == "Integer" and summary["a.n"]["max"] == 15
    assert summary["b.s"] == {"unit": None, "type": "String", "last": "b5[a5[]]"}


def test_every_type_is_settable_on_the_command_line(types, tmp_path, capsys):
    system = two_types(tmp_path / "t.ssd", types)
    out = tmp_path / "r"
    prefix = 'say "hi", a'  # quotes and a comma: the CSV quotes it, Parquet keeps it
    code, _, err = vbi(capsys, system, "--out", out, "--record", "*",
                       "--set", f"a.prefix={prefix}", "--set", "a.offset=-4",
                       "--set", "a.invert=true", "--set", "b.level=high",
                       "--set", "a.s_in=hello", "--set", "a.n_in=3",
                       "--set", "a.b_in=1")  # fmt: skip
    assert code == 0, err
    rows = table(out)
    k = np.arange(6)
    a = expected(k, 3, True, ["hello"] * 6, 0.0, -4, True, prefix)
    for v in a:
        np.testing.assert_array_equal(rows[f"a.{v}"], a[v], err_msg=v)
    assert set(rows["b.level_out"]) == {2} and set(rows["a.level_out"]) == {1}
    assert set(rows["a.prefix"]) == {prefix} and set(rows["a.invert"]) == {True}
    csv = (out / "results.csv").read_text()
    assert '"say ""hi"", a1[hello]"' in csv
    assert manifest(out)["parameters"]["b.level"] == "high"


@pytest.mark.parametrize(
    "assignment, fragments",
    [("a.offset=2.5", ["--set a.offset=2.5", "whole number"]),
     ("a.invert=maybe", ["--set a.invert=maybe", "Boolean"]),
     ("b.level=medium", ["--set b.level=medium", "'medium'"])],
)  # fmt: skip
def test_a_value_of_the_wrong_type_is_one_line(types, tmp_path, capsys, assignment, fragments):
    system = two_types(tmp_path / "t.ssd", types)
    code, _, err = vbi(capsys, system, "--out", tmp_path / "r", "--set", assignment)
    one_error_line(code, err, *fragments)


def test_a_linear_transformation_on_an_integer_connection_is_one_line(types, tmp_path, capsys):
    # connectors without a declared type: only the FMUs say that n is an Integer
    system = ssd(tmp_path / "t.ssd", {"a": (types, TYPES_OUT, {}), "b": (types, TYPES_IN, {})},
                 [Connection("a", "n", "b", "n_in")])  # fmt: skip
    text = (
        system.read_text()
        .replace("<ssc:Integer />", "")
        .replace(
            'endConnector="n_in" />',
            'endConnector="n_in"><ssc:LinearTransformation factor="2" /></ssd:Connection>',
        )
    )
    assert "LinearTransformation" in text and "ssc:Integer" not in text
    system.write_text(text)
    code, _, err = vbi(capsys, system, "--out", tmp_path / "r")
    one_error_line(code, err, "a.n -> b.n_in", "factor 2", "Real connections only", "Integer")


def test_strings_in_memory_are_str_arrays(types, tmp_path):
    from orchestrator.simulate import simulate
    from orchestrator.ssp import read_system

    run = simulate(read_system(two_types(tmp_path / "t.ssd", types)), ["b.s", "b.n", "a.b"])
    assert run.status == "ok"
    assert list(run["b.s"]) == [f"b{k}[a{k}[]]" if k else "b0[]" for k in range(6)]
    assert run["b.n"].dtype == float and list(run["b.n"]) == [0, 12, 14, 16, 18, 20]
    assert pa.array(run["b.s"]).type == pa.string()
