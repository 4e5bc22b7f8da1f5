"""One BLAS thread for the small matrix functions a step calls now and then.

Some steps call a dense matrix function once in a while: a truck's propagators (scipy
``expm`` of a 108 x 108 block, whenever its speed reaches a new grid point). OpenBLAS runs
such a product on all its threads, and those threads then spin, waiting for the next call,
for a long while (about 0.1 s): a fleet of trucks on a busy bridge reaches a new grid point
every few steps, so the spinning never stops. Measured on the fleet path (ρ = 0.30, 5 ms,
2 cores): a worker thread took as much CPU as the simulation itself, and the simulation's
own thread ran 3x slower beside it (benchmarks/results/floor.txt tells the effect now).

``single_thread()`` runs a block with one BLAS thread in the calling thread
(``openblas_set_num_threads_local`` of every OpenBLAS loaded in this process: numpy's and
scipy's ship their own), then restores what was set: nothing changes for the host process
around an FMU. Where no OpenBLAS is loaded (another BLAS, another platform) it does nothing.
"""

from __future__ import annotations

import ctypes
import sys
from collections.abc import Iterator
from contextlib import contextmanager

_SETTERS: list | None = None


def _setters() -> list:
    """``openblas_set_num_threads_local`` of each OpenBLAS library mapped into this process."""
    global _SETTERS
    if _SETTERS is None:
        _SETTERS = []
        paths: set[str] = set()
        if sys.platform.startswith("linux"):
            try:
                with open("/proc/self/maps") as maps:
                    paths = {line.split()[-1] for line in maps if "openblas" in line.lower()}
            except OSError:
                paths = set()
        for path in sorted(paths):
            try:
                func = ctypes.CDLL(path).openblas_set_num_threads_local
            except (OSError, AttributeError):
                continue
            func.argtypes, func.restype = [ctypes.c_int], ctypes.c_int
            _SETTERS.append(func)
    return _SETTERS


@contextmanager
def single_thread() -> Iterator[None]:
    """Run the block with one BLAS thread (in this thread), then restore the thread counts."""
    setters = _setters()
    before = [set_threads(1) for set_threads in setters]  # each returns the count it replaced
    try:
        yield
    finally:
        for set_threads, count in zip(setters, before, strict=True):
            set_threads(count)
