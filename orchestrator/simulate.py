"""One call from a system to its recorded arrays: build it, run it through the master, keep them.

``simulate(system, record)`` takes a composed system (``orchestrator.compose.SystemBuilder``,
whose FMUs it builds) or one read from an SSD (``orchestrator.ssp.System``), runs it with the
Gauss-Seidel master (``orchestrator.master``) from its experiment's step and stop time unless
told otherwise, and returns a ``Run``: the sample times, the recorded variables by name, and
``stack("bridge.span[{}].w_mid")`` for an indexed family as one (n, n_t) array. Use it wherever
a program wants numbers from a system in memory; ``vbi run`` writes files instead
(``orchestrator.record.Recorder``).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from orchestrator.compose import SystemBuilder
from orchestrator.errors import VbiError
from orchestrator.master import CoSimulation, MasterOptions
from orchestrator.record import MemoryRecorder
from orchestrator.ssp import System


@dataclass(frozen=True)
class Run:
    """What a run recorded: ``times`` (n_t,) s, ``data`` {instance.variable: (n_t,) array};
    ``seconds`` the wall time spent in each instance (its steps, inputs set, outputs read);
    ``status`` "ok", or "terminated" when an FMU ended the simulation before the stop time."""

    times: np.ndarray
    data: dict[str, np.ndarray]
    steps: int
    wall_time_s: float
    seconds: dict[str, float] = field(default_factory=dict)
    status: str = "ok"

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    def stack(self, family: str) -> np.ndarray:
        """(n, n_t): the variables ``family.format(1)``, ``family.format(2)``, ... recorded.

        ``family`` has ``{}`` where the 1-based index goes, e.g. ``"bridge.span[{}].w_mid"``.
        """
        head, _, tail = family.partition("{}")
        found = (re.fullmatch(re.escape(head) + r"(\d+)" + re.escape(tail), k) for k in self.data)
        n = max((int(m.group(1)) for m in found if m), default=0)
        if n == 0:
            raise VbiError(f"simulate: no recorded variable is {family.format('k')}")
        return np.vstack([self.data[family.format(k)] for k in range(1, n + 1)])


def simulate(
    system: SystemBuilder | System,
    record: Sequence[str],
    *,
    step: float | None = None,
    stop: float | None = None,
    **options: Any,
) -> Run:
    """Run ``system`` and return the variables matching the ``record`` patterns.

    ``step`` and ``stop`` default to the system's experiment; further keywords are
    ``orchestrator.master.MasterOptions`` (``algorithm``, ``extrapolation``, ...).
    """
    if isinstance(system, SystemBuilder):
        system = system.system()
    master = MasterOptions(
        step=system.step_size if step is None else step,
        stop=system.stop_time if stop is None else stop,
        **options,
    )
    recorder = MemoryRecorder()
    stats = CoSimulation(system, master).run(list(record), recorder)
    return Run(np.array(recorder.times), recorder.data, stats["steps"], stats["wall_time_s"],
               stats["seconds_per_instance"], stats["status"])  # fmt: skip
