"""Slots: which vehicle model (one FMU instance per slot) plays which traffic vehicle.

This file owns the slot table of the Traffic FMU. Slots are numbered 0..N-1 here (1..N in the
FMU's variable names): first the heavy-truck slots, then light trucks, then cars, a fixed count
of each (structural parameters). A vehicle gets the lowest free slot of its type when it enters
the modelled zone and keeps it until it leaves (or, on the ring, until it starts a new lap). A
slot that was let go stays inactive through the next update before another vehicle may take it,
so the vehicle model on that slot always sees ``active`` false between two vehicles.
"""

from __future__ import annotations

import numpy as np

TYPE_LABEL = {1: "heavy-truck", 2: "light-truck", 3: "car"}
STRUCT_KEY = {1: "n_slots_heavy", 2: "n_slots_light", 3: "n_slots_car"}


class SlotTable:
    """Assign vehicles to typed slots; see the module docstring.

    Parameters
    ----------
    n_slots : tuple of 3 int
        Slots for heavy trucks, light trucks and cars (each >= 0).
    """

    def __init__(self, n_slots: tuple[int, int, int]) -> None:
        if any(int(n) < 0 for n in n_slots):
            raise ValueError(f"Traffic: slot counts {tuple(n_slots)} must be >= 0")
        self.n_slots = tuple(int(n) for n in n_slots)
        self.slot_type = np.repeat(np.array([1, 2, 3], dtype=np.int64), self.n_slots)
        n = int(self.slot_type.size)
        self.holder = np.full(n, -1, dtype=np.int64)  # vid holding the slot, -1: free
        self.lap = np.zeros(n, dtype=np.int64)
        self.cooling = np.zeros(n, dtype=bool)  # let go in the last update: not yet free

    @property
    def n(self) -> int:
        return int(self.slot_type.size)

    def shortage(self, vtype: int, in_zone: int, cooling: int, t: float) -> ValueError:
        """The error of a type ``vtype`` that has no free slot at time t (s), with ``in_zone``
        such vehicles in the zone and ``cooling`` of its slots let go in this update."""
        needed = in_zone + cooling  # slots let go now are free only from the next update
        key = STRUCT_KEY[vtype]
        return ValueError(
            f"Traffic: needs {needed} {TYPE_LABEL[vtype]} slots at t = {t:.3f} s "
            f"({in_zone} such vehicles in the modelled zone) but {key} = "
            f"{self.n_slots[vtype - 1]}; build the FMU with {key} >= {needed} "
            "(or shorten the zone)"
        )

    def update(
        self, vid: np.ndarray, vtype: np.ndarray, lap: np.ndarray, in_zone: np.ndarray, t: float
    ) -> np.ndarray:
        """Update the holders; return, per slot, the index into ``vid`` of its vehicle or -1.

        ``vid`` must be sorted ascending. Raises ValueError if a type runs out of slots.
        """
        self.cooling[:] = False
        held = self.holder >= 0
        index = np.full(self.n, -1, dtype=np.int64)
        if held.any():
            j = np.searchsorted(vid, self.holder[held])
            j_ok = np.minimum(j, max(vid.size - 1, 0))
            if vid.size:
                found = (j < vid.size) & (vid[j_ok] == self.holder[held])
            else:
                found = np.zeros(j.size, dtype=bool)
            keep = found.copy()
            keep[found] = in_zone[j_ok[found]] & (lap[j_ok[found]] == self.lap[held][found])
            slots = np.flatnonzero(held)
            index[slots[keep]] = j_ok[keep]
            gone = slots[~keep]
            self.holder[gone] = -1
            self.cooling[gone] = True
        has_slot = np.zeros(vid.size, dtype=bool)
        has_slot[index[index >= 0]] = True
        for i in np.flatnonzero(in_zone & ~has_slot):
            t_i = int(vtype[i])
            free = np.flatnonzero((self.slot_type == t_i) & (self.holder < 0) & ~self.cooling)
            if free.size == 0:
                in_zone_t = int(np.sum(in_zone & (vtype == t_i)))
                cooling_t = int(np.sum(self.cooling & (self.slot_type == t_i)))
                raise self.shortage(t_i, in_zone_t, cooling_t, t)
            k = int(free[0])
            self.holder[k] = vid[i]
            self.lap[k] = lap[i]
            index[k] = i
        return index
