"""The built Traffic FMU run through fmpy: continuity, acceleration bound, slots, errors."""

from __future__ import annotations

import zipfile
from dataclasses import replace

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from fmus.common.kernel import library_name
from fmus.traffic.kernel import SOURCE
from fmus.traffic.model import TrafficConfig, TrafficModel

STRUCTURE = {"n_slots_heavy": 12, "n_slots_light": 18, "n_slots_car": 30}
N = sum(STRUCTURE.values())
FIELDS = ("x", "v", "y")


@pytest.fixture(scope="module")
def traffic_fmu(fmu_builder, tmp_path_factory):
    fmu = fmu_builder("fmus/traffic/Traffic.py", structure=STRUCTURE)
    unzipped = extract(str(fmu), unzipdir=str(tmp_path_factory.mktemp("traffic")))
    return fmu, unzipped, read_model_description(str(fmu))


def open_slave(traffic_fmu, name="traffic", logging=False, **params):
    fmu, unzipped, md = traffic_fmu
    vr = {v.name: v.valueReference for v in md.modelVariables}
    kind = {v.name: v.type for v in md.modelVariables}
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzipped,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    slave.instantiate(loggingOn=logging)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    for key, value in params.items():
        setter = {
            "Real": slave.setReal,
            "Integer": slave.setInteger,
            "Boolean": slave.setBoolean,
            "String": slave.setString,
        }[kind[key]]
        setter([vr[key]], [value])
    slave.exitInitializationMode()
    return slave, vr


def read_slots(slave, vr):
    out = {
        f: np.array(slave.getReal([vr[f"slot[{k}].{f}"] for k in range(1, N + 1)])) for f in FIELDS
    }
    out["active"] = np.array(slave.getBoolean([vr[f"slot[{k}].active"] for k in range(1, N + 1)]))
    out["lane"] = np.array(slave.getInteger([vr[f"slot[{k}].lane"] for k in range(1, N + 1)]))
    out["type"] = np.array(slave.getInteger([vr[f"slot[{k}].type"] for k in range(1, N + 1)]))
    return out


def simulate(slave, vr, t_end, dt):
    rec = [read_slots(slave, vr)]
    t = 0.0
    while t < t_end - 1e-12:
        slave.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        t += dt
        rec.append(read_slots(slave, vr))
    return {k: np.array([r[k] for r in rec]) for k in rec[0]}


def test_model_description_declares_slots_in_order_with_units(traffic_fmu):
    _, _, md = traffic_fmu
    names = [v.name for v in md.modelVariables]
    first = {f: names.index(f"slot[1].{f}") for f in ("active", "type", "lane", "y", "x", "v")}
    assert list(first.values()) == sorted(first.values())  # one field after the other
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["slot[1].x"] == "m" and units["slot[60].v"] == "m/s"
    assert units["stats.v_mean"] == "m/s"
    assert f"slot[{N}].active" in names and f"slot[{N + 1}].x" not in names


@pytest.fixture(scope="module")
def busy(traffic_fmu):
    slave, vr = open_slave(traffic_fmu, occupancy=0.3, warmup_factor=1.0, seed=2)
    rec = simulate(slave, vr, 30.0, 0.01)
    stats = slave.getReal([vr[n] for n in ("stats.v_mean", "stats.v_std", "stats.density")])
    slave.terminate()
    slave.fmi2FreeInstance(slave.component)  # no dlclose: see docs/master.md
    return rec, stats


def test_slot_types_heavy_then_light_then_car(busy):
    rec, _ = busy
    expected = [1] * 12 + [2] * 18 + [3] * 30
    assert np.all(rec["type"] == expected)


def test_positions_continuous_and_acceleration_bounded(busy):
    rec, _ = busy
    act = rec["active"]
    both = act[1:] & act[:-1]
    dx = np.diff(rec["x"], axis=0)[both]
    v = rec["v"][1:][both]
    assert both.sum() > 5000
    # no jump: the distance of a step is the step's mean speed times dt, which is <= max v dt
    assert np.all(dx >= 0.0) and np.all(dx <= 37.5 * 0.01 + 1e-9)
    assert np.all(np.abs(dx - v * 0.01) <= 0.5 * 37.5 * 0.01**2 + 1e-9)
    acc = np.diff(rec["v"], axis=0)[both] / 0.01
    assert acc.min() >= -37.5 - 1e-6 and acc.max() <= 7.5 + 1e-6
    assert np.abs(np.diff(rec["y"], axis=0)[both]).max() < 0.05


def test_slots_kept_while_in_zone(busy):
    rec, _ = busy
    act, x = rec["active"], rec["x"]
    assert np.all(x[act] >= -100.0) and np.all(x[act] <= 380.0)
    for k in range(N):
        on = act[:, k]
        flips = np.flatnonzero(np.diff(on.astype(int)) != 0) + 1
        for a, b in zip(np.r_[0, flips], np.r_[flips, on.size], strict=True):
            if on[a]:
                # one vehicle per active stretch: x rises monotonically, never wraps
                assert np.all(np.diff(x[a:b, k]) >= 0.0)
                if 0 < a:
                    assert x[a, k] <= -100.0 + 0.4
                if b < on.size:
                    assert x[b - 1, k] >= 380.0 - 0.4
    assert act.sum(axis=1).min() > 10  # busy traffic keeps many slots in use


