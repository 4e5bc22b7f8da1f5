"""The compiled step of the automaton: ctypes binding of ca_kernel.c.

``Automaton(kernel, state, params)`` copies a ``ca.CAState`` into one int64 block owned here
(the nine vehicle arrays as rows, with room for an open road's arrivals, and the kernel's
scratch) and points the C struct at it; ``run`` advances it by steps whose random numbers the
caller passes in, and ``store`` writes the result back into the state. Nothing here draws a
random number: ``ca.run`` draws them in the order of ca.py's docstring. ``ca.numpy_step`` stays
the definition; this file only calls the same rules compiled (fmus/common/kernel.py says where
the library comes from).
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

import numpy as np

from fmus.common import kernel as compiled

SOURCE = Path(__file__).with_name("ca_kernel.c")
#: the vehicle arrays of ca.CAState, in the order of the C struct (and of the block's rows)
FIELDS = ("pos", "vel", "lane", "vtype", "length", "vmax", "vid", "start", "odo")
_P = ctypes.c_void_p
_I = ctypes.c_int64
_D = ctypes.c_double
#: the return codes of ca_run (ca_kernel.c)
ERRORS = {
    -1: "no room for the arrivals",
    -2: "a vehicle's lane is not one of the road's lanes",
    -3: "a queue waits without the type of its next vehicle",
    -4: "a vehicle is off the road",
}


class _CA(ctypes.Structure):
    _fields_ = [
        *((name, _I) for name in ("n_cells", "n_lanes", "ring", "lane_change", "safe_back_gap")),
        ("lengths", _I * 3),
        ("vmaxes", _I * 3),
        *((name, _D) for name in ("kappa", "p_slow", "p_change", "arrival_prob")),
        ("n", _I),
        ("cap", _I),
        *((name, _P) for name in FIELDS),
        *((name, _I) for name in ("step", "next_vid", "n_lane_changes")),
        ("queue", _I * 2),
        ("queue_type", _I * 2),
        ("scratch", _P),
    ]


def scratch_size(cap: int, n_cells: int) -> int:
    """int64 of scratch the kernel needs for ``cap`` vehicles on ``n_cells`` cells per lane
    (CA_SCRATCH in ca_kernel.c)."""
    return 12 * cap + 8 + n_cells + 1


class CAKernel:
    """The compiled automaton of this process; ``available`` False without it (``reason``)."""

    def __init__(self, library: compiled.Kernel) -> None:
        self.library = library
        self.available = library.available
        self.reason = library.reason
        if self.available:
            self.run = library.function("ca_run", [_P, _P, _I], _I)


_KERNEL: CAKernel | None = None


def load() -> CAKernel:
    """The compiled automaton, loaded on first use (once per process, as every kernel)."""
    global _KERNEL
    if _KERNEL is None:
        _KERNEL = CAKernel(compiled.load(SOURCE))
    return _KERNEL


class Automaton:
    """One ``ca.CAState`` in the kernel's block, with the parameters of a ``ca.CAParams``.

    Parameters
    ----------
    kernel : CAKernel
        An available kernel.
    state : ca.CAState
        The state to step (copied in; ``store`` writes the result back).
    params : ca.CAParams
        Its automaton's parameters.
    """

    def __init__(self, kernel: CAKernel, state: Any, params: Any) -> None:
        # state, params: ca.CAState, ca.CAParams (ca.py imports this module: no types here)
        self._run = kernel.run
        self.ring = params.boundary == "ring"
        self.n_lanes = params.n_lanes
        s = self.struct = _CA()
        s.n_cells, s.n_lanes, s.ring = params.n_cells, params.n_lanes, int(self.ring)
        s.lane_change = int(params.n_lanes == 2 and params.lane_change)
        s.safe_back_gap = params.safe_back_gap
        s.lengths[:] = params.lengths
        s.vmaxes[:] = params.vmax
        s.kappa, s.p_slow = params.kappa, params.p_slow
        s.p_change, s.arrival_prob = params.p_change, params.arrival_prob
        s.step, s.next_vid, s.n_lane_changes = state.step, state.next_vid, state.n_lane_changes
        s.queue[:] = state.queue[:2].tolist()
        s.queue_type[:] = state.queue_type[:2].tolist()
        self._address = ctypes.addressof(s)
        n = state.n
        # an open road gains at most n_lanes vehicles a step: room for a few dozen steps
        self._allocate(n if self.ring else n + 32 * params.n_lanes)
        for k, name in enumerate(FIELDS):
            self.rows[k][:n] = getattr(state, name)
        s.n = n

    def _allocate(self, cap: int) -> None:
        """A block with room for ``cap`` vehicles; the struct points at it."""
        cap = max(cap, 1)
        size = len(FIELDS) * cap + scratch_size(cap, self.struct.n_cells)
        block = np.empty(size, dtype=np.int64)
        self.block, self.cap = block, cap
        self.rows = [block[k * cap : (k + 1) * cap] for k in range(len(FIELDS))]
        s, base = self.struct, block.ctypes.data
        s.cap = cap
        for k, name in enumerate(FIELDS):
            setattr(s, name, base + 8 * k * cap)
        s.scratch = base + 8 * len(FIELDS) * cap

    @property
    def n(self) -> int:
        """Vehicles now."""
        return self.struct.n

    def reserve(self, extra: int) -> None:
        """Make room for ``extra`` more vehicles (an open road's step needs n_lanes)."""
        n = self.struct.n
        if n + extra <= self.cap:
            return
        rows = [r[:n].copy() for r in self.rows]
        self._allocate(2 * (n + extra))
        for row, values in zip(self.rows, rows, strict=True):
            row[:n] = values

    def run(self, u: np.ndarray, steps: int) -> None:
        """Advance ``steps`` steps with the draws ``u`` (C-contiguous doubles, laid out as
        ca_kernel.c's header says); raise RuntimeError if the kernel refuses the state."""
        err = self._run(self._address, u.ctypes.data, steps)
        if err:
            raise RuntimeError(f"Traffic: compiled automaton: {ERRORS.get(err, err)}")

    def store(self, state: Any) -> None:
        """Write the vehicles, counters and queues into ``state`` (a ``ca.CAState``).

        As ``ca.numpy_step`` does: on a ring the arrays keep their identity except ``vel``,
        which is a new array; on an open road every array is new.
        """
        s, n = self.struct, self.struct.n
        if self.ring:
            for k in (0, 2, 8):  # pos, lane, odo: in place
                getattr(state, FIELDS[k])[:] = self.rows[k][:n]
            state.vel = self.rows[1][:n].copy()
        else:
            for k, name in enumerate(FIELDS):
                setattr(state, name, self.rows[k][:n].copy())
        state.step, state.next_vid, state.n_lane_changes = s.step, s.next_vid, s.n_lane_changes
        state.queue[:2] = s.queue[:]
        state.queue_type[:2] = s.queue_type[:]

    def queue(self, lane: int) -> tuple[int, int]:
        """(vehicles waiting at the entrance of ``lane``, type of the next one or 0)."""
        return self.struct.queue[lane], self.struct.queue_type[lane]

    def set_queue_type(self, lane: int, vtype: int) -> None:
        """The type (1..3) of the next vehicle waiting at the entrance of ``lane``."""
        self.struct.queue_type[lane] = vtype
