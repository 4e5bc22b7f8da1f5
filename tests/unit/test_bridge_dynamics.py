"""Bridge time stepping: state rollback, starts, damping, rates and reactions.

References: a single-mode oscillator solved in closed form, finite differences of the model's
own displacement history, and the static solution.
"""

from __future__ import annotations

import numpy as np
import pytest

from fmus.bridge.model import BridgeModel
from fmus.bridge.params import BridgeParams

SPAN = BridgeParams(spans=(30.0,), E=3e10, G=1.2e10, A=5.0, Iy=3.0, Iz=20.0, J=6.0, m=15000.0,
                    Im=9e4, element_size=1.0, f_cut=60.0)  # fmt: skip


@pytest.fixture(scope="module")
def span() -> BridgeModel:
    return BridgeModel.from_params(SPAN)


def drive(model: BridgeModel, n: int, dt: float = 0.002, x0: float = 0.0, v: float = 25.0):
    out = []
    for i in range(1, n + 1):
        x = x0 + v * dt * i + np.array([0.0, -4.0])
        r = model.step(x, [1.0, -1.0], [8e4, 1.2e5], [500.0, -300.0], dt)
        out.append(np.concatenate([r.w, r.dwdt, r.v, r.w_mid, r.a_mid, r.Rz]))
    return np.array(out)


def test_get_and_set_state_replays_exactly(span):
    span.reset()
    drive(span, 100)
    saved = span.get_state()
    first = drive(span, 50, x0=2.5)
    span.set_state(saved)
    again = drive(span, 50, x0=2.5)
    np.testing.assert_array_equal(first, again)
    assert span.time == pytest.approx(150 * 0.002)


def test_state_is_a_copy(span):
    span.reset()
    drive(span, 10)
    saved = span.get_state()
    q = saved["q"].copy()
    drive(span, 10, x0=2.5)
    np.testing.assert_array_equal(saved["q"], q)


def test_static_start_has_no_transient(span):
    x, y, Fz = [12.0, 20.0], [1.0, -1.0], [1e5, 5e4]
    span.reset(x, y, Fz, 0.0, static=True)
    stat = span.static_response(x, y, Fz, 0.0)
    for _ in range(200):
        r = span.step(x, y, Fz, [0.0, 0.0], 0.01)
    np.testing.assert_allclose(r.w, stat.w, rtol=1e-9)
    np.testing.assert_allclose(r.Rz, stat.Rz, rtol=1e-9)
    assert np.abs(r.dwdt).max() < 1e-12


def test_first_mode_free_decay_matches_the_damped_oscillator():
    """A sudden midspan load excites mode 1; its response is q(t) of a damped oscillator."""
    m = BridgeModel.from_params(SPAN, n_modes_max=1, zeta=0.05, static_correction=False)
    w1 = 2 * np.pi * m.modes.freq_hz[0]
    zeta = 0.05
    Fz = 1e5
    m.reset()
    dt = 2 * np.pi / w1 / 2000
    t = dt * np.arange(1, 4001)
    w = np.array([m.step(15.0, 0.0, Fz, 0.0, dt).w_mid[0] for _ in t])
    wd = w1 * np.sqrt(1 - zeta**2)
    phi = m.mode_shapes_at(15.0)[0][0, 0]
    static = -Fz * phi**2 / w1**2  # the mode's static deflection: phi q, q = f / w^2
    decay = np.exp(-zeta * w1 * t)
    exact = static * (1 - decay * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t)))
    # the step's force ramps the sudden load in over the first step: a dt/2 lag, ~1.6e-3 here
    np.testing.assert_allclose(w, exact, rtol=0, atol=2e-3 * abs(static))


def test_dwdt_is_the_time_derivative_at_fixed_x(span):
    span.reset()
    dt = 0.001
    xs = np.array([7.0, 15.0, 22.0])
    hist = []
    for i in range(1, 801):
        span.step(25.0 * dt * i, 0.5, 1e5, 0.0, dt)
        r = span.evaluate(xs, 0.5)
        hist.append((r.w, r.dwdt))
    w = np.array([h[0] for h in hist])
    dwdt = np.array([h[1] for h in hist])
    fd = (w[2:] - w[:-2]) / (2 * dt)
    scale = np.abs(dwdt).max()
    np.testing.assert_allclose(dwdt[1:-1], fd, rtol=0, atol=2e-3 * scale)


def test_rayleigh_ratios_hit_the_anchors():
    m = BridgeModel.from_params(SPAN, damping="rayleigh", zeta=0.03, rayleigh_f1=5.0,
                                rayleigh_f2=40.0)  # fmt: skip
    f, z = m.modes.freq_hz, m.modes.zeta
    w1, w2 = 2 * np.pi * 5.0, 2 * np.pi * 40.0
    a0, a1 = 2 * 0.03 * w1 * w2 / (w1 + w2), 2 * 0.03 / (w1 + w2)
    np.testing.assert_allclose(z, a0 / (4 * np.pi * f) + a1 * np.pi * f, rtol=1e-12)
    between = (f > 5.0) & (f < 40.0)
    assert np.all(z[between] < 0.03)


def test_damped_steady_state_reactions_equal_the_statics():
    m = BridgeModel.from_params(SPAN, zeta=0.4)
    x, y, Fz, Fy = [10.0, 21.0], [1.5, -0.5], [1e5, 6e4], [2e3, 0.0]
    m.reset()
    for _ in range(400):
        r = m.step(x, y, Fz, Fy, 0.01)
    s = m.static_response(x, y, Fz, Fy)
    np.testing.assert_allclose(r.Rz, s.Rz, rtol=1e-6)
    assert r.Rz.sum() == pytest.approx(sum(Fz), rel=1e-9)
    np.testing.assert_allclose(r.w, s.w, rtol=1e-6)
    np.testing.assert_allclose(r.v, s.v, rtol=1e-6)
    np.testing.assert_allclose(r.w_mid_static, s.w_mid, rtol=1e-12)


def test_loads_off_the_deck_act_on_nothing(span):
    span.reset()
    r = span.step([-3.0, 30.5, 15.0], 0.0, [1e6, 1e6, 0.0], [1e4, 1e4, 0.0], 0.01)
    np.testing.assert_array_equal(r.w, 0.0)
    np.testing.assert_array_equal(r.dwdx, 0.0)
    np.testing.assert_array_equal(r.Rz, 0.0)
    np.testing.assert_array_equal(r.w_mid, 0.0)
