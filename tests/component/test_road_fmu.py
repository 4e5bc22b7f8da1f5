"""The built Road FMU through fmpy: same r as the physics module, errors named in the FMI log."""

from __future__ import annotations

import math
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from fmus.common.kernel import library_name
from fmus.road.deterioration import Deterioration
from fmus.road.measured import read_profile_csv
from fmus.road.model import RoadConfig, RoadModel
from orchestrator.fmu import forget_log, log_callbacks
from orchestrator.ssp import read_ssv

K = 6


class RoadInstance:
    """One fmpy FMU2Slave instance of the Road FMU that keeps the FMU's log messages."""

    def __init__(self, path, params: dict, unzip_dir):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        self._sink = self._log
        cb = log_callbacks("road", self._sink)  # the process-wide logger (orchestrator/fmu.py)
        self.dir = extract(str(path), unzipdir=str(unzip_dir))
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="road",
        )
        self.fmu.instantiate(callbacks=cb, loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)
        for name, value in params.items():
            self.set(name, value)
        self.fmu.enterInitializationMode()

    def _log(self, status, message):
        self.messages.append((status, message))

    def set(self, name, value):
        vr = [self.vr[name]]
        kind = self.types[name]
        if kind == "Real":
            self.fmu.setReal(vr, [float(value)])
        elif kind == "Integer":
            self.fmu.setInteger(vr, [int(value)])
        elif kind == "String":
            self.fmu.setString(vr, [str(value)])
        else:
            self.fmu.setBoolean(vr, [bool(value)])

    def reals(self, names):
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def close(self, terminate=True):
        # fmi2FreeInstance only: fmpy's freeInstance() also unloads the shared library, and a
        # pythonfmu binary unloaded while Python objects it made are alive can crash the
        # process later (see orchestrator/fmu.py, terminate_and_free).
        try:
            if terminate:
                self.fmu.terminate()
        finally:
            self.fmu.fmi2FreeInstance(self.fmu.component)
            forget_log("road", self._sink)


@pytest.fixture(scope="module")
def road_fmu(fmu_builder):
    return fmu_builder("fmus/road/Road.py", structure={"n_points": K})


def _points():
    x = np.array([-1000.0, -0.3, 0.0, 123.456, 349.99, 1350.0])
    y = np.array([-3.075, -1.875, 0.675, 3.075, -0.675, 0.0])
    return x, y


def _query(inst, x, y):
    inst.fmu.setReal([inst.vr[f"point[{k + 1}].x"] for k in range(K)], list(x))
    inst.fmu.setReal([inst.vr[f"point[{k + 1}].y"] for k in range(K)], list(y))
    r = inst.reals([f"point[{k + 1}].r" for k in range(K)])
    s = inst.reals([f"point[{k + 1}].drdx" for k in range(K)])
    return r, s


def test_fmu_returns_the_physics_r_for_the_calibrated_year(road_fmu, tmp_path):
    det_params = read_ssv("ssp/params/road_deterioration.ssv")
    inst = RoadInstance(road_fmu, {"seed": 7, "year": 13.0, **det_params}, tmp_path)
    try:
        inst.fmu.exitInitializationMode()
        x, y = _points()
        r, s = _query(inst, x, y)  # feed-through: no step needed
        inst.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
        r2, s2 = _query(inst, x + 0.01, y)
        phi, iri = inst.reals(["phi_n0", "IRI"])
        cls = inst.fmu.getInteger([inst.vr["road_class"], inst.vr["road_class_iso8608"]])
    finally:
        inst.close()
    det = Deterioration(
        det_params["iri0"], det_params["eta"], det_params["snc"], det_params["esal0"]
    )
    model = RoadModel(RoadConfig(phi_n0=float(det.phi_n0(13.0)), seed=7))
    r_ref, s_ref = model.query(x, y)
    np.testing.assert_allclose(r, r_ref, rtol=0, atol=1e-15)
    np.testing.assert_allclose(s, s_ref, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r2, model.query(x + 0.01, y)[0], rtol=0, atol=1e-15)
    assert phi == pytest.approx(float(det.phi_n0(13.0)), rel=1e-14)
    assert iri == pytest.approx(float(det.iri(13.0)), rel=1e-14)
    assert list(cls)[0] == 4  # table 2: year 13 is "poor" (D)
    # and an independent check on the values themselves: the direct cosine sum
    comp = model.components.patch_averaged(0.345)
    exact = comp.evaluate(x[3:4])[3, 0]  # x = 123.456 m on lane 2 left track (y = 3.075)
    assert r[3] == pytest.approx(exact, abs=1e-4 * math.sqrt(model.psd.variance()))


