"""The WheelLoads step split into its compiled arithmetic and the rest, on the fleet path.

For the two fleet systems of bench_floor.py (busy CA traffic at rho = 0.30, and a hundred
trucks on the deck), stepped by our master's in-process engine at 5 ms over bench_floor's
measured window: the CPU time of the C fleet kernel's step call alone (``fleet_step``: every
vehicle's sub-steps, on the road and the deck) beside the WheelLoads instance's whole step
(``CoSimulation.seconds``, its clock pointed at ``time.thread_time``: its inputs set, its
step, its outputs read). What the arithmetic
alone costs is a lower bound of any WheelLoads step: set it beside bench_floor's floor of the
same FMU to see how close to the floor a step can come. Least of ``--repeats`` runs of
``--steps`` steps. Prints the table and writes benchmarks/results/fleet_arithmetic.txt; asserts
nothing.

    .venv/bin/python benchmarks/bench_fleet_arithmetic.py [--steps 400] [--repeats 3]
"""

from __future__ import annotations

import argparse
import sys
import time
import types
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench_floor import systems  # noqa: E402
from results_file import publish  # noqa: E402

import fmus.wheelloads.fleet_kernel as fleet_kernel  # noqa: E402
import orchestrator.master as master_module  # noqa: E402
from orchestrator.master import CoSimulation, MasterOptions  # noqa: E402

OUT = REPO / "benchmarks" / "results" / "fleet_arithmetic.txt"
KERNEL_SECONDS = [0.0]  # CPU s spent in fleet_step calls, counted by the wrapper below


def count_kernel_time() -> None:
    """Wrap every FleetKernel's C step call made from now on with a CPU-time counter."""
    made = fleet_kernel.FleetKernel.__init__

    def init(self: Any, fleet: Any) -> None:
        made(self, fleet)
        if self.available:
            step = self._step

            def timed(*args: Any) -> int:
                started = time.thread_time()
                status = step(*args)
                KERNEL_SECONDS[0] += time.thread_time() - started
                return status

            self._step = timed

    fleet_kernel.FleetKernel.__init__ = init


def measure(builder: Any, start: float, steps: int) -> tuple[float, float]:
    """(C kernel, WheelLoads instance) CPU s per step over ``steps`` steps from ``start``."""
    system = builder.system()
    h = system.step_size
    options = MasterOptions(step=h, stop=system.stop_time, engine="in-process")
    sim = CoSimulation(system, options)
    try:
        sim.instantiate()
        for _ in range(int(round(start / h))):
            sim.step()
        KERNEL_SECONDS[0], before = 0.0, sim.seconds["wheelloads"]
        for _ in range(steps):
            sim.step()
        return KERNEL_SECONDS[0] / steps, (sim.seconds["wheelloads"] - before) / steps
    finally:
        sim.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    count_kernel_time()
    # the master's per-instance seconds in CPU time of the thread, as the kernel's counter
    master_module.wallclock = types.SimpleNamespace(perf_counter=time.thread_time)
    lines = [
        "WheelLoads on the fleet path at 5 ms, in-process: its C fleet kernel alone beside the "
        "instance's whole step",
        f"CPU us per communication step, least of {args.repeats} runs of {args.steps} steps",
        f"command: .venv/bin/python benchmarks/bench_fleet_arithmetic.py --steps {args.steps} "
        f"--repeats {args.repeats}",
        "",
        f"{'system':<78} {'C kernel':>9} {'instance':>9} {'share':>6}",
    ]
    for label, builder, start, _ in systems():
        if "fleet path" not in label:
            continue
        runs = [measure(builder, start, args.steps) for _ in range(args.repeats)]
        kernel, instance = min(r[0] for r in runs), min(r[1] for r in runs)
        lines.append(f"{label:<78} {kernel * 1e6:9.0f} {instance * 1e6:9.0f} "
                     f"{kernel / instance:6.2f}")  # fmt: skip
    publish(lines, OUT)


if __name__ == "__main__":
    main()
