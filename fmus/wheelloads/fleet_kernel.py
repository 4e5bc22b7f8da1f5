"""The compiled step of ``Fleet``: ctypes binding of fleet_kernel.c.

``FleetKernel(fleet)`` points the C struct at every slot's vehicle kernel (their parameter,
map or propagator, and state structs: fmus/vehicles' bindings, which the vehicle models own),
the road's compiled profile and the fleet's output arrays, so that a communication step of the
whole traffic is a few C calls: the deck's check, the count of the slots, the step (which
asks for a truck's new propagators only when its speed moves to another grid point) and the
loads' write. The slot arrays and the fleet's buffers are pointed at once, not passed. It is
available only when every part is compiled; the Python methods of fleet.py stay the
definition.
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

import numpy as np

from fmus.common import kernel as compiled
from fmus.vehicles.truck18_kernel import LOG_GRID

SOURCE = Path(__file__).with_name("fleet_kernel.c")
_P = ctypes.c_void_p
_I = ctypes.c_int64
_D = ctypes.c_double
KIND = {"quarter_car": 0, "truck18": 1}
#: what ``fleet_step`` returns when some trucks' propagators are for other speeds
STALE = -1


class _Fleet(ctypes.Structure):
    _fields_ = [
        ("n_slots", _I),
        *((name, _P) for name in ("kind", "first_wheel", "params", "maps", "state", "road")),
        *((name, _D) for name in ("park_x", "count_lo", "count_hi")),
        *((name, _P) for name in ("wheel_x", "wheel_y", "fz", "fy", "fz_static", "counts")),
        ("n_wheels", _I),
        ("deck", _P),
        ("deck_age", _D),
        ("deck_seen", _P),
        ("log_grid", _D),
        ("stale", _P),
        *((name, _P) for name in ("now", "was", "stepping", "x0", "x", "v", "y")),
    ]


class FleetKernel(compiled.Binding):
    """The compiled ``step`` and ``_write`` of one fleet; ``available`` False (``reason``)."""

    def __init__(self, fleet: Any) -> None:
        # fleet: the Fleet it steps (its module imports this one: no type here)
        super().__init__(SOURCE)
        missing = [m.component for m in fleet.models if m.kernel is None]
        if self.available and missing:
            self.available, self.reason = False, f"{missing[0]} has no compiled step"
        road_kernel = fleet.road.kernel if fleet.road is not None else None
        if self.available and fleet.road is not None and road_kernel is None:
            self.available, self.reason = False, f"the road: {fleet.road.kernel_reason}"
        if not self.available:
            return
        self.fleet = fleet
        kernels = [m.kernel for m in fleet.models]
        self._keep = [
            np.array([KIND["truck18" if m.n_wheels == 4 else "quarter_car"] for m in fleet.models],
                     dtype=np.int64),
            np.asarray(fleet.first_wheel, dtype=np.int64),
            np.array([ctypes.addressof(k.params) for k in kernels], dtype=np.int64),
            np.array([ctypes.addressof(getattr(k, "prop", None) or k.maps) for k in kernels],
                     dtype=np.int64),
            np.array([k._state for k in kernels], dtype=np.int64),
        ]  # fmt: skip
        s = self.struct = _Fleet()
        s.n_slots = len(fleet.models)
        s.kind, s.first_wheel, s.params, s.maps, s.state = (a.ctypes.data for a in self._keep)
        s.road = road_kernel.profile_address if road_kernel is not None else None
        s.park_x = fleet.config.park_x
        s.n_wheels = fleet.n_wheels
        s.log_grid = LOG_GRID
        self._stale = np.zeros(len(fleet.models), dtype=np.int8)
        s.stale = self._stale.ctypes.data
        # the fleet's slot buffers (int8 views of its bools; filled in place, never rebound)
        s.now, s.was, s.stepping = (a.ctypes.data for a in (fleet._now8, fleet._active8,
                                                             fleet._stepping8))  # fmt: skip
        s.x0 = fleet._x.ctypes.data
        self._slots: tuple = ()  # the slot arrays x, v, y the struct points at
        self.bind_outputs()
        self._ref = ctypes.byref(s)
        self._step = self.library.function("fleet_step", [_P, _D, _I, _I], _I)
        self._write = self.library.function("fleet_write", [_P, _I], _I)
        self._deck_changed = self.library.function("fleet_deck_changed", [_P], _I)
        self._activity = self.library.function("fleet_activity", [_P], _I)
        self._h = -1.0

    def bind_outputs(self) -> None:
        """Point the struct at the fleet's output and deck arrays (updated in place)."""
        for name in ("wheel_x", "wheel_y", "fz", "fy", "fz_static", "counts", "deck"):
            setattr(self.struct, name, getattr(self.fleet, name).ctypes.data)
        self.struct.deck_seen = self.fleet._deck_seen.ctypes.data

    def deck_changed(self) -> bool:
        """``Fleet.deck_changed``'s comparison and copy (the fleet resets its deck_age)."""
        return bool(self._deck_changed(self._ref))

    def activity(self) -> int:
        """The fleet's ``_stepping`` = its slots active now and before; how many slots arrive
        or leave."""
        return self._activity(self._ref)

    def step(self, x: np.ndarray, v: np.ndarray, y: np.ndarray, h: float, n_sub: int) -> int:
        """``Fleet.step``'s sub-steps of the slots stepping (the fleet's ``_stepping``) from the
        fleet's ``_x`` to ``x``; 0, or 1 + k for a slot k with a bad input (nothing is checked
        before: the Python path names it)."""
        models = self.fleet.models
        if h != self._h:  # the quarter cars' maps depend on the sub-step only
            for model in models:
                if model.n_wheels == 1:
                    model.kernel.use(h)
            self._h = h
        self.struct.deck_age = self.fleet.deck_age
        self._point_at(x, v, y)
        status = self._step(self._ref, h, n_sub, 1)
        if status != STALE:
            return status
        for k in np.flatnonzero(self._stale):  # the truck's propagators: at its speed's point
            models[k].kernel.use(h, float(v[k]))
        return self._step(self._ref, h, n_sub, 0)

    def write(self, x: np.ndarray, v: np.ndarray, y: np.ndarray, count: bool = True) -> int:
        """``Fleet._write`` for the slots active now (the fleet's ``_now``): 0, or 1 + k for
        a slot k with a bad input."""
        s = self.struct
        s.count_lo, s.count_hi = self.fleet.count_on
        s.deck_age = self.fleet.deck_age
        self._point_at(x, v, y)
        return self._write(self._ref, int(count))

    def _point_at(self, x: np.ndarray, v: np.ndarray, y: np.ndarray) -> None:
        """Point the struct at the slot arrays x, v, y (an FMU passes the same ones every
        step: then nothing is done)."""
        slots = self._slots
        if slots and slots[0] is x and slots[1] is v and slots[2] is y:
            return
        for array in (x, v, y):
            if array.dtype != float or not array.flags.c_contiguous:
                raise ValueError("FleetKernel: slot arrays must be C-contiguous floats")
        s = self.struct
        s.x, s.v, s.y = x.ctypes.data, v.ctypes.data, y.ctypes.data
        self._slots = (x, v, y)
