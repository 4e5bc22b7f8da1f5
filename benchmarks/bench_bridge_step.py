"""Cost of one Bridge step against the mesh: the default FE mesh and one twice as fine.

The bridge steps in reduced coordinates only (modal coordinates and a precomputed residual
flexibility read where it is needed), so its step must not grow with the mesh. For the
5-span bridge with the default element size (2 m) and half of it (1 m), and 4, 40 and 400
moving wheel loads on both lanes, this measures in CPU time (least of alternating repeats,
both meshes side by side in one process):

- physics: the step and the read under the loads as the Bridge FMU calls them
  (``BridgeModel.bind``: the compiled kernel when it is available);
- FMU: the built Bridge FMU through the orchestrator (set 4n inputs, doStep, get the 4n slot
  outputs and the span and support outputs), ``element_size`` set as a parameter.

Prints the table with the ratio fine / default and writes benchmarks/results/bridge_step.txt.
It asserts nothing.

    .venv/bin/python benchmarks/bench_bridge_step.py [--slots 4,40,400] [--steps 400]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from results_file import publish  # noqa: E402

from fmus.bridge.model import BridgeModel  # noqa: E402
from orchestrator.build import build_fmu  # noqa: E402
from orchestrator.fmu import FmuDescription, FmuInstance  # noqa: E402

OUT = REPO / "benchmarks" / "results" / "bridge_step.txt"
DT = 1e-3
MESHES = {"default (2 m)": 2.0, "twice as fine (1 m)": 1.0}


def traffic(n: int, seed: int = 1) -> tuple[np.ndarray, ...]:
    """n wheel loads on the deck: lanes at y = -1.875 / +1.875, wheels 0.9 m either side."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 350.0, n)
    y = rng.choice([-1.875, 1.875], n) + rng.choice([-0.9, 0.9], n)
    return x, y, rng.uniform(5e3, 6e4, n), rng.normal(0.0, 300.0, n)


def physics_step(element_size: float, n: int) -> tuple[Callable[[], None], int, int]:
    """One step (loads moved 3 cm, advance, read under the loads) and the model's sizes."""
    model = BridgeModel.from_params(element_size=element_size)
    x, y, fz, fy = traffic(n)
    loads = np.ascontiguousarray(np.vstack([x, y, fz, fy]))
    reads = (loads[0], loads[1], *(np.zeros(n) for _ in range(4)))
    advance, read = model.bind(loads, reads)

    def step() -> None:
        loads[0] += 0.03
        loads[0][loads[0] > 350.0] -= 350.0
        advance(DT)
        read()

    step.model = model  # the kernel points into the model's arrays: keep it alive
    return step, len(model.modes.freq_hz), model.n_dof


def fmu_step(element_size: float, n: int, folder: str) -> tuple[Callable[[], None], Callable]:
    """set + doStep + get of the Bridge FMU with ``n`` slots; and its closing call."""
    fmu = build_fmu(REPO / "fmus" / "bridge" / "Bridge.py", folder, {"n_slots": n}).path
    inst = FmuInstance("bridge", FmuDescription(fmu))
    inst.set_start_value("element_size", element_size)
    inst.setup(0.0, None)
    inst.exit_initialization()
    names_in = [f"slot[{k}].{f}" for f in ("x", "y", "Fz", "Fy") for k in range(1, n + 1)]
    names_out = [f"slot[{k}].{f}" for f in ("w", "dwdt", "dwdx", "v") for k in range(1, n + 1)]
    names_out += [f"span[{j}].{f}" for f in ("w_mid", "v_mid", "a_mid", "w_mid_static")
                  for j in range(1, 6)]  # fmt: skip
    names_out += [f"support[{s}].Rz" for s in range(1, 7)]
    ((b_in, _),) = inst.batch(names_in).values()
    ((b_out, _),) = inst.batch(names_out).values()
    values = np.concatenate(traffic(n))
    clock = {"t": 0.0}

    def step() -> None:
        values[:n] = (values[:n] + 0.03) % 350.0
        inst.set(b_in, values)
        inst.do_step(clock["t"], DT)
        clock["t"] += DT
        inst.get(b_out)

    return step, inst.terminate_and_free


def least_cpu_us(steps: dict[str, Callable[[], None]], number: int, repeats: int = 5) -> dict:
    """Least CPU time per call (us) of each function, the functions taken in turn per repeat
    (a busy moment of the machine then touches all of them alike)."""
    best = {k: float("inf") for k in steps}
    for _ in range(repeats):
        for key, func in steps.items():
            t0 = time.thread_time()
            for _ in range(number):
                func()
            best[key] = min(best[key], (time.thread_time() - t0) / number * 1e6)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--slots", default="4,40,400", help="numbers of loads, comma-separated")
    parser.add_argument("--steps", type=int, default=400, help="steps per repeat")
    args = parser.parse_args()
    slots = [int(s) for s in args.slots.split(",")]
    lines = [
        "Bridge step against the mesh: the 5-span bridge, modes below 30 Hz, dt = 1 ms",
        f"CPU us per step, least of 5 alternating repeats of {args.steps} steps",
        "",
        f"{'loads':>5}  {'what':<8} "
        + "".join(f"{m:>22}" for m in MESHES)
        + f"{'fine/default':>14}",
    ]
    sizes = {}
    with tempfile.TemporaryDirectory(prefix="bench_bridge_") as folder:
        for n in slots:
            physics, fmu, closers = {}, {}, []
            for label, size in MESHES.items():
                physics[label], modes, dofs = physics_step(size, n)
                sizes[label] = (modes, dofs)
                fmu[label], close = fmu_step(size, n, folder)
                closers.append(close)
            for what, steps in (("physics", physics), ("FMU", fmu)):
                cost = least_cpu_us(steps, args.steps)
                a, b = cost.values()
                lines.append(f"{n:>5}  {what:<8} {a:22.1f}{b:22.1f}{b / a:14.2f}")
            for close in closers:
                close()
    meshes = "; ".join(f"{k}: {m} modes, {d} DOFs" for k, (m, d) in sizes.items())
    lines += ["", f"meshes: {meshes}"]
    lines.append("target: the finer mesh costs at most 10 % more per step (ratio <= 1.10)")
    publish(lines, OUT)


if __name__ == "__main__":
    main()
