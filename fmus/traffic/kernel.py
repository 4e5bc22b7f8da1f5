"""The compiled step of ``TrafficModel``: ctypes binding of traffic_kernel.c.

``TrafficKernel(model)`` points the C struct at the model's slot table, output arrays and the
current interval's vehicle arrays (numpy, owned by the model); ``bind_interval`` re-points it
once per CA step, when ``TrafficModel._build_interval`` has made the next interval's arrays, so
that a communication step between two nodes is one C call. The numpy ``TrafficModel.advance``
stays the definition; this class only calls the same arithmetic compiled
(fmus/common/kernel.py says where the library comes from).
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

import numpy as np

from fmus.common import kernel as compiled

SOURCE = Path(__file__).with_name("traffic_kernel.c")
_P = ctypes.c_void_p
_I = ctypes.c_int64
_D = ctypes.c_double


class _Traffic(ctypes.Structure):
    _fields_ = [
        ("n", _I),
        ("K", _I),
        *((name, _P) for name in ("vid", "lane", "vtype", "p", "V", "lat_coef", "lat_t0")),
        *((name, _P) for name in ("x", "lap", "in_zone", "has_slot")),
        *((name, _D) for name in ("dt", "wrap", "x_offset", "zone_start", "zone_end",
                                  "lane_change_duration", "parked_y")),
        ("ring", _I),
        ("n_slots", _I),
        *((name, _P) for name in ("slot_type", "holder", "slot_lap", "index", "cooling")),
        *((name, _P) for name in ("active", "out_lane", "out_y", "out_x", "out_v")),
        *((name, _I) for name in ("n_in_zone", "need_type", "need_in_zone", "need_cooling")),
    ]  # fmt: skip


def _own(keep: list, array: np.ndarray, dtype: type) -> int:
    """Address of ``array`` as a C-contiguous ``dtype`` array, kept alive in ``keep``."""
    a = np.ascontiguousarray(array, dtype=dtype)
    keep.append(a)
    return a.ctypes.data


def _in_place(array: np.ndarray, dtype: type) -> int:
    """Address of an array the kernel writes: it must be the model's own, not a copy."""
    if array.dtype != dtype or not array.flags.c_contiguous:
        raise ValueError(f"Traffic: kernel array must be C-contiguous {np.dtype(dtype)}")
    return array.ctypes.data


class TrafficKernel(compiled.Binding):
    """The compiled per-step path of one model; ``available`` False without it."""

    def __init__(self, model: Any) -> None:
        # model: the TrafficModel it steps (its module imports this one: no type here)
        super().__init__(SOURCE)
        if not self.available:
            return
        self.model = model
        cfg = model.cfg
        s = self.struct = _Traffic()
        s.dt = model.dt
        s.ring = int(model.wrap is not None)
        s.wrap = model.wrap if model.wrap is not None else 0.0
        s.x_offset = model.x_offset
        s.zone_start, s.zone_end = cfg.zone_start, cfg.zone_end
        s.lane_change_duration = cfg.lane_change_duration
        s.parked_y = float(model.lane_y[0])
        self._struct = ctypes.addressof(s)
        self._step = self.library.function("traffic_step", [_P, _D], _I)
        self._interval: list[np.ndarray] = []
        self._scratch: list[np.ndarray] = []
        self.bind_slots()
        self.bind_outputs()
        self.bind_interval()

    def bind_slots(self) -> None:
        """Point the struct at the model's slot table (written in place)."""
        slots, s = self.model.slots, self.struct
        self._slot_type = np.ascontiguousarray(slots.slot_type, dtype=np.int64)
        s.n_slots = slots.n
        s.slot_type = self._slot_type.ctypes.data
        s.holder = _in_place(slots.holder, np.int64)
        s.slot_lap = _in_place(slots.lap, np.int64)
        s.cooling = _in_place(slots.cooling, np.bool_)
        self._index = np.full(slots.n, -1, dtype=np.int64)
        s.index = self._index.ctypes.data

    def bind_outputs(self) -> None:
        """Point the struct at the model's slot output arrays (written in place)."""
        m, s = self.model, self.struct
        s.active = _in_place(m.active, np.bool_)
        s.out_lane = _in_place(m.lane, np.int64)
        s.out_y, s.out_x, s.out_v = (_in_place(a, np.float64) for a in (m.y, m.x, m.v))

    def bind_interval(self) -> None:
        """Point the struct at the current interval's vehicles (once per CA step)."""
        m, s = self.model, self.struct
        keep: list[np.ndarray] = []
        s.n, s.K = m.iv_vid.size, m.K
        s.vid, s.lane, s.vtype = (_own(keep, a, np.int64) for a in (m.iv_vid, m.iv_lane, m.iv_type))
        s.p, s.V = _own(keep, m.iv_p, np.float64), _own(keep, m.iv_V, np.float64)
        s.lat_coef = _own(keep, m._lat_coef, np.float64)
        s.lat_t0 = _own(keep, m._lat_t0, np.float64)
        self._interval = keep
        if not self._scratch or self._scratch[0].size < s.n:
            n = max(2 * s.n, 16)  # room for arrivals on an open road without rebinding
            self._scratch = [np.zeros(n), np.zeros(n, np.int64), np.zeros(n, np.uint8),
                             np.zeros(n, np.uint8)]  # fmt: skip
            s.x, s.lap, s.in_zone, s.has_slot = (a.ctypes.data for a in self._scratch)

    def step(self, t: float) -> int:
        """Slots and outputs at time t (s) in the current interval: the vehicles in the zone,
        or -1 if a type ran out of slots (``shortage`` then says which and how many)."""
        return self._step(self._struct, t)

    def shortage(self) -> tuple[int, int, int]:
        """(type, vehicles of it in the zone, its slots let go in this update) after -1."""
        s = self.struct
        return s.need_type, s.need_in_zone, s.need_cooling
