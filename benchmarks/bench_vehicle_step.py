"""Wall time per communication step of the vehicle FMUs through fmpy, alone and 50 together.

For each of QuarterCar, Truck18 and MovingLoad: one active instance on a rough road, stepped
at 1 ms with its inputs set and its wheel outputs read every step, as a master would; and the
physics alone (no FMI) for comparison. Then 50 instances in one process in the paper's mix
(0.2 heavy trucks, 0.3 light trucks, 0.5 cars: 10 Truck18 + 40 QuarterCar), all stepped each
communication step. Prints a table and writes benchmarks/results/vehicle_step.txt. It asserts
nothing.

    .venv/bin/python benchmarks/bench_vehicle_step.py [--steps 1000]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from results_file import publish  # noqa: E402

from fmus.vehicles.contact import VehicleInputs  # noqa: E402
from fmus.vehicles.moving_load import MovingLoadModel  # noqa: E402
from fmus.vehicles.quarter_car import QuarterCarModel, QuarterCarParams  # noqa: E402
from fmus.vehicles.truck18_model import Truck18Model, Truck18Params  # noqa: E402
from orchestrator.build import build_fmu  # noqa: E402

OUT = REPO / "benchmarks" / "results" / "vehicle_step.txt"
DT = 1e-3
V = 20.0
FIELDS = ("road_r", "road_drdx", "deck_w", "deck_dwdt", "deck_dwdx", "deck_v")


def road(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A few-component rough road (elevation, slope) at positions x."""
    n = np.array([0.05, 0.13, 0.4, 1.1])
    a = np.array([4e-3, 2e-3, 8e-4, 2e-4])
    arg = 2 * np.pi * np.multiply.outer(x, n)
    return (a * np.sin(arg)).sum(-1), (a * 2 * np.pi * n * np.cos(arg)).sum(-1)


class Instance:
    """One FMU instance with its value references prepared for per-step get/set."""

    def __init__(self, fmu: Path, unzipped: str, name: str) -> None:
        md = read_model_description(str(fmu))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        self.n = sum(1 for k in vr if k.endswith(".Fz"))
        self.slave = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipped,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        wheels = range(1, self.n + 1)
        self.vr_in = [vr["x"], vr["v"]] + [vr[f"wheel[{i}].{f}"] for f in FIELDS for i in wheels]
        self.vr_out = [vr[f"wheel[{i}].{f}"] for f in ("x", "y", "Fz", "Fy", "Fx") for i in wheels]
        self.slave.setReal([vr["v"]], [V])
        self.slave.setBoolean([vr["active"]], [True])
        self.offsets = np.array([0.0, 0.0, 4.85, 4.85])[: self.n] if self.n == 4 else np.zeros(1)
        self.x0 = -float(np.random.default_rng(len(name)).uniform(0, 200))

    def step(self, t: float) -> None:
        x = self.x0 + V * t
        r, drdx = road(x - self.offsets)
        zeros = [0.0] * (4 * self.n)
        self.slave.setReal(self.vr_in, [x, V, *r.tolist(), *drdx.tolist(), *zeros])
        self.slave.getReal(self.vr_out)
        self.slave.doStep(currentCommunicationPoint=t, communicationStepSize=DT)

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


def time_instances(instances: list[Instance], steps: int) -> float:
    t0 = time.perf_counter()
    for k in range(steps):
        for inst in instances:
            inst.step(k * DT)
    return (time.perf_counter() - t0) / steps


def time_physics(model, steps: int) -> float:
    inputs = VehicleInputs.flat(model.n_wheels, v=V)
    model.activate(inputs)
    t0 = time.perf_counter()
    for k in range(steps):
        inputs.x = V * k * DT
        inputs.road_r[:], inputs.road_drdx[:] = road(inputs.x - model.wheel_offsets)
        model.contact_forces(inputs)
        model.step(DT, inputs)
    return (time.perf_counter() - t0) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000)
    steps = parser.parse_args().steps
    with tempfile.TemporaryDirectory(prefix="vbi_bench_") as tmp:
        build_dir = Path(tmp) / "fmus"
        fmus = {
            name: build_fmu(REPO / "fmus" / "vehicles" / f"{name}.py", build_dir).path
            for name in ("QuarterCar", "Truck18", "MovingLoad")
        }
        unzipped = {k: extract(str(p), unzipdir=str(Path(tmp) / k)) for k, p in fmus.items()}
        physics = {
            "QuarterCar": QuarterCarModel(QuarterCarParams()),
            "Truck18": Truck18Model(Truck18Params()),
            "MovingLoad": MovingLoadModel([1e5], [0.0]),
        }
        rows = []
        for name in fmus:
            inst = Instance(fmus[name], unzipped[name], name)
            per_step = time_instances([inst], steps)
            inst.free()
            rows.append((name, per_step, time_physics(physics[name], steps)))
        fleet = [Instance(fmus["Truck18"], unzipped["Truck18"], f"truck{i}") for i in range(10)]
        fleet += [Instance(fmus["QuarterCar"], unzipped["QuarterCar"], f"car{i}")
                  for i in range(40)]  # fmt: skip
        fleet_steps = max(50, steps // 10)
        per_fleet_step = time_instances(fleet, fleet_steps)
        for inst in fleet:
            inst.free()
    lines = [
        f"vehicle FMU benchmark: 1 ms steps, inputs set and wheel outputs read every step "
        f"({os.cpu_count()} cores, shared machine)",
        "",
        f"{'FMU':<12}{'FMI step (us)':>15}{'physics step (us)':>19}{'steps/s':>10}",
    ]
    for name, fmi, phys in rows:
        lines.append(f"{name:<12}{fmi * 1e6:>15.1f}{phys * 1e6:>19.1f}{1 / fmi:>10.0f}")
    lines += [
        "",
        f"50 instances (10 Truck18 + 40 QuarterCar), {fleet_steps} steps: "
        f"{per_fleet_step * 1e3:.2f} ms per communication step "
        f"({per_fleet_step / 1e-3:.1f} x slower than real time at 1 ms)",
    ]
    publish(lines, OUT)


if __name__ == "__main__":
    main()
