"""The pyshim's direct get/set (fmus/common/direct_io.py) against pythonfmu's Python lists.

With the table a VbiSlave hands the shim, a host's fmi2Get/Set of array variables are moved
in C; with ``VBI_DIRECT_IO=0`` every call goes through pythonfmu to the slave's Python
``get_real``/``set_real``, the reference. Both must give the same numbers bit for bit, the
slave's own rules kept: a feed-through output updated after its inputs change (a vehicle's
wheel forces, the road's elevation), a lazy output computed once per step (the Bridge's slot
read), the ``inputs_set`` hook run after each set (a vehicle's input timing), Integer and
Boolean arrays (the traffic's slots) converted as pythonfmu converts them.
"""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.fmu import FmuDescription, FmuInstance
from orchestrator.simulate import simulate
from orchestrator.studies.examples import truck_crossing_system
from orchestrator.studies.systems import traffic_record_patterns, traffic_system

BRIDGE = "fmus/bridge/Bridge.py"


def _runs(monkeypatch, builder, record: list[str], **options) -> dict[str, dict]:
    """The recorded values of one run with the direct path and one without."""
    out = {}
    for direct in ("1", "0"):
        monkeypatch.setenv("VBI_DIRECT_IO", direct)
        out[direct] = simulate(builder, record, **options).data
    return out


@pytest.mark.parametrize("path", ["fleet", "coupled"])
def test_traffic_on_the_bridge_is_the_same_with_and_without_the_direct_path(monkeypatch, path):
    # busy CA traffic: the Traffic's Integer and Boolean slots, the WheelLoads (fleet) or one
    # FMU per vehicle (coupled), the Bridge's lazy slot read, the static bridge
    builder = traffic_system(
        "busy", rho=0.30, seed=3, path=path, road={"roughness_mode": 3, "class_given": 3},
        stop=1.0 if path == "coupled" else 4.0, step=1e-3 if path == "coupled" else 5e-3,
    )  # fmt: skip
    runs = _runs(monkeypatch, builder, traffic_record_patterns() + ["traffic.slot[*].active"])
    direct, lists = runs["1"], runs["0"]
    assert direct.keys() == lists.keys() and len(direct) > 10
    for name in lists:
        np.testing.assert_array_equal(direct[name], lists[name], err_msg=name)
    spans = [np.abs(lists[f"bridge.span[{k}].w_mid"]).max() for k in (1, 2, 3)]
    assert max(spans) > 1e-5  # traffic was on the deck: the comparison saw loads


def test_a_truck_crossing_is_the_same_with_and_without_the_direct_path(monkeypatch):
    # the vehicle's feed-through wheel forces and its inputs_set hook, the road's elevation
    runs = _runs(monkeypatch, truck_crossing_system(), ["*"], stop=6.0)
    direct, lists = runs["1"], runs["0"]
    assert len(lists) > 50
    for name in lists:
        np.testing.assert_array_equal(direct[name], lists[name], err_msg=name)
    assert np.abs(lists["bridge.span[1].w_mid"]).max() > 1e-4  # the truck was on span 1


def _bridge(fmu_builder, monkeypatch, direct: str, name: str) -> tuple[FmuInstance, dict]:
    monkeypatch.setenv("VBI_DIRECT_IO", direct)
    desc = FmuDescription(fmu_builder(BRIDGE, {"n_slots": 3}))
    instance = FmuInstance(name, desc)
    instance.setup(0.0, None)
    instance.exit_initialization()
    names = [f"slot[{i}].{k}" for k in ("x", "y", "Fz", "Fy") for i in (1, 2, 3)]
    outputs = [f"slot[{i}].{k}" for k in ("w", "dwdx") for i in (1, 2, 3)]
    outputs += ["span[3].w_mid", "n_modes"]  # an attribute scalar: always through Python
    batches = {"in": instance.batch(names)["Real"][0], **instance.batch(outputs)}
    return instance, batches


def _slave(instance_name: str, other_than: object = None) -> object:
    """The live Bridge slave ``instance_name``: it runs in this process, behind pythonfmu."""
    import gc

    return next(o for o in gc.get_objects() if type(o).__name__ == "Bridge"
                and getattr(o, "instance_name", "") == instance_name
                and o is not other_than)  # fmt: skip


