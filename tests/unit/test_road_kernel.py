"""The compiled road query (road_kernel.c) against RoadModel.query, its numpy definition.

Tolerance: the kernel evaluates the same blended cubic in Horner form, numpy as a sum of
powers, so the two differ by the round-off of a four-term sum: at most 8 eps times the largest
grid value of that quantity (r or dr/dx, eps = 2.2e-16). Points cover every line, between
lines, beyond the outermost ones, grid nodes, both road ends and off them, both lateral modes,
roads with and without centre lines, and a measured profile blended in.
"""

from __future__ import annotations

import copy
import ctypes
import math
import pickle

import numpy as np
import pytest

from fmus.common import kernel as compiled
from fmus.road.measured import read_profile_csv
from fmus.road.model import RoadConfig, RoadModel

EPS = np.finfo(float).eps
SMALL = {"x_min": -60.0, "x_max": 420.0}  # a short road keeps the profiles quick to make


def _points(model: RoadModel, n: int = 4000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Random points over [x_min - 30, x_max + 30] m and |y| <= 5 m, plus the special ones:
    every line's y, midway between lines, grid nodes, both ends exactly and just off them."""
    rng = np.random.default_rng(seed)
    c = model.config
    x = rng.uniform(c.x_min - 30.0, c.x_max + 30.0, n)
    y = rng.uniform(-5.0, 5.0, n)
    ys = np.sort(model.track_y)
    special_y = np.concatenate([ys, 0.5 * (ys[1:] + ys[:-1]), [ys[0] - 2.0, ys[-1] + 2.0]])
    xg = model.x_grid
    special_x = np.concatenate([xg[[0, 1, 2, -3, -2, -1]], xg[[0, -1]] + [-1e-9, 1e-9],
                                np.linspace(c.x_min, c.x_max, 41)])  # fmt: skip
    gx, gy = np.meshgrid(special_x, special_y)
    return np.concatenate([x, gx.ravel()]), np.concatenate([y, gy.ravel()])


def _assert_kernel_equals_numpy(model: RoadModel, x: np.ndarray, y: np.ndarray) -> None:
    kernel = model.kernel
    assert kernel is not None, model.kernel_reason
    before = model.out_of_range
    r_ref, s_ref = model.query(x, y)
    off = model.out_of_range - before
    r, s, n_off = kernel.query(x, y)
    assert n_off == off > 0  # points off the road were asked for and counted alike
    np.testing.assert_allclose(r, r_ref, rtol=0, atol=8 * EPS * np.abs(model.r).max())
    np.testing.assert_allclose(s, s_ref, rtol=0, atol=8 * EPS * np.abs(model.s).max())
    outside = (x < model.x_grid[0]) | (x > model.x_grid[-1])
    assert np.all(s[outside] == 0.0) and np.any(s[~outside] != 0.0)


@pytest.mark.parametrize("lateral", ["interpolate", "nearest"])
@pytest.mark.parametrize("centre_lines", [True, False])
def test_kernel_equals_numpy_on_both_lanes_off_the_ends_and_in_every_lateral_mode(
    lateral, centre_lines
):
    model = RoadModel(RoadConfig(phi_n0=256e-6, seed=5, lateral=lateral,
                                 centre_lines=centre_lines, **SMALL))  # fmt: skip
    _assert_kernel_equals_numpy(model, *_points(model))


def test_kernel_equals_numpy_on_a_blended_measured_profile(tmp_path):
    xs = np.linspace(100.0, 200.0, 401)
    rows = "".join(f"{a:.17g},{0.004 * math.sin(a / 3.0):.17g},{-0.002 * math.cos(a):.17g}\n"
                   for a in xs)  # fmt: skip
    csv = tmp_path / "deck.csv"
    csv.write_text("x,lane1_right,lane2_left\n" + rows)
    names = ("lane1_right", "lane1_left", "lane2_right", "lane2_left")
    cfg = RoadConfig(phi_n0=80e-6, seed=2, measured=read_profile_csv(csv, names),
                     blend_length=5.0, **SMALL)  # fmt: skip
    model = RoadModel(cfg)
    x, y = _points(model)
    ramp = np.linspace(95.0, 110.0, 301)  # through the blend ramp and into the measured part
    x = np.concatenate([x, ramp, ramp])
    y = np.concatenate([y, np.full(ramp.size, -3.075), np.full(ramp.size, 2.2)])
    _assert_kernel_equals_numpy(model, x, y)
    # past the ramps the kernel returns the measured sine averaged over the 0.345 m patch,
    # within the error of the CSV's linear interpolation, h^2/8 max|r''| (h = 0.25 m)
    inside = np.linspace(120.0, 180.0, 50)
    r, _, _ = model.kernel.query(inside, np.full(inside.size, -3.075))
    half = 0.345 / 6.0  # patch half-length over the wavelength factor 3 m
    exact = 0.004 * np.sin(inside / 3.0) * math.sin(half) / half
    np.testing.assert_allclose(r, exact, rtol=0, atol=0.25**2 / 8 * 0.004 / 9)


def test_kernel_matches_the_direct_cosine_sum():
    # independent of the grid and of both implementations: the patch-averaged components
    model = RoadModel(RoadConfig(phi_n0=80e-6, seed=3, **SMALL))
    x = np.random.default_rng(1).uniform(-50.0, 400.0, 300)
    exact = model.components.patch_averaged(0.345).evaluate(x)
    for i, y in enumerate(model.track_y):
        r, _, _ = model.kernel.query(x, np.full_like(x, y))
        assert np.max(np.abs(r - exact[i])) < 1e-4 * math.sqrt(model.psd.variance())


def test_bound_points_write_in_place_count_off_road_and_name_bad_points():
    model = RoadModel(RoadConfig(phi_n0=80e-6, seed=4, **SMALL))
    reference = RoadModel(RoadConfig(phi_n0=80e-6, seed=4, **SMALL), compiled=False)
    x0 = np.array([-100.0, 0.0, 12.3, 419.99, 500.0])
    x = x0.copy()
    y = np.array([-3.075, -1.875, 0.3, 3.075, 9.0])
    r, s = np.zeros(5), np.zeros(5)
    evaluate = model.bind_points(x, y, r, s)
    fallback = reference.bind_points(x, y, r_ref := np.zeros(5), s_ref := np.zeros(5))
    assert reference.kernel is None and reference.kernel_reason == "compiled=False"
    for shift in (0.0, 0.5, 7.25):
        x[:] = x0 + shift  # the bound arrays are read at each call
        evaluate()
        fallback()
        np.testing.assert_allclose(r, r_ref, rtol=0, atol=8 * EPS * np.abs(model.r).max())
        np.testing.assert_allclose(s, s_ref, rtol=0, atol=8 * EPS * np.abs(model.s).max())
    # 2 + 3 + 3 points off the road: once shifted, 419.99 m is off it too
    assert model.out_of_range == reference.out_of_range == 8
    x[3] = np.nan
    for m, f in ((model, evaluate), (reference, fallback)):
        with pytest.raises(ValueError, match=r"point\[4\] has x = nan"):
            f()
        assert m.out_of_range == 8  # a refused query counts nothing
    with pytest.raises(ValueError, match="C-contiguous floats of one shape"):
        model.bind_points(x[::2], y[::2], r[::2], s[::2])


def test_the_query_function_of_the_library_is_callable_by_address():
    # what a kernel stepping many vehicles does: road_query through a pointer, on a profile
    model = RoadModel(RoadConfig(phi_n0=80e-6, seed=6, **SMALL))
    k = model.kernel
    pointer = ctypes.c_void_p
    proto = ctypes.CFUNCTYPE(ctypes.c_int64, pointer, ctypes.c_int64, *[pointer] * 4)
    road_query = proto(k.query_address)
    x, y = _points(model, n=200)
    r, s = np.empty_like(x), np.empty_like(x)
    off = road_query(k.profile_address, x.size, x.ctypes.data, y.ctypes.data,
                     r.ctypes.data, s.ctypes.data)  # fmt: skip
    r_ref, s_ref, off_ref = k.query(x, y)
    assert off == off_ref > 0
    np.testing.assert_array_equal(r, r_ref)
    np.testing.assert_array_equal(s, s_ref)


def test_copies_rebuild_their_kernel():
    model = RoadModel(RoadConfig(phi_n0=80e-6, seed=7, **SMALL))
    assert model.kernel is not None
    x, y = _points(model, n=100)
    for other in (copy.deepcopy(model), pickle.loads(pickle.dumps(model))):
        assert other.kernel is not None and other.kernel is not model.kernel
        np.testing.assert_array_equal(other.kernel.query(x, y)[0], model.kernel.query(x, y)[0])


def test_without_a_kernel_the_numpy_query_runs_and_says_why(monkeypatch):
    monkeypatch.setattr(compiled, "_LOADED", {})
    monkeypatch.setenv("VBI_KERNELS", "0")
    model = RoadModel(RoadConfig(phi_n0=80e-6, seed=8, **SMALL))
    assert model.kernel is None and "VBI_KERNELS=0" in model.kernel_reason
    x, y = np.array([1.0, 2.0]), np.array([-3.075, 0.0])
    r, s = np.zeros(2), np.zeros(2)
    model.bind_points(x, y, r, s)()
    r_ref, s_ref = model.query(x, y)
    np.testing.assert_array_equal(r, r_ref)
    np.testing.assert_array_equal(s, s_ref)