def test_statistics_outputs(busy):
    _, (v_mean, v_std, density) = busy
    assert 0.0 < v_mean <= 37.5 and v_std > 0.0
    assert 0.0 < density < 1.0 / 7.5


def test_single_truck_convoy(traffic_fmu):
    slave, vr = open_slave(
        traffic_fmu, "convoy", scenario="convoy", convoy="1:1:20.0:-99.0", zone_end=360.0
    )
    rec = simulate(slave, vr, 25.0, 0.05)
    slave.terminate()
    slave.fmi2FreeInstance(slave.component)  # no dlclose: see docs/master.md
    t = np.arange(rec["x"].shape[0]) * 0.05
    x_true = -99.0 + 20.0 * t
    on = x_true <= 360.0
    assert np.array_equal(rec["active"][:, 0], on)
    assert rec["x"][on, 0] == pytest.approx(x_true[on], abs=1e-9)
    assert not rec["active"][:, 1:].any()


def test_too_few_slots_stop_with_an_error_naming_the_count(traffic_fmu, capfd):
    # 14 trucks 10 m apart at 20 m/s: the 13th enters the 480 m zone at t = 16 s
    slave, vr = open_slave(
        traffic_fmu,
        "overflow",
        logging=True,
        scenario="convoy",
        convoy=";".join(f"1:{1 + k % 2}:20:{-300 - 10 * k}" for k in range(14)),
    )
    t = 0.0
    with pytest.raises(Exception, match="fmi2DoStep"):
        while t < 40.0:
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=0.5)
            t += 0.5
    assert t == pytest.approx(15.5)
    log = capfd.readouterr().out
    assert "needs 13 heavy-truck slots" in log and "n_slots_heavy >= 13" in log


def test_bad_parameter_is_an_fmi_error_at_initialisation(traffic_fmu, capfd):
    # pythonfmu 0.7 logs the error of exitInitializationMode but returns fmi2OK from it; the
    # FMU then refuses to step
    slave, vr = open_slave(traffic_fmu, "bad", logging=True, occupancy=1.5)
    log = capfd.readouterr().out
    assert "[ERROR]" in log and "Traffic: occupancy = 1.5 must be in [0, 1)" in log
    with pytest.raises(Exception, match="fmi2DoStep"):
        slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)


def test_occupancy_definition_is_declared_and_checked(traffic_fmu, capfd):
    _, _, md = traffic_fmu
    var = {v.name: v for v in md.modelVariables}["occupancy_definition"]
    assert (var.type, var.causality, var.start) == ("String", "parameter", "cover")
    assert "vehicles per cell" in var.description
    slave, vr = open_slave(traffic_fmu, "reading", logging=True, occupancy_definition="density")
    log = capfd.readouterr().out
    assert "[ERROR]" in log and "occupancy_definition = 'density' must be one of" in log
    with pytest.raises(Exception, match="fmi2DoStep"):
        slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)


def test_fmu_steps_with_its_kernel_as_the_numpy_model_and_restores_its_state(traffic_fmu):
    fmu, _, _ = traffic_fmu
    with zipfile.ZipFile(fmu) as zf:  # the kernel beside its source: no compiler needed
        assert f"resources/fmus/traffic/{library_name(SOURCE)}" in zf.namelist()
    params = {"occupancy": 0.3, "warmup_factor": 1.0, "seed": 6}
    slave, vr = open_slave(traffic_fmu, "state", **params)
    ref = TrafficModel(replace(TrafficConfig(), **params), tuple(STRUCTURE.values()),
                       compiled=False)  # fmt: skip
    dt = 0.02
    try:
        for k in range(1, 301):  # 6 s against the numpy step, every output
            slave.doStep(currentCommunicationPoint=(k - 1) * dt, communicationStepSize=dt)
            ref.advance((k - 1) * dt + dt)  # the FMU's time, to the last bit
            got = read_slots(slave, vr)
            np.testing.assert_array_equal(got["active"], ref.active)
            np.testing.assert_array_equal(got["lane"], ref.lane)
            for f in FIELDS:
                np.testing.assert_allclose(got[f], getattr(ref, f), rtol=0, atol=1e-12)
        assert ref.active.sum() > 10
        state = slave.getFMUState()
        first = simulate_from(slave, vr, 300, 150, dt)  # over at least one CA node
        slave.setFMUState(state)
        again = simulate_from(slave, vr, 300, 150, dt)
        slave.freeFMUState(state)
    finally:
        slave.terminate()
        slave.fmi2FreeInstance(slave.component)  # no dlclose: see docs/master.md
    for f in ("active", "lane", *FIELDS):
        np.testing.assert_array_equal(again[f], first[f])
    assert not np.array_equal(first["x"][0], first["x"][-1])


def simulate_from(slave, vr, k0, steps, dt):
    rec = []
    for k in range(k0, k0 + steps):
        slave.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
        rec.append(read_slots(slave, vr))
    return {k: np.array([r[k] for r in rec]) for k in rec[0]}
