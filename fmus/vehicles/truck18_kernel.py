"""The compiled ETD2 step of ``Truck18Model``: ctypes binding of truck18_kernel.c.

``Truck18Kernel(model)`` points the C structs at the model's matrices, tyre tables and state
array (updated in place), and at the propagators of the step size and speed in use
(``use``: ``Truck18Model.substeps`` and ``_propagators``, scipy expm, cached there).
``step_inputs`` runs ``Truck18Model.step`` on a ``VehicleInputs`` through C (the model's
public path); ``bind`` gives the adapter one call struct over its own input and output arrays
(fmus/vehicles/kernel_call.py). The numpy methods of truck18_model.py stay the definition.
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path
from typing import Any

import numpy as np

from fmus.common.blas import single_thread
from fmus.vehicles.contact import VehicleInputs
from fmus.vehicles.kernel_call import VehicleBinding, address
from fmus.vehicles.quarter_car_kernel import pack_inputs

SOURCE = Path(__file__).with_name("truck18_kernel.c")
N_DOF = 18
#: the DOFs the tyre forces act on: x_a1..4, y_a1..4, z_a1..4
TYRE_DOFS = slice(6, 18)
_P = ctypes.c_void_p
_D = ctypes.c_double
_D4 = ctypes.c_double * 4
#: t18_state: q (18), qd (18), deck_v_prev (4), deck_vdot (4), has_prev, S path (3)
STATE_SIZE = 48
#: t18_inputs: x, v, y, then road_r, road_drdx, deck_w, deck_dwdt, deck_dwdx, deck_v (4 each)
N_INPUTS = 27
#: t18_outputs: wheel x, y, Fz, Fy, Fx (4 each), body_z, body_y, body_roll, body_pitch,
#: body_yaw, body_az, body_ay, s_amplitude, s_wavelength, s_phase, susp_ext (4), contact (4)
N_OUTPUTS = 38
#: the ratio of the propagators' geometric speed grid (``Truck18Model._propagators``)
SPEED_GRID_RATIO = 1.05
LOG_GRID = math.log(SPEED_GRID_RATIO)


class _Csr(ctypes.Structure):
    """``t18_csr``: a sparse matrix by rows, nonzeros in increasing column order."""

    _fields_ = [("rows", ctypes.c_int), ("ptr", _P), ("col", _P), ("val", _P)]


def _csr(matrix: np.ndarray, keep: list) -> _Csr:
    """The nonzeros of ``matrix`` by rows (a product then adds the dense product's terms
    in the dense order, less the exact zeros); ``keep`` holds the arrays."""
    rows, cols = np.nonzero(matrix)  # row-major order: columns increase within a row
    ptr = np.searchsorted(rows, np.arange(matrix.shape[0] + 1)).astype(np.intc)
    col = cols.astype(np.intc)
    val = np.ascontiguousarray(matrix[rows, cols], dtype=float)
    keep += [ptr, col, val]
    return _Csr(matrix.shape[0], ptr.ctypes.data, col.ctypes.data, val.ctypes.data)


class _Params(ctypes.Structure):
    _fields_ = [
        ("n_patch", ctypes.c_int),
        *((name, _P) for name in ("xi", "weight", "profile")),
        ("weight_sum", _D),
        ("k_len", _D4), ("c_len", _D4), ("static_load", _D4),
        ("k_ty", _D), ("c_ty", _D),
        ("c_alpha", _D4), ("c_gamma", _D4), ("c_slip", _D4),
        *((name, _D) for name in ("mu_x", "mu_y", "alpha_max", "gamma_max")),
        ("track", _D4), ("offsets", _D4), ("lateral", _D4),
        ("v_min", _D),
        *((name, _Csr) for name in ("k_susp", "c_susp", "mass_inv", "mass_inv_tyres",
                                    "susp_map")),
    ]  # fmt: skip


class _Prop(ctypes.Structure):
    _fields_ = [("dt", _D), ("h", _D), ("n", ctypes.c_int), ("remainder_map", _Csr),
                ("first_row", ctypes.c_int), *((name, _P) for name in ("phi0", "phi1", "phi2")),
                ("key_v_low", _D), ("key_index", ctypes.c_long)]  # fmt: skip


class PropagatorTables:
    """What ``t18_prop`` points at for one set of propagators (A, e^{Ah}, h phi1, h^2 phi2)
    of a model: the propagators by columns, the remainder map D = -M^-1 [K, C] of the
    suspension less the lower half of A (what the tyres' linearisation adds to A), in CSR, and
    the first row where N = D y + M^-1 t can be nonzero (t: the tyre forces, on TYRE_DOFS)."""

    def __init__(self, model: Any, a: np.ndarray, *phis: np.ndarray) -> None:
        self.phi0 = phis[0]  # the key's array, alive while this is
        self.by_columns = [np.ascontiguousarray(phi.T) for phi in phis]
        suspension = np.hstack([-model.mass_inv @ model.k_susp, -model.mass_inv @ model.c_susp])
        d = suspension - a[N_DOF:]
        self._keep: list[np.ndarray] = []
        self.remainder_map = _csr(d, self._keep)
        tyres = model.mass_inv[:, TYRE_DOFS]
        rows = np.flatnonzero(np.any(d != 0.0, axis=1) | np.any(tyres != 0.0, axis=1))
        self.first_row = int(rows[0]) if rows.size else N_DOF


#: what a truck kernel's propagators point at for each propagator set, by the id of its e^{Ah}
#: (kept in it, so an id is not reused while here): shared by every truck kernel, as
#: Truck18Model's propagators are
_PROP_TABLES: dict[int, PropagatorTables] = {}


def grid_key(dt: float, v: float, v_min: float) -> tuple[float, float, int] | None:
    """(dt, the octave's lower end v_low, the speed-grid index) that the propagators of step
    ``dt`` at speed ``v`` depend on, as ``Truck18Model.substeps`` and ``_propagators`` round v
    (m/s); None when v lies within 1e-9 (relative) of a rounding boundary, where this float
    math might round otherwise than the model's numpy (the model then decides)."""
    if not math.isfinite(v):
        return None
    octave = math.log2(max(v, 1e-9))
    grid = math.log(max(v, v_min) / v_min) / LOG_GRID
    low, index = math.floor(octave), math.floor(grid + 0.5)
    if min(octave - low, low + 1 - octave, abs(grid + 0.5 - index)) < 1e-9 * (1 + abs(grid)):
        return None
    return dt, max(v_min, 2.0**low), index


class Truck18Kernel(VehicleBinding):
    """The compiled ETD2 ``step`` of one model; ``available`` False (and ``reason``) without."""

    prefix, label = "t18", "Truck18"

    def __init__(self, model: Any) -> None:
        # model: the Truck18Model it steps (its module imports this one: no type here)
        super().__init__(SOURCE, model, N_INPUTS, N_OUTPUTS)
        if not self.available:
            return
        p = model.p
        self._keep: list[np.ndarray] = []  # arrays the structs point at

        def own(a: np.ndarray) -> int:
            arr = np.ascontiguousarray(a, dtype=float)
            self._keep.append(arr)
            return arr.ctypes.data

        s = self.params = _Params()
        s.n_patch = len(model.xi)
        s.xi, s.weight = own(model.xi), own(model.weight)
        s.profile = own(model.static_profile)
        s.weight_sum = float(model.weight.sum())  # the sum numpy forms in radial_patch_force
        s.k_len[:], s.c_len[:], s.static_load[:] = model.k_len, model.c_len, model.static_load
        s.k_ty, s.c_ty = p.k_ty, p.c_ty
        s.c_alpha[:], s.c_gamma[:], s.c_slip[:] = model.c_alpha, model.c_gamma, model.c_slip
        s.mu_x, s.mu_y, s.alpha_max, s.gamma_max = p.mu_x, p.mu_y, p.alpha_max, p.gamma_max
        s.track[:], s.offsets[:], s.lateral[:] = model.track, model.wheel_offsets, model.b
        s.v_min = p.v_min
        s.k_susp, s.c_susp = _csr(model.k_susp, self._keep), _csr(model.c_susp, self._keep)
        s.mass_inv = _csr(model.mass_inv, self._keep)
        s.mass_inv_tyres = _csr(model.mass_inv[:, TYRE_DOFS], self._keep)
        s.susp_map = _csr(model.spring_map[:4], self._keep)
        self.prop = _Prop()
        self.prop.key_index = -1  # no propagators yet
        self.dt = self.v = -1.0  # what the propagators are for (none yet)
        self._key: tuple[float, float, int] | None = None  # and their grid_key
        self.tables: PropagatorTables | None = None  # what prop points at (none yet)
        self._v_min = p.v_min
        self._scratch = np.zeros(N_INPUTS)
        self._state = address(model._state)
        self._step = self.library.function("t18_step", [_P, _P, _P, _P, _D, _D], ctypes.c_int)

    def use(self, dt: float, v: float) -> None:
        """Point the propagators at those of the step ``dt`` s at speed ``v`` m/s.

        They depend on v only through its octave (``Truck18Model.substeps``) and its point
        on the speed grid (``_propagators``): while both stay, only ``v`` is noted (a fleet
        calls this for every truck at every step, and its speed changes at every step).
        """
        if dt == self.dt and v == self.v:
            return
        key = grid_key(dt, v, self._v_min)
        if key is not None and key == self._key:
            self.v = v
            return
        m = self.model
        n = m.substeps(dt, v)
        h = dt / n
        with single_thread():  # an expm on a new grid point: BLAS threads would spin after
            a, phi0, phi1, phi2 = m._propagators(h, v)  # cached there, alive with the model
        tables = _PROP_TABLES.get(id(phi0))
        if tables is None or tables.phi0 is not phi0:
            if len(_PROP_TABLES) >= 1024:
                _PROP_TABLES.clear()
            tables = _PROP_TABLES[id(phi0)] = PropagatorTables(m, a, phi0, phi1, phi2)
        p = self.prop
        p.dt, p.h, p.n = dt, h, n
        p.remainder_map, p.first_row = tables.remainder_map, tables.first_row
        p.phi0, p.phi1, p.phi2 = (address(phi) for phi in tables.by_columns)
        p.key_v_low, p.key_index = (key[1], key[2]) if key is not None else (0.0, -1)
        self.dt, self.v, self._key = dt, v, key
        self.tables = tables  # what prop points at, whatever the cache drops

    def step_inputs(self, inputs: VehicleInputs, dt: float) -> None:
        """``Truck18Model.step(dt, inputs)`` (ETD2) in C."""
        self.use(dt, float(inputs.v))
        scratch = pack_inputs(inputs, self._scratch)
        if self._step(ctypes.byref(self.params), ctypes.byref(self.prop), self._state,
                      scratch.ctypes.data, 0.0, 0.0):  # fmt: skip
            # a non-finite input: what the numpy step gives (the adapters check before)
            kernel, self.model.kernel = self.model.kernel, None
            try:
                self.model.step(dt, inputs)
            finally:
                self.model.kernel = kernel

    def call_pointers(self) -> dict[str, int | None]:
        return {"params": ctypes.addressof(self.params), "maps": ctypes.addressof(self.prop),
                "state": self._state}  # fmt: skip