def test_fmu_class_mode_and_measured_csv(road_fmu, tmp_path):
    xs = np.linspace(0.0, 350.0, 701)
    deck = 0.002 * np.cos(2 * math.pi * xs / 23.0)
    csv = tmp_path / "deck2011.csv"
    rows = "".join(f"{a:.17g},{b:.17g}\n" for a, b in zip(xs, deck, strict=True))
    csv.write_text("x,r\n" + rows)
    params = {"roughness_mode": 3, "class_given": 5, "seed": 3, "measured_csv": str(csv)}
    inst = RoadInstance(road_fmu, params, tmp_path / "fmu")
    try:
        inst.fmu.exitInitializationMode()
        x, y = _points()
        r, _ = _query(inst, x, y)
        (phi,) = inst.reals(["phi_n0"])
    finally:
        inst.close()
    assert phi == 1280e-6
    names = ("lane1_right", "lane1_left", "lane2_right", "lane2_left")
    cfg = RoadConfig(phi_n0=1280e-6, seed=3, measured=read_profile_csv(csv, names))
    np.testing.assert_allclose(r, RoadModel(cfg).query(x, y)[0], rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    "name, value, text",
    [
        ("n2", -1.0, "n2 = -1.0"),
        ("dx", 0.5, "dx = 0.5"),
        ("roughness_mode", 9, "roughness_mode = 9"),
        ("coherence_model", 0, "coherence_model = 0"),
        ("year", -3.0, "year = -3.0"),
        ("measured_csv", "/no/such/file.csv", "measured_csv = '/no/such/file.csv'"),
    ],
)
def test_bad_parameter_is_an_fmi_error_naming_variable_and_value(
    road_fmu, tmp_path, name, value, text
):
    # fmus/common/slave.py: exitInitializationMode logs the error (pythonfmu cannot return
    # it there) and every later doStep fails with fmi2Error and the same message.
    inst = RoadInstance(road_fmu, {name: value}, tmp_path)
    try:
        inst.fmu.exitInitializationMode()
        errors = [m for status, m in inst.messages if status >= 3]  # 3 = fmi2Error
        assert any(text in m for m in errors), inst.messages
        n_logged = len(inst.messages)
        with pytest.raises(Exception, match="fmi2DoStep failed"):
            inst.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
        assert any(text in m for _, m in inst.messages[n_logged:])
    finally:
        inst.close(terminate=False)


def test_fmu_caps_eq24_past_class_e_and_says_so(road_fmu, tmp_path):
    inst = RoadInstance(road_fmu, {"year": 20.0}, tmp_path)
    try:
        inst.fmu.exitInitializationMode()
        phi, phi_model, iri = inst.reals(["phi_n0", "phi_n0_model", "IRI"])
        (cls,) = inst.fmu.getInteger([inst.vr["road_class"]])
    finally:
        inst.close()
    det = Deterioration(1.0, 0.089516, 3.914518, 1.0)  # the FMU's defaults: calibrated set
    assert phi == 2.048e-3 and cls == 5
    assert phi_model == pytest.approx(float(det.phi_n0(20.0)), rel=1e-14) and phi_model > 0.5
    assert iri == pytest.approx(float(det.iri(20.0)), rel=1e-14)
    warnings = [m for status, m in inst.messages if status == 1]  # 1 = fmi2Warning
    assert any("capped at phi_n0_max" in m for m in warnings), inst.messages


def test_fmu_carries_its_compiled_query_and_steps_points_off_the_road(road_fmu, tmp_path):
    # the kernel beside its source in the FMU (vbi build), so a host needs no compiler
    with zipfile.ZipFile(road_fmu) as zf:
        names = zf.namelist()
    assert f"resources/fmus/road/{library_name('fmus/road/road_kernel.c')}" in names
    inst = RoadInstance(road_fmu, {"seed": 2, "roughness_mode": 3, "class_given": 3}, tmp_path)
    try:
        inst.fmu.exitInitializationMode()
        x, y = _points()
        rows = []
        for k in range(3):  # moving points, the last one off the road's end at the last step
            xk = x + 3.7 * k + np.where(k == 2, [-10.0, 0, 0, 0, 0, 10.0], 0.0)
            rows.append((xk, *_query(inst, xk, y)))
            (n_off,) = inst.fmu.getInteger([inst.vr["n_out_of_range"]])
            inst.fmu.doStep(currentCommunicationPoint=1e-3 * k, communicationStepSize=1e-3)
        said = [m for _, m in inst.messages if "numpy query runs" in m]
    finally:
        inst.close()
    assert not said, said  # the compiled query ran
    model = RoadModel(RoadConfig(phi_n0=80e-6, seed=2))
    for xk, r, s in rows:
        r_ref, s_ref = model.query(xk, y)
        np.testing.assert_allclose(r, r_ref, rtol=0, atol=1e-15)
        np.testing.assert_allclose(s, s_ref, rtol=0, atol=1e-15)
    assert n_off == model.out_of_range == 1  # x = 1367.4 m > x_max; -1002.6 m is on it
