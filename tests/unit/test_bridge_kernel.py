"""The bridge step in reduced coordinates, its compiled kernel, and a full-DOF reference.

References: (1) a stepper written here on the full FE DOF vector — the static correction as a
banded solve of the whole stiffness each step, u = Phi q + K^-1 F - Phi Omega^-2 Phi^T F, read
with the FE shape functions — against which the reduced numpy step (fmus/bridge/model.py)
must agree to round-off; (2) that numpy step, against which the C kernel must agree to
round-off, on both of its ways of reading the static field (pairs of points and loads for a
few, one banded sweep for many).
"""

from __future__ import annotations

import numpy as np
import pytest

from fmus.bridge.fe import BandedStiffness, point_operator
from fmus.bridge.modal_step import first_order_hold_propagator, propagate
from fmus.bridge.model import BridgeModel

FIELDS = ("w", "dwdt", "dwdx", "v", "w_mid", "v_mid", "a_mid", "w_mid_static", "Rz")


class FullDofReference:
    """The modal step (``modal_step``), the static correction on every DOF of the mesh."""

    def __init__(self, model: BridgeModel) -> None:
        self.m = model
        mesh = model.mesh
        self.phi = model.modes.shapes
        self.omega2 = model.modes.omega**2
        self.c = 2 * model.modes.zeta * model.modes.omega
        self.stiffness = BandedStiffness(mesh.K, mesh.free)
        self.mid = point_operator(model.node_x, model.span_mid_x, np.zeros(model.n_spans))
        self.z_dofs = 6 * mesh.support_nodes[model.ops.support_z] + 2
        n = len(self.omega2)
        self.q, self.qd, self.qdd, self.f = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        self.u_res = np.zeros(model.n_dof)
        self.correction = model.params.static_correction

    def _loads(self, x, y, fz, fy):
        op = point_operator(self.m.node_x, x, y)
        return op, op.loads(fz, fy, self.m.n_dof)

    def reset(self, x, y, fz, fy):
        _, F = self._loads(x, y, fz, fy)
        f = self.phi.T @ F
        self.qdd, self.f = f.copy(), f.copy()
        self.u_res = self._residual(F, f)

    def _residual(self, F, f):
        if not self.correction:
            return np.zeros(self.m.n_dof)
        return self.stiffness.solve(F) - self.phi @ (f / self.omega2)

    def step(self, x, y, fz, fy, dt):
        op, F = self._loads(x, y, fz, fy)
        f = self.phi.T @ F
        table = first_order_hold_propagator(self.omega2, self.c, dt)
        self.q, self.qd, qdd = propagate(table, self.q, self.qd, self.f, f, self.omega2, self.c)
        self.f, self.qdd = f, qdd
        u_static = self.stiffness.solve(F)
        u_res = self._residual(F, f)
        u = self.phi @ self.q + u_res
        ud = self.phi @ self.qd + (u_res - self.u_res) / dt
        self.u_res = u_res
        K_z, M_z = self.m.mesh.K[self.z_dofs], self.m.mesh.M[self.z_dofs]
        Rz = np.zeros(self.m.n_supports)
        Rz[self.m.ops.support_z] = K_z @ u + (M_z @ self.phi) @ qdd - F[self.z_dofs]
        return {
            "w": op.read(u, "w"), "dwdt": op.read(ud, "w"), "dwdx": op.read(u, "dwdx"),
            "v": op.read(u, "v"), "w_mid": self.mid.read(u, "w"), "v_mid": self.mid.read(u, "v"),
            "a_mid": self.mid.read(self.phi, "w") @ qdd,
            "w_mid_static": self.mid.read(u_static, "w"), "Rz": Rz,
        }  # fmt: skip


def moving_loads(n: int, length: float, seed: int):
    """n loads at 10-35 m/s from ahead of and on the deck, eccentric, with lateral forces."""
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(-20.0, 0.6 * length, n)
    v = rng.uniform(10.0, 35.0, n)
    y = rng.uniform(-3.0, 3.0, n)
    fz = rng.uniform(2e4, 1e5, n)
    fy = rng.uniform(-3e3, 3e3, n)
    return x0, v, y, fz, fy


def worst_difference(a: BridgeModel | FullDofReference, b: BridgeModel, n: int, steps: int):
    """Max relative difference per output over a run of ``steps`` steps of 1, 2.5 and 0.5 ms
    in turn (each new step length makes the modal step anew)."""
    length = b.length
    x0, v, y, fz, fy = moving_loads(n, length, seed=n)
    a.reset(x0, y, fz, fy)
    b.reset(x0, y, fz, fy)
    worst = dict.fromkeys(FIELDS, 0.0)
    t = 0.0
    for k in range(steps):
        dt = (1e-3, 2.5e-3, 0.5e-3)[k % 3]
        t += dt
        x = x0 + v * t
        load = fz * (1 + 0.1 * np.sin(0.05 * k))
        ra = a.step(x, y, load, fy, dt)
        rb = b.step(x, y, load, fy, dt)
        for f in FIELDS:
            got, ref = getattr(rb, f), ra[f] if isinstance(ra, dict) else getattr(ra, f)
            scale = max(float(np.abs(ref).max()), 1e-30)
            worst[f] = max(worst[f], float(np.abs(got - ref).max()) / scale)
    return worst


