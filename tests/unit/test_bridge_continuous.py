"""The 5-span bridge model against pycba, an exact frequency solver, and its own statics.

References: pycba (an independent continuous-beam code, PyPI) for static deflections,
reactions and influence lines; the Wittrick-Williams algorithm on exact Euler-Bernoulli
dynamic stiffness (coded below) for bending frequencies; the closed form of a shaft fixed in
twist at every support for torsion.
"""

from __future__ import annotations

import math

import numpy as np
import pycba
import pytest

from fmus.bridge.model import BridgeModel
from fmus.bridge.params import BridgeParams

SPANS = (55.0, 70.0, 90.0, 80.0, 55.0)
P = BridgeParams()
EIY, EIZ = P.E * P.Iy, P.E * P.Iz
R_PINNED = [-1, 0] * (len(SPANS) + 1)  # vertical held, rotation free at every support
# pycba integrates deflections numerically along each member, O(1/npts^2): 3e-8 at 10001
NPTS = 10001


@pytest.fixture(scope="module")
def euler() -> BridgeModel:
    """Euler-Bernoulli version (no rotary inertia), as the references assume."""
    return BridgeModel.from_params(rotary_inertia=False, element_size=1.0, f_cut=40.0)


# ----------------------------------------------------------------------------- statics
@pytest.mark.parametrize("x_load", [20.0, 97.0, 170.0, 256.0, 330.0])
def test_static_deflection_and_reactions_against_pycba(euler, x_load):
    force = 1.0e5
    node = euler.node_x[np.argmin(np.abs(euler.node_x - x_load))]  # a load at a node
    span = int(np.searchsorted(np.cumsum(SPANS), node))
    a = node - (P.support_x[span])
    ba = pycba.BeamAnalysis(list(SPANS), EIY, R_PINNED, [[span + 1, 2, force, a]])
    ba.analyze(npts=NPTS)
    res = ba.beam_results.results
    r = euler.static_response(node, 0.0, force, x_eval=res.x)
    scale = np.abs(res.D).max()
    np.testing.assert_allclose(r.w, res.D, rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(r.Rz, ba.beam_results.R, rtol=0, atol=1e-8 * force)
    assert r.Rz.sum() == pytest.approx(force, rel=1e-9)  # K_c u cancels ~1e5-fold


def test_reaction_influence_lines_against_pycba(euler):
    il = pycba.InfluenceLines(list(SPANS), EIY, R_PINNED)
    il.create_ils(step=2.5)
    for s, xs in enumerate(P.support_x):
        x, eta = il.get_il(float(xs), "R")
        ours = np.array([euler.static_response(xi, 0.0, 1.0).Rz[s] for xi in x])
        np.testing.assert_allclose(ours, eta, rtol=0, atol=1e-8)


def test_midspan_deflection_influence_lines_against_pycba(euler):
    xs = np.arange(2.5, sum(SPANS), 12.5)
    ours = np.array([euler.static_response(x, 0.0, 1.0).w_mid for x in xs])
    for i, x in enumerate(xs):
        span = int(np.searchsorted(np.cumsum(SPANS), x))
        a = x - P.support_x[span]
        ba = pycba.BeamAnalysis(list(SPANS), EIY, R_PINNED, [[span + 1, 2, 1.0, a]])
        ba.analyze(npts=NPTS)
        res = ba.beam_results.results
        ux, first = np.unique(res.x, return_index=True)
        ref = np.interp(P.support_x[:-1] + np.array(SPANS) / 2, ux, res.D[first])
        np.testing.assert_allclose(ours[i], ref, rtol=0, atol=1e-6 * np.abs(ours).max())


# ----------------------------------------------------------------------------- frequencies
def _jcount(lam: float) -> int:
    """Clamped-clamped Euler beam frequencies below lam (Wittrick & Williams 1971)."""
    i = math.floor(lam / math.pi)
    return i - (1 - (-1) ** i * np.sign(1 - math.cosh(lam) * math.cos(lam))) // 2


def _count_below(omega: float, spans, EI: float, mu: float) -> int:
    """Number of natural frequencies below omega of a continuous beam on rigid supports."""
    n = len(spans) + 1
    K = np.zeros((n, n))
    j0 = 0
    for e, length in enumerate(spans):
        lam = length * (omega**2 * mu / EI) ** 0.25
        s, c, S, C = math.sin(lam), math.cos(lam), math.sinh(lam), math.cosh(lam)
        d = 1 - c * C
        near = EI / length * lam * (s * C - c * S) / d  # -> 4 EI/L as lam -> 0
        far = EI / length * lam * (S - s) / d  # -> 2 EI/L
        K[e : e + 2, e : e + 2] += [[near, far], [far, near]]
        j0 += _jcount(lam)
    return j0 + int(np.sum(np.linalg.eigvalsh(K) < 0))


def exact_frequencies(spans, EI: float, mu: float, n: int) -> np.ndarray:
    """First n bending frequencies (Hz) by bisection on the Wittrick-Williams count."""
    out = []
    for r in range(1, n + 1):
        lo, hi = 0.0, 1.0
        while _count_below(hi, spans, EI, mu) < r:
            hi *= 2
        while hi - lo > 1e-12 * hi:
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if _count_below(mid, spans, EI, mu) < r else (lo, mid)
        out.append((lo + hi) / 2 / (2 * np.pi))
    return np.array(out)


def test_wittrick_williams_reference_on_one_span():
    f = exact_frequencies((25.0,), 2.87e9 * 2.9, 2303.0, 3)
    ss = (np.arange(1, 4) * np.pi / 25.0) ** 2 * np.sqrt(2.87e9 * 2.9 / 2303.0) / (2 * np.pi)
    np.testing.assert_allclose(f, ss, rtol=1e-10)


def test_vertical_and_lateral_frequencies_exact(euler):
    kinds = np.array(euler.modes.kind)
    for kind, EI in (("vertical", EIY), ("lateral", EIZ)):
        ours = euler.modes.freq_hz[kinds == kind][:8]
        np.testing.assert_allclose(ours, exact_frequencies(SPANS, EI, P.m, 8), rtol=1e-4)


def test_vertical_frequencies_against_pycba_modal(euler):
    ba = pycba.BeamAnalysis(list(SPANS), EIY, R_PINNED)
    ref = ba.modal(P.m, n_modes=6, nseg=40).f
    ours = euler.modes.freq_hz[np.array(euler.modes.kind) == "vertical"][:6]
    np.testing.assert_allclose(ours, ref, rtol=1e-4)


def test_torsional_frequencies_decouple_by_span(euler):
    """Twist is held at every support, so each span is a shaft fixed at both ends."""
    c = np.sqrt(P.G * P.J / P.Im)
    exact = np.sort([n * c / (2 * length) for length in SPANS for n in (1, 2, 3)])[:6]
    ours = euler.modes.freq_hz[np.array(euler.modes.kind) == "torsional"][:6]
    np.testing.assert_allclose(ours, exact, rtol=1e-3)  # linear elements, h = 1 m: O(1e-4)


def test_default_model_first_frequencies():
    """The shipped 5-span model (rotary inertia on, 2 m elements): values quoted in the docs."""
    m = BridgeModel.from_params()
    assert m.first_vertical_frequency() == pytest.approx(1.139, abs=2e-3)
    assert m.modes.first("lateral") == pytest.approx(2.151, abs=2e-3)
    assert m.modes.first("torsional") == pytest.approx(6.560, abs=2e-3)


# ----------------------------------------------------------------------------- crawling load
def crawl(model: BridgeModel, speed: float = 1.0, dt: float = 0.05):
    """A 3-axle group with eccentric and lateral loads crawls over; worst error over the deck."""
    offsets = np.array([0.0, -4.0, -8.0, 0.0, -4.0, -8.0])
    y = np.array([-2.8, -2.8, -2.8, -0.9, -0.9, -0.9])
    Fz = np.array([3e4, 1.1e5, 1.1e5, 3e4, 1.1e5, 1.1e5])
    Fy = np.array([2e3, -1e3, 1e3, 2e3, -1e3, 1e3])
    xe = np.linspace(0, sum(SPANS), 141)
    ye = np.full_like(xe, -2.5)
    model.reset()
    worst = {"w": 0.0, "v": 0.0, "mid": 0.0, "Rz": 0.0}
    peak = {"w": 0.0, "v": 0.0, "mid": 0.0, "Rz": 0.0}
    n = int((sum(SPANS) + 8.0) / speed / dt)
    for i in range(1, n + 1):
        x = speed * dt * i + offsets
        r = model.step(x, y, Fz, Fy, dt)
        if i % 10:
            continue
        d = model.evaluate(xe, ye)
        s = model.static_response(x, y, Fz, Fy, x_eval=xe, y_eval=ye)
        for key, dyn, sta in (("w", d.w, s.w), ("v", d.v, s.v), ("mid", r.w_mid, r.w_mid_static),
                              ("Rz", r.Rz, s.Rz)):  # fmt: skip
            worst[key] = max(worst[key], np.abs(dyn - sta).max())
            peak[key] = max(peak[key], np.abs(sta).max())
    return {k: worst[k] / peak[k] for k in worst}


def test_crawling_load_reproduces_the_static_solution():
    err = crawl(BridgeModel.from_params())
    assert max(err.values()) < 5e-3, err


def test_crawl_check_fails_without_the_static_correction():
    """Five modes without the correction miss the static shape: the check above can fail."""
    err = crawl(BridgeModel.from_params(n_modes_max=5, static_correction=False))
    assert max(err.values()) > 5e-3, err
