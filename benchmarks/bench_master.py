"""The master's own cost: whole `vbi run` processes against fmpy; per step against other masters.

1. Whole processes, side by side, 100,000 steps of 1 ms each:
   - one C-coded FMU (tests/exchange/c_fmus/OscillatorC, compiled here): ``vbi run`` (its
     results.csv, results.parquet, summary and manifest) against a Python process calling
     fmpy's ``simulate_fmu`` (which records every output in memory), and the same followed by
     fmpy's ``write_csv``;
   - the two-mass system of two pythonfmu FMUs (ssp/examples/two_mass.ssd): ``vbi run``
     against a plain fmpy loop over the same two FMUs (setReal, doStep, getReal per FMU per
     step, the outputs kept in a list);
2. per step inside one process: a chain of N Oscillator FMUs (N = 2, 10) through our master,
   fmpy.ssp and libcosim on the same .ssp archive;
3. the peak memory of a recorded 10 s and 100 s run (recording streams to disk).

Prints a table and writes benchmarks/results/master.txt; asserts nothing.

    .venv/bin/python benchmarks/bench_master.py [--steps 100000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from results_file import publish  # noqa: E402

from orchestrator.build import build_fmu  # noqa: E402
from orchestrator.master import CoSimulation, MasterOptions  # noqa: E402
from orchestrator.record import MemoryRecorder  # noqa: E402
from orchestrator.ssp import Component, Connection, Connector, System, write_ssd, write_ssp  # noqa: E402
from tests.exchange.c_tools import build_c_fmu  # noqa: E402

OUT = REPO / "benchmarks" / "results" / "master.txt"
PYTHON = sys.executable
VBI = str(Path(PYTHON).with_name("vbi"))

FMPY_SIMULATE = """
import sys
from fmpy import simulate_fmu
from fmpy.util import write_csv
result = simulate_fmu(sys.argv[1], stop_time=float(sys.argv[2]), step_size=1e-3,
                      output_interval=1e-3, fmi_type="CoSimulation",
                      start_values={"x0": 0.1, "k": 10.0, "c": 0.1})
if sys.argv[3] == "csv":
    write_csv(sys.argv[4], result)
"""

FMPY_LOOP = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path, steps = sys.argv[1], int(sys.argv[2])
md = read_model_description(path)
vr = {v.name: v.valueReference for v in md.modelVariables}
unzipped = extract(path)
masses = []
for name, params in (("mass1", {"m": 1.0, "k": 10.0, "c": 0.1, "kc": 5.0, "x0": 0.1}),
                     ("mass2", {"m": 2.0, "k": 20.0, "c": 0.2})):
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([vr[k] for k in params], list(params.values()))
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    masses.append(fmu)
m1, m2 = masses
out1 = [vr["x"], vr["v"], vr["F_out"]]
out2 = [vr["x"], vr["v"]]
x1, v1, f = m1.getReal(out1)
x2, v2 = m2.getReal(out2)
rows = []
h = 1e-3
for k in range(steps):
    t = k * h
    m1.setReal([vr["x_in"]], [x2])
    m1.doStep(t, h)
    x1, v1, f = m1.getReal(out1)
    m2.setReal([vr["F_in"]], [f])
    m2.doStep(t, h)
    x2, v2 = m2.getReal(out2)
    rows.append((t + h, x1, v1, f, x2, v2))
for fmu in masses:
    fmu.terminate()
    fmu.freeInstance()
"""


def single_c_fmu_ssd(fmu: Path, folder: Path) -> Path:
    """An SSD holding one OscillatorC, all outputs recorded by vbi run's default."""
    connectors = [
        Connector("x", "output", "Real", "m"),
        Connector("v", "output", "Real", "m/s"),
        Connector("F_out", "output", "Real", "N"),
    ]
    params = {"x0": 0.1, "k": 10.0, "c": 0.1}
    system = System(
        "oscillator_c", {"osc": Component("osc", str(fmu), fmu, connectors, params)}, [],
        0.0, 1.0, 1e-3,
    )  # fmt: skip
    path = folder / "oscillator_c.ssd"
    write_ssd(system, path, fmu_dir_rel=None)
    return path


