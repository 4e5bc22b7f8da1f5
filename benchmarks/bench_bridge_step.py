"""Cost of one Bridge FMU step with 400 active slots and the modes below 30 Hz.

The 5-span bridge (default parameters, 56 modes below 30 Hz, 1074 DOFs) carries 400 wheel loads
at random positions on both lanes. The cost of one communication step is measured three ways,
each the best of several repeats (the machine is shared):

- physics: ``BridgeModel.step`` alone, and its parts timed one by one (loads, modal force,
  static correction, reading the outputs; the Newmark update itself is a few vector
  operations on 56 numbers), so the parts add up to the whole only roughly;
- FMU: the built FMU through the orchestrator's batched fmpy calls: set 1600 inputs, doStep,
  get 1600 slot outputs and the span and support outputs (what a master does every step);
- the difference is the Python/FMI call overhead (ctypes, pythonfmu's C-to-Python crossing,
  list conversions).

Prints a table and writes benchmarks/results/bridge_step.txt. It asserts nothing.

    .venv/bin/python benchmarks/bench_bridge_step.py [--slots 400] [--steps 300]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from results_file import publish  # noqa: E402

from fmus.bridge.model import BridgeModel, point_operator  # noqa: E402
from orchestrator.build import build_fmu  # noqa: E402
from orchestrator.fmu import FmuDescription, FmuInstance  # noqa: E402

OUT = REPO / "benchmarks" / "results" / "bridge_step.txt"
DT = 1e-3


def traffic(n: int, seed: int = 1) -> tuple[np.ndarray, ...]:
    """n wheel loads on the deck: lanes at y = -1.875 / +1.875, wheels 0.9 m either side."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 350.0, n)
    y = rng.choice([-1.875, 1.875], n) + rng.choice([-0.9, 0.9], n)
    Fz = rng.uniform(5e3, 6e4, n)
    Fy = rng.normal(0.0, 300.0, n)
    return x, y, Fz, Fy


def best(func, repeats: int = 5, number: int = 100) -> float:
    """Best mean wall time of ``func`` over ``repeats`` runs of ``number`` calls, in us."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            func()
        times.append((time.perf_counter() - t0) / number)
    return min(times) * 1e6


def physics_costs(n: int, steps: int) -> dict[str, float]:
    model = BridgeModel.from_params()
    x, y, Fz, Fy = traffic(n)
    state = {"i": 0}

    def step() -> None:
        state["i"] += 1
        model.step(x + 0.03 * (state["i"] % 100), y, Fz, Fy, DT)

    costs = {"physics step (total)": best(step, number=steps)}
    op = point_operator(model.node_x, x, y)
    F = op.loads(Fz, Fy, model.n_dof)
    f = model._phi.T @ F
    costs["  input checks + shape functions + F"] = best(lambda: model._load(x, y, Fz, Fy))
    costs["    of which shape functions"] = best(lambda: point_operator(model.node_x, x, y))
    costs["  modal force Phi^T F"] = best(lambda: model._phi.T @ F)
    costs["  static correction (banded solve)"] = best(lambda: model._correction(F, f))
    costs["  outputs (slots, spans, reactions)"] = best(lambda: model._response(op))
    costs["modes kept"] = len(model.modes.freq_hz)
    costs["DOFs"] = model.n_dof
    return costs


def fmu_costs(n: int, steps: int) -> dict[str, float]:
    with tempfile.TemporaryDirectory(prefix="bench_bridge_") as tmp:
        fmu = build_fmu(REPO / "fmus" / "bridge" / "Bridge.py", tmp, {"n_slots": n}).path
        inst = FmuInstance("bridge", FmuDescription(fmu))
        inst.setup(0.0, None)
        inst.exit_initialization()
        fields_in = [f"slot[{k}].{f}" for f in ("x", "y", "Fz", "Fy") for k in range(1, n + 1)]
        fields_out = [f"slot[{k}].{f}" for f in ("w", "dwdt", "dwdx", "v") for k in range(1, n + 1)]
        fields_out += [f"span[{j}].{f}" for f in ("w_mid", "v_mid", "a_mid", "w_mid_static")
                       for j in range(1, 6)]  # fmt: skip
        fields_out += [f"support[{s}].Rz" for s in range(1, 7)]
        ((b_in, _),) = inst.batch(fields_in).values()
        ((b_out, _),) = inst.batch(fields_out).values()
        x, y, Fz, Fy = traffic(n)
        values = np.concatenate([x, y, Fz, Fy])
        t = {"now": 0.0}

        def set_inputs() -> None:
            values[:n] = x + 0.03 * ((t["now"] / DT) % 100)
            inst.set(b_in, values)

        def do_step() -> None:
            inst.do_step(t["now"], DT)
            t["now"] += DT

        def get_outputs() -> None:
            inst.get(b_out)

        def full() -> None:
            set_inputs()
            do_step()
            get_outputs()

        costs = {"FMU step: set + doStep + get": best(full, number=steps)}
        costs["  set 4n inputs"] = best(set_inputs, number=steps)
        costs["  doStep"] = best(do_step, number=steps)
        costs["  get 4n + 26 outputs"] = best(get_outputs, number=steps)
        inst.terminate_and_free()
    return costs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--slots", type=int, default=400)
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    phys = physics_costs(args.slots, args.steps)
    fmu = fmu_costs(args.slots, args.steps)
    total, arithmetic = fmu["FMU step: set + doStep + get"], phys["physics step (total)"]
    lines = [
        f"bridge step benchmark: 5-span bridge, {args.slots} active slots, "
        f"{phys['modes kept']} modes below 30 Hz, {phys['DOFs']} DOFs, dt = {DT:g} s",
        "best of 5 repeats; wall time per call (us)",
        "",
    ]
    for key, value in list(phys.items())[:-2] + list(fmu.items()):
        lines.append(f"{key:40s} {value:10.1f}")
    lines += [
        "",
        f"{'arithmetic (physics step)':40s} {arithmetic:10.1f}  ({arithmetic / total:.0%})",
        f"{'Python/FMI call overhead':40s} {total - arithmetic:10.1f}  "
        f"({(total - arithmetic) / total:.0%})",
        f"{'  per slot':40s} {(total - arithmetic) / args.slots:10.3f}",
    ]
    publish(lines, OUT)


if __name__ == "__main__":
    main()
