"""The headline figures: how much faster than real time the project's runs are.

Each figure is the least costly of ``--repeats`` runs, the repeats going round all the figures
in turn (a shared machine's noise only ever adds time, and comes in spells), timed in CPU
seconds of this process (``time.process_time``: what the run costs, whatever else the shared
machine is doing) and in wall seconds; the real-time factor is the simulated time over the CPU
time of the steps (instantiation apart, reported beside). Side by side in one process:

1. one Truck18 crossing the 5-span bridge with 100 m of approach on a class-C road at 1 ms,
   fully coupled through the FMUs (``ssp/examples/truck_crossing.ssd``,
   ``orchestrator.studies.examples``): through FMI (target >= 10x real time), with the in-process
   engine (``MasterOptions(engine="in-process")``, target >= 50x), and the monolithic solve
   of the same equations in one plain loop over the same physics objects (no master, no
   adapter, no FMI: the reference); the deck deflections of each beside the FMI run's;
2. busy traffic (CA, rho = 0.30), fully coupled at 1 ms: one FMU per vehicle (target >= 1x),
   a few simulated seconds (``--busy-seconds``);
3. the same traffic at 5 ms with every vehicle in the WheelLoads FMU (target >= 25x),
   ``--fleet-seconds`` of it: on the fleet path (the deck fed back to the vehicles, the
   study's path) and on the edwl path (one-way equivalent dynamic wheel loads: no feedback);
4. one study case (``orchestrator.studies.cases.run_case``: year 20, alpha = 5 %, rho = 0.15,
   replicate 0 of the study's seed; 40 s of traffic on the fleet path; target <= 2 s wall on
   one worker) through the FMI calls (the study's default engine) and in-process: the first
   call of the process (it may build the case's FMU variants; once) and again (a worker's later
   cases; the least of the repeats).

Prints the table and writes benchmarks/results/headline.txt (and headline.json); asserts
nothing. About twenty seconds a repeat on the 2-core machine:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_headline.py
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fmus.vehicles.contact import VehicleInputs  # noqa: E402
from orchestrator.master import CoSimulation, MasterOptions, _Block  # noqa: E402
from orchestrator.record import MemoryRecorder  # noqa: E402
from orchestrator.studies.cases import ENGINE, road_parameters, run_case  # noqa: E402
from orchestrator.studies.examples import truck_crossing_system  # noqa: E402
from orchestrator.studies.grid import CaseSpec, StudyGrid  # noqa: E402
from orchestrator.studies.systems import traffic_record_patterns, traffic_system  # noqa: E402

OUT = REPO / "benchmarks" / "results" / "headline.txt"
SPANS = "bridge.span[{}].w_mid"


class Timed:
    """CPU and wall seconds of a block."""

    def __enter__(self) -> Timed:
        self.cpu0, self.wall0 = time.process_time(), time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self.cpu = time.process_time() - self.cpu0
        self.wall = time.perf_counter() - self.wall0


def through_master(builder: Any, engine: str, record: list[str]) -> dict[str, Any]:
    """One run of a system through our master: set-up and steps timed apart."""
    system = builder.system()
    options = MasterOptions(step=system.step_size, stop=system.stop_time, engine=engine)
    with Timed() as setup:
        sim = CoSimulation(system, options)
        sim.instantiate()
    recorder = MemoryRecorder()
    recorded = sim.match(record)
    recorder.start([f"{i}.{v}" for i, v in recorded], [None] * len(recorded))
    block = _Block(sim, recorded, recorder)
    n = int(round((options.stop - options.start) / options.step))
    try:
        with Timed() as steps:
            block.sample()
            for _ in range(n):
                sim.step()
                block.sample()
            block.flush()
    finally:
        sim.close()
    return {"simulated": n * options.step, "setup": setup, "steps": steps,
            "data": recorder.data, "seconds": dict(sim.seconds)}  # fmt: skip


# ----------------------------------------------------------------------------- the monolith
def monolithic_truck_crossing(builder: Any) -> dict[str, Any]:
    """The truck crossing solved in one loop: the physics objects the FMUs build (taken from
    in-process instances after initialisation, so the same parameters and the same t = 0),
    stepped in the Gauss-Seidel order of the co-simulation with the same input timing —
    traffic to t + h, the truck over [t, t + h] on the road and deck of t, the road at the
    wheels at t + h, the bridge under the wheel loads of t + h, read at the wheels."""
    system = builder.system()
    h = system.step_size
    sim = CoSimulation(system, MasterOptions(step=h, stop=system.stop_time, engine="in-process"))
    with Timed() as setup:
        sim.instantiate()
    slaves = {name: node.instance.slave for name, node in sim.nodes.items()}
    traffic = slaves["traffic"].model
    truck = slaves["vehicle1"].model
    road, bridge = slaves["road"].model, slaves["bridge"].model
    n = truck.n_wheels
    # the truck's input and output arrays, laid out as its kernel's structs
    inputs = slaves["vehicle1"]._in.copy()  # x, v, y, road r, dr/dx, deck w, dw/dt, dw/dx, v
    outputs = np.zeros(slaves["vehicle1"]._out.size)
    call = truck.kernel.bind(inputs, outputs)
    struct, ref = call.struct, call.ref
    road_rows = [inputs[3 + k * n : 3 + (k + 1) * n] for k in range(2)]
    deck_rows = [inputs[3 + k * n : 3 + (k + 1) * n] for k in range(2, 6)]
    wheel_x, wheel_y, fz, fy = (outputs[k * n : (k + 1) * n] for k in range(4))
    # the road queried at the wheels, the bridge loaded and read there (its own arrays)
    points = np.zeros((2, n))
    evaluate = road.bind_points(points[0], points[1], road_rows[0], road_rows[1])
    loads, deck = np.zeros((4, n)), np.zeros((4, n))
    advance, read = bridge.bind(loads, (loads[0], loads[1], *deck))
    steps = int(round(system.stop_time / h))
    w_mid, wheel_fz = np.zeros((steps + 1, bridge.n_spans)), np.zeros((steps + 1, n))
    w_mid[0], wheel_fz[0] = bridge.w_mid, slaves["vehicle1"].fz
    with Timed() as timed:
        for k in range(steps):
            traffic.advance((k + 1) * h)
            inputs[0], inputs[1], inputs[2] = traffic.x[0], traffic.v[0], traffic.y[0]
            if k == 0:  # the adapter places a vehicle again until its first step
                truck.activate(VehicleInputs(*inputs[:3], *(inputs[3 + j * n : 3 + (j + 1) * n]
                                                            for j in range(6))))  # fmt: skip
            truck.kernel.use(h, inputs[1])
            struct.age = struct.x_age = 0.0
            struct.active = 1
            if call.step(ref):
                raise RuntimeError("monolith: an input is not finite")
            struct.age = h  # the surface of t carried to t + h, x already at t + h
            call.forces(ref)
            points[0], points[1] = wheel_x, wheel_y
            evaluate()
            loads[0], loads[1], loads[2], loads[3] = wheel_x, wheel_y, fz, fy
            advance(h)
            read()
            for row, values in zip(deck_rows, deck, strict=True):
                row[:] = values
            w_mid[k + 1], wheel_fz[k + 1] = bridge.w_mid, fz
    sim.close()
    data = {SPANS.format(j + 1): w_mid[:, j] for j in range(w_mid.shape[1])}
    data.update({f"vehicle1.wheel[{j + 1}].Fz": wheel_fz[:, j] for j in range(n)})
    return {"simulated": steps * h, "setup": setup, "steps": timed, "data": data, "seconds": {}}


# ----------------------------------------------------------------------------- the table
HEAD = (f"{'run':<48} {'sim s':>6} {'CPU s':>7} {'wall s':>7} {'xRT CPU':>8} {'xRT wall':>8} "
        f"{'set-up':>6} {'target':>7} {'met':>4}")  # fmt: skip


def figure(label: str, run: dict[str, Any], target: float | None) -> dict[str, Any]:
    """One row's numbers: the real-time factors over the steps' CPU and wall seconds; a
    target is met on the CPU factor (what the run costs, whatever else the machine does)."""
    sim, steps = run["simulated"], run["steps"]
    return {"run": label, "simulated_s": sim, "cpu_s": steps.cpu, "wall_s": steps.wall,
            "rt_cpu": sim / steps.cpu, "rt_wall": sim / steps.wall,
            "setup_cpu_s": run["setup"].cpu, "target_rt": target,
            "met": None if target is None else sim / steps.cpu >= target}  # fmt: skip


def row(f: dict[str, Any]) -> str:
    target = "-" if f["target_rt"] is None else f">={f['target_rt']:g}x"
    met = "-" if f["met"] is None else ("yes" if f["met"] else "no")
    return (f"{f['run']:<48} {f['simulated_s']:6.1f} {f['cpu_s']:7.2f} {f['wall_s']:7.2f} "
            f"{f['rt_cpu']:7.2f}x {f['rt_wall']:7.2f}x {f['setup_cpu_s']:6.2f} {target:>7} "
            f"{met:>4}")  # fmt: skip


def per_instance(seconds: dict[str, float]) -> str:
    """``traffic 0.50, vehicle* (12) 3.10, ...``: the vehicles' instances summed (one FMU per
    vehicle makes a long list)."""
    groups: dict[str, list[float]] = {}
    for name, value in seconds.items():
        stem = name.rstrip("0123456789")
        groups.setdefault(stem + "*" if stem != name else name, []).append(value)
    return ", ".join(f"{n}{f' ({len(v)})' if len(v) > 1 else ''} {sum(v):.2f}"
                     for n, v in groups.items())  # fmt: skip


def deflection_difference(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> float:
    """max |w_a - w_b| / max |w_b| over the spans' recorded w_mid."""
    keys = [k for k in b if k.endswith("w_mid")]
    scale = max(float(np.abs(b[k]).max()) for k in keys)
    return max(float(np.abs(a[k] - b[k]).max()) for k in keys) / scale


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--busy-seconds",
        type=float,
        default=5.0,
        help="simulated s of the coupled busy traffic (1 ms steps)",
    )
    parser.add_argument(
        "--fleet-seconds",
        type=float,
        default=40.0,
        help="simulated s of the busy traffic at 5 ms (fleet and edwl paths)",
    )
    parser.add_argument("--repeats", type=int, default=3, help="runs of each figure")
    parser.add_argument(
        "--skip-monolith",
        action="store_true",
        help="leave out the monolithic reference of the truck crossing",
    )
    args = parser.parse_args()  # fmt: skip
    lines: list[str] = []
    figures: list[dict[str, Any]] = []

    def show(text: str) -> None:
        lines.append(text)
        print(text, flush=True)

    def add(label: str, run: dict[str, Any], target: float | None) -> None:
        figures.append(figure(label, run, target))
        show(row(figures[-1]))
        if run["seconds"]:  # where the steps' time goes: each instance's calls
            figures[-1]["wall_s_per_instance"] = run["seconds"]
            show(f"{'':<4}wall s per instance: {per_instance(run['seconds'])}")

    show("headline figures, side by side in one process: each the least costly of its runs")
    show(
        "xRT = simulated s / s of the steps (CPU: this process's CPU time; wall: elapsed); "
        "set-up = instantiation, CPU s; a target is met on xRT CPU"
    )
    show(
        f"command: .venv/bin/python benchmarks/bench_headline.py --busy-seconds "
        f"{args.busy_seconds:g} --fleet-seconds {args.fleet_seconds:g} --repeats {args.repeats}"
        + (" --skip-monolith" if args.skip_monolith else "")
    )
    show(
        f"shortened runs: busy traffic coupled {args.busy_seconds:g} s and at 5 ms "
        f"{args.fleet_seconds:g} s of simulated time (a study case runs 40 s)"
    )
    show("")
    show(HEAD)
    spans = [SPANS.format("*")]
    truck = truck_crossing_system()
    road = {**road_parameters(11), "year": 10.0, "alpha": 0.03}
    busy = {"rho": 0.30, "seed": 3, "road": road}
    coupled = traffic_system("busy_coupled", path="coupled", stop=args.busy_seconds, step=1e-3,
                             **busy)  # fmt: skip
    fleet = traffic_system("busy_fleet", path="fleet", stop=args.fleet_seconds, step=5e-3,
                           **busy)  # fmt: skip
    edwl = traffic_system("busy_edwl", path="edwl", stop=args.fleet_seconds, step=5e-3,
                          **busy)  # fmt: skip
    # (label, one run, target), in the table's order
    runs: list[tuple[str, Callable[[], dict[str, Any]], float | None]] = [
        ("truck crossing, class C, 1 ms: FMUs (fmi)",
         lambda: through_master(truck, "fmi", spans), 10.0),
        ("truck crossing, class C, 1 ms: in-process",
         lambda: through_master(truck, "in-process", spans), 50.0),
    ]  # fmt: skip
    if not args.skip_monolith:
        runs.append(("truck crossing, class C, 1 ms: monolithic (ref.)",
                     lambda: monolithic_truck_crossing(truck), None))  # fmt: skip
    for engine, target in (("fmi", 1.0), ("in-process", None)):
        runs.append((f"busy rho 0.30, path coupled, 1 ms: {engine}",
                     lambda e=engine: through_master(coupled, e, traffic_record_patterns()),
                     target))  # fmt: skip
    for (path, system), engine in itertools.product((("fleet", fleet), ("edwl", edwl)),
                                                    ("fmi", "in-process")):  # fmt: skip
        runs.append((f"busy rho 0.30, path {path}, 5 ms: {engine}",
                     lambda s=system, e=engine: through_master(s, e, traffic_record_patterns()),
                     25.0))  # fmt: skip
    # the repeats go round every figure in turn: a slow spell of the shared machine costs one
    # run of several figures, not every run of one
    best: dict[str, dict[str, Any]] = {}
    for _ in range(args.repeats):
        for label, run, _ in runs:
            result = run()
            if label not in best or result["steps"].cpu < best[label]["steps"].cpu:
                best[label] = result
    for label, _, target in runs:
        add(label, best[label], target)
    fmi = best[runs[0][0]]["data"]
    compared = {"in-process": runs[1][0]}
    if not args.skip_monolith:
        compared["monolithic"] = runs[2][0]
    differences = [f"{name} {deflection_difference(best[label]['data'], fmi):.1e}"
                   for name, label in compared.items()]  # fmt: skip
    show(f"{'':<4}deck deflections, max |w - w_fmi| / max |w_fmi|: {', '.join(differences)}")

    show("")
    show(f"{'study case (run_case, 40 s of traffic)':<58} {'CPU s':>7} {'wall s':>7} "
         f"{'target':>7} {'met':>4}")  # fmt: skip
    engines = ("fmi", "in-process")
    times: dict[tuple[str, str], list[Timed]] = {}
    for k in range(1 + args.repeats):  # the first call of each engine once, then the repeats
        for engine in engines:
            options = {} if engine == ENGINE else {"engine": engine}
            spec = CaseSpec(year=20, alpha=0.05, rho=0.15, seed=0, options=options,
                            study_seed=StudyGrid().study_seed)  # fmt: skip
            with tempfile.TemporaryDirectory() as workdir, Timed() as timed:
                run_case(spec, Path(workdir))
            times.setdefault((engine, "first call" if k == 0 else "again"), []).append(timed)
    for (engine, call), timed in times.items():
        case = min(timed, key=lambda t: t.wall)
        met = case.wall <= 2.0
        label = f"year 20, α 5 %, ρ 0.15, rep. 0, {engine}: {call}"
        show(f"{label:<58} {case.cpu:7.2f} {case.wall:7.2f} {'<=2 s':>7} "
             f"{'yes' if met else 'no':>4}")  # fmt: skip
        figures.append({"run": f"study case {spec.case_id} {engine}: {call}",
                        "cpu_s": case.cpu, "wall_s": case.wall, "target_wall_s": 2.0,
                        "met": met})  # fmt: skip
    show("(a case's whole wall time: set-up, 40 s of traffic on the fleet path at 5 ms, summary)")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text("\n".join(lines) + "\n")
    OUT.with_suffix(".json").write_text(json.dumps(figures, indent=1) + "\n")


if __name__ == "__main__":
    main()
