"""The master's compiled step (orchestrator/step_kernel.c) against its Python reference.

The same system run twice through the real master and the real FMUs: once with the compiled
step and recording (``CompiledStep``, ``Sampler``), once with ``compiled_step`` made to refuse
so that ``_python_fast_step`` and the Python recording run. Every recorded value must be the
same bit for bit (the vehicles' held-input timing depends on which inputs were set again, so
this also checks that a set of unchanged values is skipped exactly as in Python), and a failing
FMU must stop both with the same error.
"""

from __future__ import annotations

import numpy as np
import pytest
from c_tools import build_c_fmu, gcc

import orchestrator.master as master_module
from orchestrator.errors import VbiError
from orchestrator.master import CoSimulation, MasterOptions
from orchestrator.record import MemoryRecorder
from orchestrator.ssp import Component, Connection, Connector, System
from orchestrator.studies.examples import truck_crossing_system

try:
    gcc()
except FileNotFoundError:  # pragma: no cover - the project's machines have gcc
    pytest.skip("gcc is needed to compile the C FMUs and the step", allow_module_level=True)


def run(system: System, compiled: bool, monkeypatch, stop: float | None = None, **options):
    """(recorder, simulation) of a run of every output; the compiled step on or refused."""
    with monkeypatch.context() as patch:
        if not compiled:
            patch.setattr(master_module, "compiled_step", lambda *a: (None, "refused here"))
        stop = system.stop_time if stop is None else stop
        sim = CoSimulation(system, MasterOptions(step=system.step_size, stop=stop, **options))
        recorder = MemoryRecorder()
        sim.run(record=["*"], recorder=recorder)
    return recorder, sim


def assert_same_rows(a: MemoryRecorder, b: MemoryRecorder) -> None:
    assert a.names == b.names and a.times == b.times
    rows_a, rows_b = a.data, b.data  # (each .data gathers every row anew)
    for name in a.names:
        np.testing.assert_array_equal(rows_a[name], rows_b[name], err_msg=name, strict=True)


def test_a_truck_crossing_steps_and_records_bit_for_bit_as_the_python_step(monkeypatch):
    system = truck_crossing_system().system()
    # 4.3 s: the approach (the truck starts 100 m before the deck at 25 m/s) and 0.3 s on it
    compiled, sim = run(system, True, monkeypatch, stop=4.3)
    assert sim.compiled_reason == "" and sim._compiled is not None
    python, reference = run(system, False, monkeypatch, stop=4.3)
    assert reference._compiled is None and reference.compiled_reason == "refused here"
    assert_same_rows(compiled, python)
    deck = compiled.data["bridge.span[1].w_mid"]  # the first span, under the truck
    assert np.max(np.abs(deck)) > 1e-4  # the truck is on the deck: the check is not vacuous
    assert set(sim.seconds) == set(sim.order) and all(s > 0 for s in sim.seconds.values())


def types_system(fmu, **b_parameters) -> System:
    """TypesC a -> b by Real (scaled and shifted), Integer and Boolean; b's String unlinked."""
    outs = [Connector(n, "output", t) for n, t in (("r", "Real"), ("n", "Integer"),
                                                   ("b", "Boolean"))]  # fmt: skip
    ins = [Connector(f"{n}_in", "input", t) for n, t in (("r", "Real"), ("n", "Integer"),
                                                        ("b", "Boolean"))]  # fmt: skip
    comps = {
        "a": Component("a", str(fmu), fmu, outs, {"prefix": "a", "offset": 10}),
        "b": Component("b", str(fmu), fmu, ins + outs, {"prefix": "b", **b_parameters}),
    }
    links = [Connection("a", "r", "b", "r_in", factor=2.5, offset=-1.0),
             Connection("a", "n", "b", "n_in"), Connection("a", "b", "b", "b_in")]  # fmt: skip
    return System("types", comps, links, 0.0, 0.02, 1e-3)