def wall(cmd: list[str], repeat: int) -> float:
    """Best wall time of ``repeat`` runs of a whole process, s."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        best = min(best, time.perf_counter() - t0)
    return best


def whole_processes(steps: int, repeat: int, tmp: Path) -> list[str]:
    stop = f"{steps * 1e-3:g}"
    c_fmu = build_c_fmu("OscillatorC")
    ssd = single_c_fmu_ssd(c_fmu, tmp)
    oscillator = build_fmu(REPO / "fmus/examples/Oscillator.py").path
    two_mass = REPO / "ssp/examples/two_mass.ssd"
    runs = {
        "vbi run, one C FMU": [VBI, "run", str(ssd), "--stop", stop, "--no-progress",
                               "--out", str(tmp / "c")],
        "fmpy simulate_fmu, one C FMU": [PYTHON, "-c", FMPY_SIMULATE, str(c_fmu), stop, "-"],
        "fmpy simulate_fmu + write_csv, one C FMU": [
            PYTHON, "-c", FMPY_SIMULATE, str(c_fmu), stop, "csv", str(tmp / "fmpy.csv")],
        "vbi run, two pythonfmu FMUs": [VBI, "run", str(two_mass), "--stop", stop,
                                        "--no-progress", "--out", str(tmp / "two")],
        "plain fmpy loop, two pythonfmu FMUs": [PYTHON, "-c", FMPY_LOOP, str(oscillator),
                                                str(steps)],
    }  # fmt: skip
    times = {label: wall(cmd, repeat) for label, cmd in runs.items()}
    lines = [f"1. whole processes, {steps} steps of 1 ms, best of {repeat} (s, and per step)"]
    for label, t in times.items():
        lines.append(f"   {label:<44} {t:7.2f} s  {t / steps * 1e6:7.1f} us/step")
    c_ratio = times["vbi run, one C FMU"] / times["fmpy simulate_fmu, one C FMU"]
    c_csv = times["vbi run, one C FMU"] / times["fmpy simulate_fmu + write_csv, one C FMU"]
    py_ratio = times["vbi run, two pythonfmu FMUs"] / times["plain fmpy loop, two pythonfmu FMUs"]
    lines += [
        f"   ratio vbi run / simulate_fmu (C FMU):              {c_ratio:5.2f}",
        f"   ratio vbi run / simulate_fmu + write_csv (C FMU):  {c_csv:5.2f}",
        f"   ratio vbi run / plain fmpy loop (pythonfmu FMUs):  {py_ratio:5.2f}",
    ]
    return lines


def chain(n: int, fmu: Path) -> System:
    """N oscillators; mass i carries the spring to mass i+1 (force/displacement coupling)."""
    comps, conns = {}, []
    for i in range(n):
        name = f"m{i + 1}"
        connectors = [
            Connector("x", "output", "Real", "m"),
            Connector("F_out", "output", "Real", "N"),
            Connector("x_in", "input", "Real", "m"),
            Connector("F_in", "input", "Real", "N"),
        ]
        kc = 5.0 if i < n - 1 else 0.0
        params = {"m": 1.0, "k": 10.0, "c": 0.1, "kc": kc, "x0": 0.1 if i == 0 else 0.0}
        comps[name] = Component(name, fmu.name, fmu, connectors, params)
        if i < n - 1:
            conns.append(Connection(name, "F_out", f"m{i + 2}", "F_in"))
            conns.append(Connection(f"m{i + 2}", "x", name, "x_in"))
    return System(f"chain{n}", comps, conns, 0.0, 1.0, 1e-3)


def per_step(steps: int, tmp: Path) -> list[str]:
    from fmpy.ssp.simulation import simulate_ssp
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    fmu = build_fmu(REPO / "fmus/examples/Oscillator.py").path
    lines = [f"2. per step in one process, {steps} steps (us per step)"]
    lines.append(f"   {'FMUs':>5} {'ours':>9} {'in-process':>11} {'fmpy.ssp':>9} {'libcosim':>9}")
    for n in (2, 10):
        system = chain(n, fmu)
        ssp = write_ssp(system, tmp / f"chain{n}.ssp")
        row = []
        for engine in ("fmi", "in-process"):
            sim = CoSimulation(system, MasterOptions(step=1e-3, stop=steps * 1e-3, engine=engine))
            t0 = time.perf_counter()
            sim.run([f"m{n}.x"], MemoryRecorder())
            row.append((time.perf_counter() - t0) / steps)
        t0 = time.perf_counter()
        simulate_ssp(str(ssp), stop_time=steps * 1e-3, step_size=1e-3)
        row.append((time.perf_counter() - t0) / steps)
        ex = CosimExecution.from_ssp_file(str(ssp))
        t0 = time.perf_counter()
        ex.simulate_until(round(steps * 1e-3 * 1e9))
        row.append((time.perf_counter() - t0) / steps)
        lines.append(f"   {n:>5} " + " ".join(f"{x * 1e6:>9.1f}  " for x in row))
    return lines


def peak_memory_of_long_run(seconds: float) -> str:
    """Peak RSS of a child process running the 2-mass sample for ``seconds`` with recording."""
    code = (
        "import resource, sys; sys.path.insert(0, {!r})\n"
        "from orchestrator.cli import run_system\n"
        "import tempfile\n"
        "d = tempfile.mkdtemp()\n"
        "run_system({!r}, d, stop={!r}, record=['mass*'])\n"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n"
    ).format(str(REPO), str(REPO / "ssp/examples/two_mass.ssd"), seconds)
    out = subprocess.run([PYTHON, "-c", code], capture_output=True, text=True, check=True)
    return out.stdout.strip().splitlines()[-1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--chain-steps", type=int, default=5000)
    args = parser.parse_args()
    lines = ["master benchmark (this machine; other masters in the same run)", ""]
    with tempfile.TemporaryDirectory() as tmp:
        lines += whole_processes(args.steps, args.repeat, Path(tmp)) + [""]
        lines += per_step(args.chain_steps, Path(tmp)) + [""]
    for seconds in (10.0, 100.0):
        kib = peak_memory_of_long_run(seconds)
        lines.append(
            f"3. peak RSS of a recorded 2-mass run of {seconds:g} s "
            f"({seconds / 1e-3:.0f} steps, 6 variables every step): {int(kib) / 1024:.1f} MiB"
        )
    publish(lines, OUT)


if __name__ == "__main__":
    main()
