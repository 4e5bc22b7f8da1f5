"""The direct get/set table of a VbiSlave: where its array variables live, for the pyshim.

A host's fmi2GetReal/fmi2SetReal reach a pythonfmu FMU as Python lists: pythonfmu builds a
list of the value references, calls ``get_real``, and converts the list it gets back, some
50 ns a value and microseconds a call. Our FMUs keep their array variables in numpy arrays
that never move (``VbiSlave.add_array``), so the pyshim (orchestrator/shim/pyshim.c), which
is the FMU's binary in front of pythonfmu's, can read and write them itself. This module
writes the table it reads and hands it over:

- ``attach(slave)``, in ``VbiSlave.__init__``: when the shim is instantiating this slave, it
  takes the table's address (``vbi_pyshim_register``); in any other host (the in-process
  engine, an FMU without the shim) nothing happens;
- ``DirectIo.enable()``, once the slave is initialised: the table is filled and switched on.

The table (int64 entries; the layout is the shim's ``T_*`` enum): enabled, count, and the
addresses of: each value reference's value (0 for a variable not in an array: a parameter,
a string, a scalar kept as an attribute), its kind (Real, Integer or Boolean storage), its lazy
group's step count (0 if not lazy), the slave's flags (inputs changed, step count: the
``_flags`` of VbiSlave, a list until then, become views of this array), the ``ready`` hook
(feed-through and lazy outputs brought up to date) and the ``inputs_set`` hook. The shim
moves a call only when every value reference in it is in the table with the call's kind;
otherwise pythonfmu does.

``VBI_DIRECT_IO=0`` in the environment leaves every call to pythonfmu (a comparison, or a
host where the table must not be used).
"""

from __future__ import annotations

import _ctypes
import ctypes
import os
from pathlib import Path
from typing import Any

import numpy as np
from pythonfmu.variables import Boolean, Integer, Real

ENVIRONMENT = "VBI_DIRECT_IO"
# the entries of the table, in the order of the shim's T_* enum
(ENABLED, COUNT, ADDRESS, KIND, LAZY, FLAGS, READY, FEEDTHROUGH, INPUTS_SET) = range(9)
KIND_NONE, KIND_REAL, KIND_INTEGER, KIND_BOOLEAN = 0, 1, 2, 3
_KIND_OF_STORAGE = {np.dtype(float): KIND_REAL, np.dtype(np.int64): KIND_INTEGER,
                    np.dtype(bool): KIND_BOOLEAN}  # fmt: skip
_KIND_OF_VARIABLE = {Real: KIND_REAL, Integer: KIND_INTEGER, Boolean: KIND_BOOLEAN}
_KIND_OF_TYPE = {"Real": KIND_REAL, "Integer": KIND_INTEGER, "Boolean": KIND_BOOLEAN}
_HOOK = ctypes.CFUNCTYPE(ctypes.c_int)


def _shim_of(resources: str | None) -> ctypes.CDLL | None:
    """The pyshim of the FMU unpacked around ``resources``, if this process has it loaded."""
    if not resources or not hasattr(os, "RTLD_NOLOAD"):
        return None
    folder = Path(resources).parent / "binaries" / "linux64"
    for binary in sorted(folder.glob("*.so")) if folder.is_dir() else ():
        if binary.name == "pythonfmu-export.so":
            continue
        try:  # RTLD_NOLOAD: only a library already loaded; never load one here
            library = ctypes.CDLL(str(binary), mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
        except OSError:
            continue
        if hasattr(library, "vbi_pyshim_register"):
            return library
        _ctypes.dlclose(library._handle)
    return None


class DirectIo:
    """One slave's table, registered with the shim that is instantiating the slave."""

    def __init__(self, slave: Any) -> None:
        self.slave = slave
        self.table = np.zeros(INPUTS_SET + 1, dtype=np.int64)
        self.kind = np.zeros(0, dtype=np.int8)  # each value reference's kind, once enabled
        self._keep: list[Any] = []  # the arrays and hooks the table points into

    def enable(self) -> None:
        """Fill the table from the slave's declared variables and switch it on.

        The slave's flags and its lazy groups' epochs move from Python lists into arrays the
        shim reads and writes too (the slave goes on indexing views of them)."""
        slave = self.slave
        flags = np.array(slave._flags, dtype=np.int64)
        slave._flags = memoryview(flags)
        cells = []
        for group in slave._lazy_groups:
            cells.append(np.array(group.cell, dtype=np.int64))
            group.cell = memoryview(cells[-1])
        count = max(slave.vars, default=-1) + 1
        address = np.zeros(count, dtype=np.int64)
        kind = np.zeros(count, dtype=np.int8)
        lazy = np.zeros(count, dtype=np.int64)
        for vr, (field, index) in slave._field_of.items():
            values = field.values
            code = _KIND_OF_STORAGE.get(values.dtype, KIND_NONE)
            if code != _KIND_OF_VARIABLE.get(type(slave.vars[vr]), -1):
                continue  # the variable's FMI type is not its storage's: leave it to Python
            address[vr] = values.ctypes.data + index * values.strides[0]
            kind[vr] = code
            if field.lazy is not None:
                lazy[vr] = np.frombuffer(field.lazy.cell, dtype=np.int64).ctypes.data
        ready = _HOOK(slave._direct_ready)
        inputs_set = _HOOK(slave._direct_inputs_set) if slave._has_inputs_set() else None
        self.kind = kind
        self._keep = [address, lazy, ready, inputs_set, flags, cells]
        t = self.table
        t[COUNT] = count
        t[ADDRESS], t[KIND], t[LAZY] = address.ctypes.data, kind.ctypes.data, lazy.ctypes.data
        t[FLAGS] = flags.ctypes.data
        t[READY] = ctypes.cast(ready, ctypes.c_void_p).value
        t[FEEDTHROUGH] = int(slave._has_feedthrough())
        t[INPUTS_SET] = 0 if inputs_set is None else ctypes.cast(inputs_set, ctypes.c_void_p).value
        t[ENABLED] = 1

    def covers(self, vrs: list[int], fmi_type: str) -> bool:
        """Whether the shim moves a get or set of ``vrs`` of ``fmi_type`` ("Real", ...)
        itself (no pythonfmu)."""
        kind, kinds = _KIND_OF_TYPE.get(fmi_type, -1), self.kind
        return bool(self.table[ENABLED]) and all(vr < kinds.size and kinds[vr] == kind
                                                 for vr in vrs)  # fmt: skip


def in_this_process(slave: Any) -> DirectIo:
    """A table for ``slave``, run by a host in this process (orchestrator/inprocess.py) that
    calls the shim's direct get/set on it from C: enabled, as with the shim, once the slave
    is initialised."""
    slave._direct = DirectIo(slave)
    return slave._direct


def attach(slave: Any) -> DirectIo | None:
    """Register ``slave``'s table with the pyshim instantiating it; None where there is none."""
    if os.environ.get(ENVIRONMENT, "1") == "0":
        return None
    shim = _shim_of(slave.resources)
    if shim is None:
        return None
    direct = DirectIo(slave)
    register = shim.vbi_pyshim_register
    register.argtypes, register.restype = [ctypes.c_void_p], ctypes.c_int
    taken = register(direct.table.ctypes.data)
    _ctypes.dlclose(shim._handle)  # the host's own handle keeps the shim loaded
    return direct if taken else None
