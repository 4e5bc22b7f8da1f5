"""Bridge physics: the deck under moving point loads, stepped in modal coordinates.

This file owns the time integration of the VBI toolkit's deck (docs/bridge.md has the
derivations). ``BridgeModel`` is built from parameters (FE model: ``fe.py``, ``modes.py``) or
from imported modal data (``modal_csv.py``); each step then runs in reduced coordinates only
(``reduced.py``): the modal coordinates q stepped exactly under a modal force linear over the
step (``modal_step.py``), and the mode-acceleration static correction

    u(p) = Phi(p) q + sum_j G(p, s_j) F_j - Phi(p) Omega^-2 f,     f = sum_j Phi(s_j) F_j,

so that a crawling load reproduces the exact static solution of the full stiffness matrix,
read only where it is needed: at the span mid-points, at the supports and at the points the
vehicles ask for. No step builds a full-DOF vector or solves with the stiffness.

The numpy methods here are the definition; ``kernel.py`` runs the same arithmetic compiled
(``bridge_kernel.c``), equal to round-off, when it is available.

Axes and signs follow docs/conventions.md: x along the deck (0 at the first abutment), y to the
left, z up. A contact force Fz > 0 pushes the deck down; Fy > 0 pushes it to +y and acts at the
deck centroid (no torsion from Fy). The deck's vertical displacement at (x, y) is
w(x) + y * theta_x(x): a right-handed twist lifts the left (+y) edge.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from fmus.bridge.fe import Mesh, PointOperator, assemble, point_operator
from fmus.bridge.kernel import BridgeKernel
from fmus.bridge.modal_csv import read_modal_csv, write_modal_csv
from fmus.bridge.modal_step import first_order_hold_propagator, propagate
from fmus.bridge.modes import Modes, solve_modes
from fmus.bridge.params import COMPONENT, NDOF_NODE, BridgeParams, check_finite_inputs
from fmus.bridge.reduced import ReducedOperators, reduced_operators


@dataclass
class Response:
    """Deck response at contact points and at span mid-points.

    Per point (n,): ``w`` vertical displacement at (x, y) (m), ``dwdt`` its partial time
    derivative at fixed x (m/s), ``dwdx`` its x-derivative (1), ``v`` lateral displacement (m).
    Per span (n_spans,), on the centreline: ``w_mid``, ``v_mid`` (m), ``a_mid`` (m/s^2),
    ``w_mid_static`` (m, the same loads applied statically). Per support: ``Rz`` (N, upward on
    the deck).
    """

    w: np.ndarray
    dwdt: np.ndarray
    dwdx: np.ndarray
    v: np.ndarray
    w_mid: np.ndarray
    v_mid: np.ndarray
    a_mid: np.ndarray
    w_mid_static: np.ndarray
    Rz: np.ndarray


@dataclass
class Loads:
    """Point loads on the deck located on its elements (points off the deck weigh zero).

    ``bv`` (n, 6) and ``bl`` (n, 4) are the consistent nodal loads on the vertical and
    lateral DOFs of element ``element`` (n,): the shape functions times -Fz and Fy.
    """

    element: np.ndarray
    bv: np.ndarray
    bl: np.ndarray
    on: np.ndarray

    @classmethod
    def at(cls, op: PointOperator, Fz: np.ndarray, Fy: np.ndarray) -> Loads:
        return cls(op.element, -Fz[:, None] * op.w, Fy[:, None] * op.v, op.on)


class BridgeModel:
    """Modal model of the deck: FE modes with a static correction, or imported modes.

    Build it with ``BridgeModel.from_params(...)`` (FE) or
    ``BridgeModel.from_modal_csv(path, ...)`` (modes from another FE tool). Then ``step``
    advances it with moving point loads; ``static_response`` gives the static solution.

    Parameters
    ----------
    params : BridgeParams
        The parameters (spans fix the deck and the span outputs).
    node_x : ndarray
        Positions of the nodes (or of the imported stations), m.
    modes : Modes
        The kept modes on the full nodal DOF vector.
    mesh : Mesh or None
        The FE model; None for imported modes (no static correction, no reactions).
    compiled : bool
        Step with the compiled kernel when it is available (else the numpy methods).
    """

    def __init__(
        self,
        params: BridgeParams,
        node_x: np.ndarray,
        modes: Modes,
        mesh: Mesh | None,
        compiled: bool = True,
        ops: ReducedOperators | None = None,
    ) -> None:
        self.params = params
        self.node_x = node_x
        self.modes = modes
        self.mesh = mesh
        self.n_dof = NDOF_NODE * len(node_x)
        if ops is None:
            ops = reduced_operators(params, node_x, modes, mesh)
        self.ops: ReducedOperators = ops
        self.span_mid_x = self.ops.mid_x
        n, n_spans = len(modes.freq_hz), len(params.spans)
        self._omega2 = self.ops.omega2
        self._damping = 2 * modes.zeta * modes.omega  # modal c_i = 2 zeta_i omega_i
        # the dynamic state, updated in place (the kernel holds pointers to these arrays)
        self.q, self.qd, self.qdd = np.zeros(n), np.zeros(n), np.zeros(n)
        self.f, self.f_prev = np.zeros(n), np.zeros(n)
        self.clock = np.zeros(3)  # time (s), length of the last step (s), at rest (0/1)
        # x, y, Fz, Fy of the loads now and a step ago: two buffers (4, capacity), and
        # index = (which buffer is now, loads in buffer 0, loads in buffer 1, content stamps
        # of buffers 0 and 1: bumped at every write, so that the kernel knows what it keeps)
        self._buffers = np.zeros((2, 4, 0))
        self._index = np.zeros(5, dtype=np.int64)
        # outputs of the last step, in place
        self.w_mid, self.v_mid = np.zeros(n_spans), np.zeros(n_spans)
        self.a_mid, self.w_mid_static = np.zeros(n_spans), np.zeros(n_spans)
        self.Rz = np.zeros(n_spans + 1)
        # the exact modal step (modal_step.py) for the step length step_dt[0] (s), in place
        self.propagator, self.step_dt = np.zeros((n, 8)), np.full(1, np.nan)
        kernel = BridgeKernel(self) if compiled else None
        self.kernel_reason = "compiled=False" if kernel is None else kernel.reason
        self.kernel = kernel if kernel is not None and kernel.available else None
        self.reset()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_params(
        cls, params: BridgeParams | None = None, compiled: bool = True, **overrides: Any
    ) -> BridgeModel:
        """FE model from parameters (defaults: the 5-span bridge), with keyword overrides."""
        p = replace(params or BridgeParams(), **overrides)
        p.check()  # before the supports are spelt out below: errors name them as given
        # the supports spelt out (the default "" too), so that one bridge is built once
        mesh, modes, ops = _fe_model(replace(p, supports=",".join(p.support_codes())))
        return cls(p, mesh.node_x, modes, mesh, compiled, ops)

    @classmethod
    def from_modal_csv(
        cls, path: str, params: BridgeParams | None = None, compiled: bool = True, **overrides: Any
    ) -> BridgeModel:
        """Model from imported modal data (``modal_csv.py`` gives the format)."""
        p = replace(params or BridgeParams(), **overrides)
        p.check()
        data = read_modal_csv(path, p.length)
        return cls(p, data.x, data.to_modes(p), None, compiled)

    def use_outputs(
        self, w_mid: np.ndarray, v_mid: np.ndarray, a_mid: np.ndarray,
        w_mid_static: np.ndarray, Rz: np.ndarray,
    ) -> None:  # fmt: skip
        """Write the span and support outputs into these arrays from now on (an FMU's own)."""
        for name, array in (("w_mid", w_mid), ("v_mid", v_mid), ("a_mid", a_mid),
                            ("w_mid_static", w_mid_static), ("Rz", Rz)):  # fmt: skip
            if array.shape != getattr(self, name).shape or array.dtype != float:
                raise ValueError(f"{COMPONENT}: output array {name} has the wrong shape")
            array[:] = getattr(self, name)
            setattr(self, name, array)
        if self.kernel is not None:
            self.kernel.bind_outputs()

    # ------------------------------------------------------------------ properties
    @property
    def length(self) -> float:
        """Deck length, m."""
        return self.params.length

    @property
    def n_spans(self) -> int:
        return len(self.params.spans)

    @property
    def n_supports(self) -> int:
        return len(self.params.spans) + 1

    @property
    def time(self) -> float:
        """Time advanced by ``step`` since the last ``reset``, s."""
        return float(self.clock[0])

    def first_vertical_frequency(self) -> float:
        """Lowest vertical-bending frequency among the kept modes, Hz."""
        return self.modes.first("vertical")

    def mode_shapes_at(self, x: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Centreline shapes (w, v, theta_x) of the kept modes at stations x, each (n_x, n)."""
        phi = self.modes.shapes
        centre, left = self._operator(x, 0.0), self._operator(x, 1.0)
        w = centre.read(phi, "w")
        theta = left.read(phi, "w") - w  # w at y = 1 m minus w at y = 0
        return w, centre.read(phi, "v"), theta

    def export_modal_csv(self, path: str, x: Any) -> None:
        """Write the kept modes at stations x in the format of ``modal_csv.py``."""
        w, v, theta = self.mode_shapes_at(x)
        write_modal_csv(path, np.asarray(x, dtype=float), self.modes.freq_hz, w, v, theta)

    # ------------------------------------------------------------------ loads and statics
    def _operator(self, x: Any, y: Any) -> PointOperator:
        x = np.atleast_1d(np.asarray(x, dtype=float))
        y = np.broadcast_to(np.asarray(y, dtype=float), x.shape)
        return point_operator(self.node_x, x, y)

    def _arrays(self, x: Any, y: Any, Fz: Any, Fy: Any, check: bool = True) -> np.ndarray:
        """(4, n) float array of x, y, Fz, Fy (broadcast to x), checked finite."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        out = np.empty((4, x.size))
        out[0] = x
        for row, a in ((1, y), (2, Fz), (3, Fy)):
            out[row] = np.broadcast_to(np.asarray(a, dtype=float), x.shape)
        if check and not math.isfinite(float(out.sum())):  # one sum finds any NaN or inf
            check_finite_inputs(out)
        return out

    def _locate(self, loads: np.ndarray) -> Loads:
        return Loads.at(point_operator(self.node_x, loads[0], loads[1]), loads[2], loads[3])

    @property
    def loads_now(self) -> np.ndarray:
        """(4, n) x, y, Fz, Fy of the loads of the last step (or of ``reset``)."""
        now = self._index[0]
        return self._buffers[now, :, : self._index[1 + now]]

    @property
    def loads_before(self) -> np.ndarray:
        """(4, n) the loads of the step before (the rate of the static correction)."""
        before = 1 - self._index[0]
        return self._buffers[before, :, : self._index[1 + before]]

    def _store_loads(self, loads: np.ndarray) -> None:
        """Make ``loads`` the loads now and the previous ones those before (in place)."""
        n = loads.shape[1]
        self.reserve(n)
        now = 1 - self._index[0]
        self._buffers[now, :, :n] = loads
        self._index[0], self._index[1 + now] = now, n
        self._index[3 + now] += 1

    def reserve(self, n: int) -> None:
        """Make the load buffers hold at least n loads, keeping what they hold."""
        if n > self._buffers.shape[2]:
            grown = np.zeros((2, 4, n))
            grown[:, :, : self._buffers.shape[2]] = self._buffers
            self._buffers = grown
            if self.kernel is not None:
                self.kernel.bind_buffers()

    def load_vector(self, x: Any, y: Any, Fz: Any, Fy: Any) -> np.ndarray:
        """Generalised nodal forces (full DOFs) of point loads Fz (down) and Fy (+y), N."""
        a = self._arrays(x, y, Fz, Fy)
        return point_operator(self.node_x, a[0], a[1]).loads(a[2], a[3], self.n_dof)

    def _modal_force(self, loads: Loads) -> np.ndarray:
        """f = Phi^T F: the loads' generalised force on each mode."""
        ops, e = self.ops, loads.element
        return np.einsum("nj,njm->m", loads.bv, ops.phi_v[e]) + np.einsum(
            "nj,njm->m", loads.bl, ops.phi_l[e]
        )

    def _static_at(self, op: PointOperator, loads: Loads) -> tuple[np.ndarray, ...]:
        """Exact static (w, dwdx, v) at the points of ``op`` under ``loads`` (FE models)."""
        ops = self.ops
        if ops.flex_v is None:
            raise ValueError(f"{COMPONENT}: imported modes have no static flexibility")
        rows_v = 3 * op.element[:, None] + np.arange(6)
        cols_v = 3 * loads.element[:, None] + np.arange(6)
        g_v = np.einsum("panb,nb->pa", ops.flex_v[rows_v[:, :, None, None], cols_v], loads.bv)
        rows_l = 2 * op.element[:, None] + np.arange(4)
        cols_l = 2 * loads.element[:, None] + np.arange(4)
        g_l = np.einsum("panb,nb->pa", ops.flex_l[rows_l[:, :, None, None], cols_l], loads.bl)
        return (op.w * g_v).sum(1), (op.dwdx * g_v).sum(1), (op.v * g_l).sum(1)

    def _span_static(self, loads: Loads, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Static (w, v) at the span mid-points: influence lines, or the modal sum."""
        ops = self.ops
        if ops.mid_static_w is None:
            q_static = f / self._omega2
            return ops.mid_phi_w @ q_static, ops.mid_phi_v @ q_static
        cols_v = 3 * loads.element[:, None] + np.arange(6)
        cols_l = 2 * loads.element[:, None] + np.arange(4)
        w = np.einsum("knb,nb->k", ops.mid_static_w[:, cols_v], loads.bv)
        v = np.einsum("knb,nb->k", ops.mid_static_v[:, cols_l], loads.bl)
        return w, v

    def _support_loads(self, loads: Loads, rows: np.ndarray) -> np.ndarray:
        """The load part of the vertical reactions, ``rows`` (n_z, 3 n_nodes) times F."""
        cols_v = 3 * loads.element[:, None] + np.arange(6)
        return np.einsum("znb,nb->z", rows[:, cols_v], loads.bv)

    def static_response(
        self,
        x: Any,
        y: Any,
        Fz: Any,
        Fy: Any = 0.0,
        x_eval: Any = None,
        y_eval: Any = None,
    ) -> Response:
        """The static solution under point loads, read at the load points or at (x_eval, y_eval).

        Parameters
        ----------
        x, y : array_like
            Load positions, m (off-deck loads are ignored).
        Fz, Fy : array_like
            Downward and lateral (+y) forces on the deck, N.
        x_eval, y_eval : array_like, optional
            Where to read w, dwdx and v (default: the load points); ``dwdt`` is zero.
        """
        a = self._arrays(x, y, Fz, Fy)
        loads = self._locate(a)
        op = point_operator(self.node_x, a[0], a[1])
        if x_eval is not None:
            op = self._operator(x_eval, 0.0 if y_eval is None else y_eval)
        f = self._modal_force(loads)
        w_mid, v_mid = self._span_static(loads, f)
        if self.ops.flex_v is None:  # imported modes: the modal static sum
            q_static = f / self._omega2
            w, dwdx, v = (modal_at(self.ops, op, q_static, k) for k in ("w", "dwdx", "v"))
        else:
            w, dwdx, v = self._static_at(op, loads)
        Rz = np.zeros(self.n_supports)
        if self.ops.reaction_static is not None:
            Rz[self.ops.support_z] = self._support_loads(loads, self.ops.reaction_static)
        return Response(
            w=w, dwdt=np.zeros(len(op.on)), dwdx=dwdx, v=v, w_mid=w_mid, v_mid=v_mid,
            a_mid=np.zeros(self.n_spans), w_mid_static=w_mid, Rz=Rz,
        )  # fmt: skip

    # ------------------------------------------------------------------ dynamics
    def reset(
        self, x: Any = (), y: Any = 0.0, Fz: Any = 0.0, Fy: Any = 0.0, static: bool = False
    ) -> None:
        """Restart at t = 0 with the given loads on the deck, at rest or in static equilibrium.

        At rest (``static=False``) the loads act suddenly at t = 0; with ``static=True`` the
        deck starts deflected under them, with no transient.
        """
        a = self._arrays(x, y, Fz, Fy) if np.size(x) else np.zeros((4, 0))
        loads = self._locate(a)
        f = self._modal_force(loads)
        self.q[:] = f / self._omega2 if static else 0.0
        self.qd[:] = 0.0
        self.qdd[:] = 0.0 if static else f
        self.f[:], self.f_prev[:] = f, f
        self._store_loads(a)
        self._store_loads(a)
        self.clock[:] = (0.0, 1.0, float(not (np.any(loads.bv) or np.any(loads.bl))))
        self._write_spans(loads, f)

    def use_step(self, dt: float) -> None:
        """Make ``propagator`` the exact modal step of length ``dt`` (s), unless it is."""
        if self.step_dt[0] != dt:
            self.propagator[:] = first_order_hold_propagator(self._omega2, self._damping, dt)
            self.step_dt[0] = dt

    def advance(self, x: Any, y: Any, Fz: Any, Fy: Any, dt: float) -> None:
        """Advance by ``dt`` (s) to the loads given, which act at the end of the step.

        The modal force goes linearly from the loads of the step before (at t) to these (at
        t + dt), and the step is exact for it (``modal_step``): pass the loads at t + dt (a
        master holding inputs constant passes those at t, which delays them by one step). The
        span and support outputs (``w_mid``, ``v_mid``, ``a_mid``, ``w_mid_static``, ``Rz``)
        are those at t + dt; ``read`` gives the deck at points.
        """
        self.advance_loads(self._arrays(x, y, Fz, Fy, check=False), dt)

    def advance_loads(self, a: np.ndarray, dt: float) -> None:
        """``advance`` to loads ``a`` (4, n): C-contiguous float rows x, y, Fz, Fy."""
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"{COMPONENT}: step size dt = {dt!r} s must be > 0")
        if self.kernel is not None:
            self.reserve(a.shape[1])
            self.kernel.advance(a, dt)  # checks the inputs itself
            return
        if not math.isfinite(float(a.sum())):  # one sum finds any NaN or inf
            check_finite_inputs(a)
        loads = self._locate(a)
        self._store_loads(a)
        self.clock[1] = dt
        if self.clock[2] and not loads.on.any():
            # no load on a deck at rest: the step would give zeros again (a vehicle
            # still on the approach road); only the clock moves
            self.clock[0] += dt
            return
        self.clock[2] = 0.0
        f = self._modal_force(loads)
        self.use_step(dt)
        q, qd, qdd = propagate(self.propagator, self.q, self.qd, self.f, f, self._omega2,
                               self._damping)  # fmt: skip
        self.q[:], self.qd[:], self.qdd[:] = q, qd, qdd
        self.f_prev[:], self.f[:] = self.f, f
        self.clock[0] += dt
        self._write_spans(loads, f)

    def _write_spans(self, loads: Loads, f: np.ndarray) -> None:
        ops = self.ops
        c = float(ops.correction)
        q_eff = self.q - c * f / self._omega2  # the modes' share without their static part
        w_static, v_static = self._span_static(loads, f)
        self.w_mid[:] = ops.mid_phi_w @ q_eff + c * w_static
        self.v_mid[:] = ops.mid_phi_v @ q_eff + c * v_static
        self.a_mid[:] = ops.mid_phi_w @ self.qdd
        self.w_mid_static[:] = w_static
        self.Rz[:] = 0.0
        if ops.reaction_q is not None:
            self.Rz[ops.support_z] = (
                ops.reaction_q @ q_eff
                + ops.reaction_qdd @ self.qdd
                + self._support_loads(loads, ops.reaction_load)
            )

    def read(self, x: Any, y: Any = 0.0) -> tuple[np.ndarray, ...]:
        """The deck now at points (x, y): (w, dwdt, dwdx, v), each (n,); zero off the deck.

        dwdt is the rate at fixed x: the modes' velocities plus the rate of the static
        correction, by finite difference over the last step (it is quasi-static).
        """
        if self.kernel is not None:
            xs = np.ascontiguousarray(np.atleast_1d(np.asarray(x, dtype=float)))
            ys = np.ascontiguousarray(np.broadcast_to(np.asarray(y, dtype=float), xs.shape))
            out = tuple(np.empty(xs.size) for _ in range(4))
            self.kernel.read(xs, ys, *out)
            return out
        op = self._operator(x, y)
        ops = self.ops
        q_static = self.f / self._omega2
        w = modal_at(ops, op, self.q, "w")
        dwdt = modal_at(ops, op, self.qd, "w")
        dwdx = modal_at(ops, op, self.q, "dwdx")
        v = modal_at(ops, op, self.q, "v")
        if ops.correction:
            now = self._static_at(op, self._locate(self.loads_now))
            before = self._static_at(op, self._locate(self.loads_before))
            res_w = now[0] - modal_at(ops, op, q_static, "w")
            res_w_before = before[0] - modal_at(ops, op, self.f_prev / self._omega2, "w")
            w += res_w
            dwdt += (res_w - res_w_before) / self.clock[1]
            dwdx += now[1] - modal_at(ops, op, q_static, "dwdx")
            v += now[2] - modal_at(ops, op, q_static, "v")
        return w, dwdt, dwdx, v

    def bind(
        self, loads: np.ndarray, reads: tuple[np.ndarray, ...]
    ) -> tuple[Callable[[float], None], Callable[[], None]]:
        """(advance(dt), read()) on arrays an FMU steps and reads at every step: ``advance``
        is ``advance_loads(loads, dt)``, ``read`` is ``read_into(*reads)`` (``reads`` = x, y,
        w, dwdt, dwdx, v). With the kernel, one C call each on the arrays' addresses, taken
        here: they must stay the same arrays, in place."""
        self.reserve(loads.shape[1])
        if self.kernel is not None:
            return self.kernel.bind(loads, reads)

        def advance(dt: float) -> None:
            self.advance_loads(loads, dt)

        def read() -> None:
            self.read_into(*reads)

        return advance, read

    def read_into(self, x: np.ndarray, y: np.ndarray, *out: np.ndarray) -> None:
        """``read`` at points (x, y) into (w, dwdt, dwdx, v): C-contiguous floats, one size."""
        if self.kernel is not None:
            self.kernel.read(x, y, *out)
        else:
            for target, values in zip(out, self.read(x, y), strict=True):
                target[:] = values

    def step(self, x: Any, y: Any, Fz: Any, Fy: Any, dt: float) -> Response:
        """``advance`` to the loads given, then the response at the load points and spans."""
        self.advance(x, y, Fz, Fy, dt)
        return self.evaluate(x, y)

    def evaluate(self, x: Any, y: Any = 0.0) -> Response:
        """The current dynamic response read at points (x, y), without stepping."""
        w, dwdt, dwdx, v = self.read(x, y)
        return Response(
            w=w, dwdt=dwdt, dwdx=dwdx, v=v, w_mid=self.w_mid.copy(), v_mid=self.v_mid.copy(),
            a_mid=self.a_mid.copy(), w_mid_static=self.w_mid_static.copy(), Rz=self.Rz.copy(),
        )  # fmt: skip

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict[str, Any]:
        """A copy of the dynamic state, for rollback with ``set_state``."""
        arrays = ("q", "qd", "qdd", "f", "f_prev", "clock", "w_mid", "v_mid", "a_mid")
        state = {name: getattr(self, name).copy() for name in arrays}
        state.update(w_mid_static=self.w_mid_static.copy(), Rz=self.Rz.copy())
        state.update(loads=self.loads_now.copy(), loads_before=self.loads_before.copy())
        return state

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state from ``get_state`` (in place: the kernel keeps its pointers)."""
        for name, value in state.items():
            if name not in ("loads", "loads_before"):
                getattr(self, name)[:] = value
        self._store_loads(np.asarray(state["loads_before"], dtype=float))
        self._store_loads(np.asarray(state["loads"], dtype=float))


def modal_at(ops: ReducedOperators, op: PointOperator, q: np.ndarray, which: str) -> np.ndarray:
    """The modal field ``which`` (w, dwdx or v) of coordinates q at the points of ``op``."""
    e = op.element
    if which == "v":
        return np.einsum("pj,pjm,m->p", op.v, ops.phi_l[e], q)
    return np.einsum("pj,pjm,m->p", getattr(op, which), ops.phi_v[e], q)


__all__ = ["BridgeModel", "BridgeParams", "Loads", "Modes", "Response"]


@functools.lru_cache(maxsize=4)
def _fe_model(params: BridgeParams) -> tuple[Mesh, Modes, ReducedOperators]:
    """The FE mesh, its modes and the reduced tables of ``params``, built once per process:
    a study builds the same bridge for every case and for its static twin. The arrays are
    made read-only, as the models that share them only read them."""
    mesh = assemble(params)
    modes = solve_modes(mesh, params)
    ops = reduced_operators(params, mesh.node_x, modes, mesh)
    for part in (mesh, modes, ops):
        for field in dataclasses.fields(part):
            value = getattr(part, field.name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
    return mesh, modes, ops