def test_integer_boolean_and_a_scaled_real_connection_are_exchanged_as_in_python(monkeypatch):
    system = types_system(build_c_fmu("TypesC"), invert=True)
    compiled, sim = run(system, True, monkeypatch)
    assert sim._compiled is not None
    python, _ = run(system, False, monkeypatch)
    assert_same_rows(compiled, python)
    k = np.arange(21)
    np.testing.assert_array_equal(compiled.data["b.r"][1:], 2.5 * k[1:] - 1.0 + k[1:])


def test_a_string_connection_keeps_the_python_step(monkeypatch):
    fmu = build_c_fmu("TypesC")
    system = types_system(fmu)
    system.connections.append(Connection("a", "s", "b", "s_in"))
    system.components["a"].connectors.append(Connector("s", "output", "String"))
    system.components["b"].connectors.append(Connector("s_in", "input", "String"))
    _, sim = run(system, True, monkeypatch)
    assert sim._compiled is None and "exchanges a String" in sim.compiled_reason


def test_a_failing_step_stops_both_steps_with_the_same_error(monkeypatch):
    fmu = build_c_fmu("CounterC")
    out = [Connector("count", "output", "Integer"), Connector("time", "output", "Real")]
    system = System("c", {"c": Component("c", str(fmu), fmu, out, {"limit": 3, "on_limit": 2})},
                    [], 0.0, 0.01, 1e-3)  # fmt: skip
    errors = []
    for compiled in (True, False):
        with pytest.raises(VbiError) as caught:
            run(system, compiled, monkeypatch)
        errors.append(str(caught.value))
    assert errors[0] == errors[1] and "fmi2Error" in errors[0] and "t=0.003" in errors[0]


# ----------------------------------------------------------------------------- in process
# The in-process engine's slaves stepped from C too: the shim's direct get/set on a table the
# engine makes, the slave's do_step through a callback (orchestrator/inprocess.py).


def test_in_process_a_truck_crossing_steps_bit_for_bit_as_the_python_step(monkeypatch):
    system = truck_crossing_system().system()
    covered = ["bridge.span[*].w_mid", "vehicle1.wheel[*].Fz", "road.point[*].r"]
    rows = {}
    for record in (covered, ["*"]):  # recorded in C / every variable: recorded in Python
        for compiled in (True, False):
            with monkeypatch.context() as patch:
                if not compiled:
                    patch.setattr(master_module, "compiled_step", lambda *a: (None, "refused"))
                sim = CoSimulation(system, MasterOptions(step=system.step_size, stop=4.3,
                                                         engine="in-process"))  # fmt: skip
                recorder = MemoryRecorder()
                sim.run(record=record, recorder=recorder)
            assert (sim._compiled is not None) == compiled, sim.compiled_reason
            rows[len(record), compiled] = recorder
        assert_same_rows(rows[len(record), True], rows[len(record), False])
    assert np.max(np.abs(rows[len(covered), True].data["bridge.span[1].w_mid"])) > 1e-4


def test_in_process_a_failing_step_stops_both_steps_with_the_same_error(monkeypatch):
    from conftest import REPO_ROOT

    from orchestrator.build import build_fmu

    fmu = build_fmu(REPO_ROOT / "fmus/examples/Faulty.py", REPO_ROOT / "build/test-fmus").path
    out = [Connector("x", "output", "Real")]
    system = System("f", {"f": Component("f", str(fmu), fmu, out, {"fail_at": 0.003})}, [],
                    0.0, 0.01, 1e-3)  # fmt: skip
    errors, reasons = [], []
    for compiled in (True, False):
        with monkeypatch.context() as patch:
            if not compiled:
                patch.setattr(master_module, "compiled_step", lambda *a: (None, "refused"))
            sim = CoSimulation(system, MasterOptions(step=1e-3, stop=0.01, engine="in-process"))
            with pytest.raises(VbiError) as caught:
                sim.run(record=["f.x"], recorder=MemoryRecorder())
        errors.append(str(caught.value))
        reasons.append(sim.compiled_reason)
    assert reasons == ["", "refused"]
    assert errors[0] == errors[1] and "failing on purpose" in errors[0] and "t=0.002" in errors[0]
