"""Bridge FE building blocks: element matrices by quadrature, rigid-body modes, sign conventions."""

from __future__ import annotations

import numpy as np
import pytest

from fmus.bridge.fe import assemble, element_matrices, mesh_nodes, point_operator
from fmus.bridge.params import TX, TY, TZ, BridgeParams, U, V, W

P = BridgeParams(spans=(30.0,), E=3e10, G=1.2e10, A=5.0, Iy=3.0, Iz=20.0, J=6.0, m=15000.0,
                 Im=9e4, element_size=3.0)  # fmt: skip
L_E = 2.5


def hermite(s: np.ndarray, l: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cubic Hermite shape functions on (d1, d1', d2, d2') and their x-derivatives."""
    n = np.stack([1 - 3 * s**2 + 2 * s**3, l * (s - 2 * s**2 + s**3), 3 * s**2 - 2 * s**3,
                  l * (s**3 - s**2)])  # fmt: skip
    d = np.stack([(-6 * s + 6 * s**2) / l, 1 - 4 * s + 3 * s**2, (6 * s - 6 * s**2) / l,
                  3 * s**2 - 2 * s])  # fmt: skip
    dd = np.stack([(-6 + 12 * s) / l**2, (-4 + 6 * s) / l, (6 - 12 * s) / l**2, (-2 + 6 * s) / l])
    return n, d, dd


def quadrature(l: float):
    g, wg = np.polynomial.legendre.leggauss(8)
    s = (g + 1) / 2
    return s, wg * l / 2


def test_element_matrices_match_quadrature_of_shape_functions():
    k, m = element_matrices(P, L_E)
    s, wq = quadrature(L_E)
    n, d, dd = hermite(s, L_E)
    kb = lambda EI: EI * (dd * wq) @ dd.T  # noqa: E731
    mb = lambda mu: mu * (n * wq) @ n.T  # noqa: E731
    mr = lambda rI: rI * (d * wq) @ d.T  # noqa: E731
    lin = np.stack([1 - s, s])
    dlin = np.stack([-np.ones_like(s), np.ones_like(s)]) / L_E
    sv = np.array([1, -1, 1, -1])  # dw/dx = -theta_y
    vert = [W, TY, 6 + W, 6 + TY]
    lat = [V, TZ, 6 + V, 6 + TZ]
    np.testing.assert_allclose(k[np.ix_(vert, vert)], np.outer(sv, sv) * kb(P.E * P.Iy), rtol=1e-12)
    np.testing.assert_allclose(k[np.ix_(lat, lat)], kb(P.E * P.Iz), rtol=1e-12)
    rho_iy, rho_iz = P.m * P.Iy / P.A, P.m * P.Iz / P.A
    np.testing.assert_allclose(
        m[np.ix_(vert, vert)], np.outer(sv, sv) * (mb(P.m) + mr(rho_iy)), rtol=1e-12
    )
    np.testing.assert_allclose(m[np.ix_(lat, lat)], mb(P.m) + mr(rho_iz), rtol=1e-12)
    ax, tor = [U, 6 + U], [TX, 6 + TX]
    np.testing.assert_allclose(k[np.ix_(ax, ax)], P.E * P.A * (dlin * wq) @ dlin.T, rtol=1e-12)
    np.testing.assert_allclose(k[np.ix_(tor, tor)], P.G * P.J * (dlin * wq) @ dlin.T, rtol=1e-12)
    np.testing.assert_allclose(m[np.ix_(ax, ax)], P.m * (lin * wq) @ lin.T, rtol=1e-12)
    np.testing.assert_allclose(m[np.ix_(tor, tor)], P.Im * (lin * wq) @ lin.T, rtol=1e-12)
    # the four motions do not couple
    mask = np.zeros((12, 12), dtype=bool)
    for group in (vert, lat, ax, tor):
        mask[np.ix_(group, group)] = True
    assert np.all(k[~mask] == 0) and np.all(m[~mask] == 0)


def rigid(l: float, motion: str) -> np.ndarray:
    """Nodal vector of a rigid-body motion of an element from x = 0 to x = l."""
    r = np.zeros(12)
    for node, x in ((0, 0.0), (1, l)):
        o = 6 * node
        if motion in "uvw":
            r[o + "uvw".index(motion)] = 1.0
        elif motion == "rx":
            r[o + TX] = 1.0
        elif motion == "ry":  # rotation about +y: a point at x moves by w = -x
            r[o + TY], r[o + W] = 1.0, -x
        elif motion == "rz":  # rotation about +z: a point at x moves by v = +x
            r[o + TZ], r[o + V] = 1.0, x
    return r


@pytest.mark.parametrize("motion", ["u", "v", "w", "rx", "ry", "rz"])
def test_rigid_body_motions_are_stress_free(motion):
    k, m = element_matrices(P, L_E)
    r = rigid(L_E, motion)
    assert np.abs(k @ r).max() < 1e-6 * np.abs(k).max()
    if motion in "uvw":
        assert r @ m @ r == pytest.approx(P.m * L_E, rel=1e-12)
    if motion == "rx":
        assert r @ m @ r == pytest.approx(P.Im * L_E, rel=1e-12)


def test_element_has_exactly_six_zero_modes():
    k, _ = element_matrices(P, L_E)
    ev = np.linalg.eigvalsh(k)
    assert np.sum(np.abs(ev) < 1e-9 * ev.max()) == 6


def test_mesh_has_even_elements_and_midspan_nodes():
    x, sup = mesh_nodes((55.0, 70.0, 90.0), 2.0)
    np.testing.assert_allclose(x[sup], [0, 55, 125, 215])
    for a, b in zip(sup[:-1], sup[1:], strict=True):
        assert (b - a) % 2 == 0 and np.diff(x[a : b + 1]).max() <= 2.0 + 1e-12
        assert x[(a + b) // 2] == pytest.approx((x[a] + x[b]) / 2)


def test_point_operator_reads_rigid_motions():
    mesh = assemble(P)
    n_dof = mesh.n_dof
    xs = np.array([0.0, 0.7, 13.3, 30.0, -1.0, 30.5])
    ys = np.array([0.5, -2.0, 1.5, 0.0, 1.0, 1.0])
    op = point_operator(mesh.node_x, xs, ys)
    on = np.array([1, 1, 1, 1, 0, 0], dtype=bool)
    np.testing.assert_array_equal(op.on, on)
    lift = np.zeros(n_dof)
    lift[W::6] = 1.0
    np.testing.assert_allclose(op.read(lift, "w"), on * 1.0, atol=1e-14)
    twist = np.zeros(n_dof)  # right-handed twist about +x lifts the +y side: w = y theta_x
    twist[TX::6] = 1.0
    np.testing.assert_allclose(op.read(twist, "w"), on * ys, atol=1e-14)
    pitch = np.zeros(n_dof)  # rotation about +y: w = -x, dw/dx = -1
    pitch[TY::6] = 1.0
    pitch[W::6] = -mesh.node_x
    np.testing.assert_allclose(op.read(pitch, "w"), on * -xs, atol=1e-12)
    np.testing.assert_allclose(op.read(pitch, "dwdx"), on * -1.0, atol=1e-12)
    yaw = np.zeros(n_dof)  # rotation about +z: v = +x
    yaw[TZ::6] = 1.0
    yaw[V::6] = mesh.node_x
    np.testing.assert_allclose(op.read(yaw, "v"), on * xs, atol=1e-12)


def test_dwdx_is_the_derivative_of_w():
    mesh = assemble(P)
    rng = np.random.default_rng(3)
    u = rng.normal(size=mesh.n_dof)
    x = rng.uniform(0.5, 29.5, 50)
    y = rng.uniform(-3, 3, 50)
    h = 1e-6
    # away from nodes theta_x is smooth: compare inside elements only
    fd = (point_operator(mesh.node_x, x + h, y).read(u, "w")
          - point_operator(mesh.node_x, x - h, y).read(u, "w")) / (2 * h)  # fmt: skip
    np.testing.assert_allclose(point_operator(mesh.node_x, x, y).read(u, "dwdx"), fd, rtol=1e-6)


def test_loads_are_the_transpose_of_reading():
    """Virtual work: F . u equals the forces times the displacements read at the points."""
    mesh = assemble(P)
    rng = np.random.default_rng(4)
    u = rng.normal(size=mesh.n_dof)
    x, y = rng.uniform(-2, 32, 20), rng.uniform(-3, 3, 20)
    Fz, Fy = rng.normal(size=20), rng.normal(size=20)
    op = point_operator(mesh.node_x, x, y)
    F = op.loads(Fz, Fy, mesh.n_dof)
    assert F @ u == pytest.approx(np.sum(-Fz * op.read(u, "w") + Fy * op.read(u, "v")), rel=1e-12)
