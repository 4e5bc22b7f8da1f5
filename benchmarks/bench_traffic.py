"""Speed of the traffic component: CA steps per second and the cost of one FMU step.

1. The automaton alone on the paper's road (1005 + 350 + 1005 m, 315 cells, two lanes) at
   rho = 0.30 with the default rules (lane changes, next-nearest braking): one ``ca.step`` per
   call and many steps in one ``ca.run`` (compiled), and the numpy reference.
2. The physics model (smoothing + 100 slots) per communication step of 1 ms.
3. The built Traffic FMU with 100 slots (20 heavy, 30 light, 50 car) through fmpy: one
   ``doStep`` of 1 ms alone, and with the reads a master makes each step (x, v, y, active of
   every slot).

Times are CPU time of this process (``time.process_time``: the machine is shared; the FMU runs
in it through fmpy). Prints a table and writes benchmarks/results/traffic.txt. It asserts
nothing.

    .venv/bin/python benchmarks/bench_traffic.py [--steps 5000]
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from results_file import publish  # noqa: E402

from fmus.traffic import ca  # noqa: E402
from fmus.traffic.model import TrafficConfig, TrafficModel  # noqa: E402
from orchestrator.build import build_fmu  # noqa: E402

OUT = REPO / "benchmarks" / "results" / "traffic.txt"
SLOTS = {"n_slots_heavy": 20, "n_slots_light": 30, "n_slots_car": 50}


def bench_ca(steps: int, compiled: bool) -> tuple[float, float, int]:
    """(ca.step calls per second, steps per second within one ca.run, vehicles)."""
    cfg = TrafficConfig(occupancy=0.30)
    params = cfg.ca_params()
    rng = np.random.default_rng(1)
    state = ca.init_ring(params, cfg.occupancy, rng)
    ca.run(state, params, rng, 500, compiled)
    t0 = time.process_time()
    for _ in range(steps):
        ca.step(state, params, rng, compiled)
    single = steps / (time.process_time() - t0)
    t0 = time.process_time()
    ca.run(state, params, rng, steps, compiled)
    return single, steps / (time.process_time() - t0), state.n


def bench_model(steps: int, dt: float = 1e-3) -> float:
    cfg = TrafficConfig(occupancy=0.30, warmup_factor=1.0, zone_start=-500.0, zone_end=850.0)
    model = TrafficModel(cfg, tuple(SLOTS.values()))
    t0 = time.process_time()
    for k in range(1, steps + 1):
        model.advance(k * dt)
    return (time.process_time() - t0) / steps


def bench_fmu(steps: int, dt: float = 1e-3) -> tuple[float, float, float]:
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_fmu(REPO / "fmus/traffic/Traffic.py", Path(tmp), SLOTS).path
        md = read_model_description(str(fmu))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        slave = FMU2Slave(
            guid=md.guid,
            unzipDirectory=extract(str(fmu), unzipdir=str(Path(tmp) / "x")),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="traffic",
        )
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        # a 1350 m zone keeps most of the 100 slots busy (at most 19/28/47 in 600 s)
        slave.setReal([vr["occupancy"], vr["warmup_factor"]], [0.30, 1.0])
        slave.setReal([vr["zone_start"], vr["zone_end"]], [-500.0, 850.0])
        t0 = time.process_time()
        slave.exitInitializationMode()
        t_init = time.process_time() - t0
        n = sum(SLOTS.values())
        reals = [vr[f"slot[{k}].{f}"] for f in ("x", "v", "y") for k in range(1, n + 1)]
        bools = [vr[f"slot[{k}].active"] for k in range(1, n + 1)]
        t = 0.0
        t0 = time.process_time()
        for _ in range(steps):
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
            t += dt
        step_only = (time.process_time() - t0) / steps
        t0 = time.process_time()
        for _ in range(steps):
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
            slave.getReal(reals)
            slave.getBoolean(bools)
            t += dt
        with_io = (time.process_time() - t0) / steps
        slave.terminate()
        slave.freeInstance()
    return step_only, with_io, t_init


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000)
    args = ap.parse_args()
    ca_rate, run_rate, n_veh = bench_ca(args.steps, compiled=True)
    numpy_rate, _, _ = bench_ca(args.steps, compiled=False)
    model_step = bench_model(args.steps)
    fmu_step, fmu_io, t_init = bench_fmu(args.steps)
    lines = [
        "Traffic component benchmark",
        f"machine: {platform.machine()}, python {platform.python_version()}; CPU time",
        "",
        f"CA, 2 lanes x 315 cells (2362.5 m), rho = 0.30 ({n_veh} vehicles):",
        f"  {ca_rate:10.0f} CA steps per second ({1e6 / ca_rate:.1f} us per ca.step call)",
        f"  {run_rate:10.0f} CA steps per second within one ca.run ({1e6 / run_rate:.1f} us)",
        f"  {numpy_rate:10.0f} CA steps per second, numpy reference ({1e6 / numpy_rate:.1f} us)",
        "",
        "one communication step of 1 ms, 100 slots (20/30/50), zone -500 .. 850 m:",
        f"  physics model (smoothing + slots)     {model_step * 1e6:8.1f} us",
        f"  FMU doStep through fmpy               {fmu_step * 1e6:8.1f} us",
        f"  FMU doStep + get x, v, y, active      {fmu_io * 1e6:8.1f} us",
        f"  FMU exitInitializationMode (warm-up 630 steps)  {t_init * 1e3:.0f} ms",
    ]
    publish(lines, OUT)


if __name__ == "__main__":
    main()