def _python_reads(slave: object) -> list:
    """Count the Python batch gets of ``slave`` (a spy on the method pythonfmu calls)."""
    calls: list = []
    python_get = slave.get_real
    slave.get_real = lambda vrs: (calls.append(list(vrs)), python_get(vrs))[1]
    return calls


def test_the_bridge_reads_and_writes_its_slots_in_c_and_keeps_its_rules(fmu_builder, monkeypatch):
    results = {}
    for direct in ("1", "0"):
        instance, b = _bridge(fmu_builder, monkeypatch, direct, f"bridge_{direct}")
        try:
            calls = _python_reads(_slave(f"bridge_{direct}"))
            inputs, outputs = b["in"], b["Real"][0]
            seen = []
            for k in range(5):
                inputs.values[:] = [10.0, 60.0, 130.0, 0.0, 1.0, -1.0,
                                     1e5 * (k + 1), 2e5, 3e5, 0.0, 0.0, 0.0]  # fmt: skip
                instance.set(inputs)
                # a set changes the read points: the lazy slot read is done again before
                # the step (a feed-through of x, y), and once after it
                seen.append(instance.get(outputs).copy())
                instance.do_step(k * 1e-3, 1e-3)
                seen.append(instance.get(outputs).copy())
                seen.append(instance.get(outputs).copy())
            seen.append(instance.get(inputs).copy())  # inputs read back as they were set
            seen.append(instance.get(b["Integer"][0]).astype(float))
            results[direct] = (np.concatenate(seen), len(calls))
        finally:
            instance.terminate_and_free()
    (direct, python_calls_direct), (lists, python_calls_lists) = results["1"], results["0"]
    np.testing.assert_array_equal(direct, lists)
    deck = direct[: 15 * 7]  # the 15 reads of 6 slot values and a mid-span deflection
    assert np.count_nonzero(deck) > 50 and np.abs(deck).max() > 1e-9  # the loads moved it
    assert python_calls_lists >= 15  # every read went to Python without the direct path
    assert python_calls_direct == 0  # with it, none of the Real ones did


def test_a_mixed_batch_falls_back_to_python(fmu_builder, monkeypatch):
    # a Real list holding a variable that is no array (here: a Real parameter) is pythonfmu's
    instance, _ = _bridge(fmu_builder, monkeypatch, "1", "bridge_mixed")
    try:
        calls = _python_reads(_slave("bridge_mixed"))
        batch = instance.batch(["slot[1].w", "E"])["Real"][0]
        values = instance.get(batch)
        assert len(calls) == 1 and values[1] > 1e9  # E of concrete, Pa
    finally:
        instance.terminate_and_free()


def test_a_reset_slave_registers_again(fmu_builder, monkeypatch):
    # pythonfmu's fmi2Reset replaces the Python slave: the old table must not be read again
    instance, b = _bridge(fmu_builder, monkeypatch, "1", "bridge_reset")
    inputs, outputs = b["in"], b["Real"][0]

    def three_steps() -> np.ndarray:
        seen = []
        for k in range(3):
            inputs.values[:] = [10.0, 60.0, 130.0, 0.0, 0.0, 0.0, 2e5, 2e5, 2e5, 0.0, 0.0, 0.0]
            inputs.forget_sent()
            instance.set(inputs)
            instance.do_step(k * 1e-3, 1e-3)
            seen.append(instance.get(outputs).copy())
        return np.concatenate(seen)

    try:
        first = three_steps()
        old = _slave("bridge_reset")
        instance.fmu.reset()  # fmpy's FMU2Slave: raises on an error status
        instance.setup(0.0, None)
        instance.exit_initialization()
        new = _slave("bridge_reset", other_than=old)
        assert new._direct is not None and new._direct.table[0] == 1
        calls = _python_reads(new)
        np.testing.assert_array_equal(three_steps(), first)
        assert calls == [] and np.abs(first).max() > 1e-9
    finally:
        instance.terminate_and_free()