CASES = {
    "five spans": {},
    "five spans, no correction": {"static_correction": False},
    "25 m beam": {"spans": (25.0,), "f_cut": 200.0, "element_size": 0.5, "rotary_inertia": False},
}


@pytest.mark.parametrize("case", list(CASES))
def test_reduced_step_equals_the_full_dof_solve(case):
    reduced = BridgeModel.from_params(compiled=False, **CASES[case])
    reference = FullDofReference(BridgeModel.from_params(compiled=False, **CASES[case]))
    worst = worst_difference(reference, reduced, n=6, steps=200)
    assert max(worst.values()) < 1e-9, worst


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("n_loads", [3, 60])  # pairs of points and loads; a banded sweep
def test_kernel_equals_the_numpy_step(case, n_loads):
    numpy_model = BridgeModel.from_params(compiled=False, **CASES[case])
    compiled = BridgeModel.from_params(**CASES[case])
    assert compiled.kernel is not None, compiled.kernel_reason
    worst = worst_difference(numpy_model, compiled, n=n_loads, steps=100)
    assert max(worst.values()) < 1e-9, worst


def test_without_the_correction_the_deck_reads_the_modal_sum_and_statics_stay_exact():
    m = BridgeModel.from_params(spans=(30.0,), f_cut=20.0, static_correction=False)
    m.reset([10.0], 0.0, 5e4)
    for _ in range(5):
        r = m.step([10.0], 0.0, 5e4, 0.0, 1e-3)
    exact = m.static_response([10.0], 0.0, 5e4)
    np.testing.assert_allclose(r.w_mid_static, exact.w_mid, rtol=1e-12)
    phi_mid = m.ops.mid_phi_w
    np.testing.assert_allclose(r.w_mid, phi_mid @ m.q, rtol=1e-12)


def test_the_kernel_can_be_switched_off_and_says_why(monkeypatch):
    from fmus.common import kernel

    monkeypatch.setenv("VBI_KERNELS", "0")
    monkeypatch.setattr(kernel, "_LOADED", {})
    m = BridgeModel.from_params(spans=(20.0,), f_cut=20.0)
    assert m.kernel is None and "VBI_KERNELS=0" in m.kernel_reason


@pytest.mark.parametrize("compiled", [False, True])
def test_a_non_finite_load_is_named_and_changes_nothing(compiled):
    m = BridgeModel.from_params(spans=(20.0,), f_cut=20.0, compiled=compiled)
    m.step([5.0, 8.0], 0.0, [1e4, 1e4], 0.0, 1e-3)
    before = m.get_state()
    with pytest.raises(ValueError, match=r"slot\[2\].Fz = nan is not finite"):
        m.step([5.0, 8.0], 0.0, [1e4, np.nan], 0.0, 1e-3)
    after = m.get_state()
    for key, value in before.items():
        np.testing.assert_array_equal(after[key], value)


@pytest.mark.parametrize("n_loads", [3, 60])
def test_what_the_kernel_keeps_between_calls_follows_a_rollback(n_loads):
    """The kernel keeps each load buffer's gather on the nodes and its static field (stamped
    with the buffer's content): after get/set state, a read without a step, and steps on,
    it reads what the numpy model reads."""
    case = CASES["five spans"]
    models = [BridgeModel.from_params(compiled=False, **case), BridgeModel.from_params(**case)]
    x0, v, y, fz, fy = moving_loads(n_loads, models[0].length, seed=7)
    saved = []
    for m in models:
        m.reset(x0, y, fz, fy)
        for k in range(5):
            m.advance(x0 + v * (k + 1) * 1e-3, y, fz, fy, 1e-3)
        saved.append(m.get_state())
        for k in range(5, 9):
            m.advance(x0 + v * (k + 1) * 1e-3, y, fz * 1.2, fy, 1e-3)
    reads = []
    for m, state in zip(models, saved, strict=True):
        m.set_state(state)
        first = m.read(x0 + 0.3, y)  # no step since the rollback
        m.advance(x0 + v * 6e-3, y, fz, fy, 1e-3)
        reads.append((*first, *m.read(x0 + v * 6e-3, y)))
    for got, ref in zip(reads[1], reads[0], strict=True):
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def test_the_bound_calls_step_and_read_as_the_model_does():
    """``BridgeModel.bind`` (the FMU's calls on its own arrays) gives what advance_loads and
    read_into give, compiled or not, as the loads come onto the deck."""
    case = CASES["five spans"]
    results = []
    for compiled in (False, True):
        m = BridgeModel.from_params(compiled=compiled, **case)
        loads, reads = np.zeros((4, 5)), tuple(np.zeros(5) for _ in range(4))
        advance, read = m.bind(loads, (loads[0], loads[1], *reads))
        loads[1], loads[2], loads[3] = 0.9, 6e4, 300.0
        out = []
        for k in range(40):
            loads[0] = np.linspace(-3.0, 2.0, 5) + 0.2 * k
            advance((1e-3, 2e-3, 5e-4)[k % 3])  # a new step length: the modal step anew
            read()
            out.append(np.concatenate([*reads, m.w_mid, m.Rz]))
        results.append(np.array(out))
    scale = np.abs(results[0]).max(axis=0) + 1e-30
    assert (np.abs(results[1] - results[0]) / scale).max() < 1e-9
