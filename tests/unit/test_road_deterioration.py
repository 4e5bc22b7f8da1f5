"""Eq. 24 (and the HDM bracket), CESAL_t, and the shipped calibrated parameter sets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.road import calibrate_deterioration as cal
from fmus.road.deterioration import Deterioration, cesal, iri_from_phi, phi_from_iri
from fmus.road.psd import PAPER_CLASSES
from orchestrator.ssp import read_ssv
from orchestrator.studies.catalogue import PARAMS_DIR

SSV = PARAMS_DIR / "road_deterioration.ssv"
SSV_HDM = PARAMS_DIR / "road_deterioration_hdm.ssv"
# Table 2 of the paper, written out here as the test's own reference.
TABLE2 = [1] * 8 + [2, 2, 3, 3, 4, 5, 5]


def _model(path):
    p = read_ssv(path)
    form = {1: "paper", 2: "hdm"}[p["deterioration_form"]]
    return Deterioration(p["iri0"], p["eta"], p["snc"], p["esal0"], form)


def test_eq24_by_hand():
    m = Deterioration(iri0=1.3, eta=0.05, snc=4.0, esal0=0.8, form="paper")
    t = 7.0
    iri = 1.04 * math.exp(0.05 * 7) * 1.3 + 263 * 5.0**-5 * 0.8 * 7
    assert float(m.iri(t)) == pytest.approx(iri, rel=1e-14)
    phi = 6.1972e-9 * math.exp(iri / 0.42808) + 2e-6
    assert float(m.phi_n0(t)) == pytest.approx(phi, rel=1e-13)
    hdm = Deterioration(iri0=1.3, eta=0.05, snc=4.0, esal0=0.8, form="hdm")
    iri_h = 1.04 * math.exp(0.05 * 7) * (1.3 + 263 * 5.0**-5 * 0.8 * 7)
    assert float(hdm.iri(t)) == pytest.approx(iri_h, rel=1e-14)


def test_cesal_is_the_sum_of_growing_annual_counts():
    for alpha in (0.0, 0.03, 0.05):
        for t in range(0, 21):
            by_hand = sum(1.7 * (1 + alpha) ** (i - 1) for i in range(1, t + 1))
            assert float(cesal(t, 1.7, alpha)) == pytest.approx(by_hand, rel=1e-12, abs=1e-15)


def test_iri_phi_map_inverts():
    iri = np.array([0.5, 2.0, 4.0, 6.0])
    np.testing.assert_allclose(iri_from_phi(phi_from_iri(iri)), iri, rtol=1e-12)
    assert np.isnan(iri_from_phi(2e-6))


@pytest.mark.parametrize("path", [SSV, SSV_HDM], ids=["paper", "hdm"])
def test_calibrated_set_reproduces_table2(path):
    m = _model(path)
    classes = [int(m.road_class(t)) for t in range(1, 16)]
    assert classes == TABLE2
    # Not on a knife edge: every year sits inside its class by a margin in IRI.
    lower, upper = cal.class_iri_intervals()
    iri = m.iri(np.arange(1, 16))
    k = np.array(TABLE2) - 1
    margin = np.minimum(iri - lower[k], upper[k] - iri).min()
    assert margin > 0.05  # m/km


@pytest.mark.parametrize("path", [SSV, SSV_HDM], ids=["paper", "hdm"])
def test_calibrated_constants_are_physically_plausible(path):
    p = read_ssv(path)
    assert cal.ETA_RANGE[0] <= p["eta"] <= cal.ETA_RANGE[1]
    assert cal.SNC_RANGE[0] <= p["snc"] <= cal.SNC_RANGE[1]
    assert 0.5 <= p["iri0"] <= 2.0 and 0 < p["esal0"] <= 5


@pytest.mark.parametrize("path", [SSV, SSV_HDM], ids=["paper", "hdm"])
def test_monotonic_in_years_and_in_alpha(path):
    m = _model(path)
    t = np.linspace(0, 30, 301)
    for alpha in (0.0, 0.01, 0.03, 0.05, 0.1):
        assert np.all(np.diff(m.iri(t, alpha)) > 0)
        assert np.all(np.diff(m.phi_n0(t, alpha)) > 0)
        assert np.all(np.diff(m.road_class(np.arange(1, 31), alpha)) >= 0)
    # Year 1 carries ESAL0 whatever alpha (growth starts in year 2): equal there, then rising.
    alphas = np.linspace(0, 0.1, 21)
    iri1 = np.array([float(m.iri(1, a)) for a in alphas])
    np.testing.assert_allclose(iri1, iri1[0], rtol=1e-14)
    for year in (1.5, 5, 10, 15, 20):
        iri = np.array([float(m.iri(year, a)) for a in alphas])
        assert np.all(np.diff(iri) > 0)


def test_the_script_recalibrates_to_the_shipped_set():
    for path, form in ((SSV, "paper"), (SSV_HDM, "hdm")):
        fit = cal.calibrate(form)
        p = read_ssv(path)
        assert fit.eta == pytest.approx(p["eta"], abs=2e-6)
        assert fit.snc == pytest.approx(p["snc"], abs=2e-6)
        assert cal.ssv_params(fit) == p


def test_road_fmu_defaults_are_the_calibrated_set():
    from fmus.road.parameters import CALIBRATED

    p = read_ssv(SSV)
    assert CALIBRATED == {k: p[k] for k in ("iri0", "eta", "snc", "esal0")}


def test_years_beyond_table2_leave_the_class_scale():
    # Reported in docs/road.md: eq. 24 with the calibrated set passes the top of class E
    # (2048e-6) from year 16 on for alpha = 0.
    m = _model(SSV)
    assert not PAPER_CLASSES.beyond_scale(float(m.phi_n0(15)))
    assert all(PAPER_CLASSES.beyond_scale(float(m.phi_n0(t))) for t in range(16, 21))


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"iri0": 0.0}, "iri0"),
        ({"eta": -0.1}, "eta"),
        ({"snc": 0.0}, "snc"),
        ({"esal0": -1.0}, "esal0"),
        ({"form": "x"}, "form"),
    ],
)
def test_bad_parameters_are_named(kwargs, name):
    base = {"iri0": 1.0, "eta": 0.1, "snc": 4.0, "esal0": 1.0}
    with pytest.raises(ValueError, match=name):
        Deterioration(**{**base, **kwargs})


def test_bad_year_and_alpha_are_named():
    m = Deterioration(1.0, 0.1, 4.0, 1.0)
    with pytest.raises(ValueError, match=r"year = -1\.0"):
        m.iri(-1.0)
    with pytest.raises(ValueError, match=r"alpha = -2"):
        m.iri(1.0, alpha=-2)
