"""An .ssp written by orchestrator.ssp runs in two third-party masters: fmpy.ssp and libcosim.

The system is ssp/examples/two_mass.ssd (two Oscillator FMUs) bundled with ``write_ssp``.
Both masters are fixed-step Jacobi schemes: every FMU steps from t to t+h with the inputs
taken from the outputs at t. They differ in two places, both checked here (docs/ssp.md):

- first step: fmpy feeds 0.0 to every input, libcosim the initial outputs (it propagates the
  connections during initialisation);
- bookkeeping: fmpy labels the values after the step t -> t+h with time t (and, adding h to a
  float, takes one step too many); libcosim samples each step k at k*h.

So with all initial outputs zero the two must agree to round-off, and otherwise they differ by
the response to the one-step force missing in fmpy, which the test predicts with an
independent state-space solve of the two masses.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd
from scipy.linalg import expm

from orchestrator.ssp import System, read_system, write_ssd, write_ssp

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "ssp" / "examples" / "two_mass.ssd"

try:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    LIBCOSIM_ERROR = None
except Exception as e:  # pragma: no cover - only where libcosim's shared library cannot load
    LIBCOSIM_ERROR = f"libcosimpy cannot load on this machine: {e}"

needs_libcosim = pytest.mark.skipif(LIBCOSIM_ERROR is not None, reason=str(LIBCOSIM_ERROR))


@pytest.fixture(scope="module")
def two_mass(fmu_builder) -> System:
    system = read_system(SAMPLE)
    fmu = fmu_builder("fmus/examples/Oscillator.py")
    for comp in system.components.values():
        comp.source_path = fmu
    return system


def run_fmpy(ssp: Path, stop: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(times, mass2.x) from fmpy's SSP runner, times relabelled to the end of each step.

    fmpy.ssp reads parameter bindings but does not apply them; it applies only the
    ``parameter_set`` it is given, with names 'component.variable'. We pass it exactly what
    fmpy's own reader found in our archive.
    """
    ssd = read_ssd(str(ssp))  # validates against the SSP 1.0 schema
    ps = ParameterSet(name="bindings")
    for comp in ssd.system.elements:
        for binding in comp.parameterBindings:
            for pset in binding.parameterValues:
                for p in pset.parameters:
                    ps.parameters.append(Parameter(name=f"{comp.name}.{p.name}", value=p.value))
    rows = simulate_ssp(str(ssp), stop_time=stop, step_size=h, parameter_set=ps)
    return rows["time"] + h, rows["mass2.x"]


def run_libcosim(ssp: Path, stop: float, h: float, signals: tuple[str, ...] = ("mass2.x",)) -> dict:
    """{'time': ..., 'step': ..., signal: samples} of steps 1..n from libcosim.

    libcosim takes the step size from the OSP annotation that write_ssp puts in the SSD; its
    times are integer ns. Its time series also holds step 0 (the initial values); we read
    from step 1 because libcosimpy trims a sample for every step number equal to 0.
    """
    n = round(stop / h)
    ex = CosimExecution.from_ssp_file(str(ssp))
    obs = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(obs)
    refs = {}
    for signal in signals:
        element, variable = signal.split(".", 1)
        idx = ex.slave_index_from_instance_name(element)
        vr = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}[variable]
        obs.start_time_series(idx, vr, CosimVariableType.REAL)
        refs[signal] = (idx, vr)
    assert ex.simulate_until(round(stop * 1e9))
    out = {}
    for signal, (idx, vr) in refs.items():
        times, steps, values = obs.time_series_real_samples(idx, vr, from_step=1, sample_count=n)
        out["time"], out["step"] = np.array(times) * 1e-9, np.array(steps)
        out[signal] = np.array(values)
    return out


def mass2_impulse_response(p1: dict, p2: dict, impulse: float, h: float, n: int) -> np.ndarray:
    """x2 at t = h, 2h, ... n*h after an impulse (N·s) on mass2 spread over the first step.

    Independent state-space model of the pair: m1 x1'' + c1 x1' + (k1+kc) x1 - kc x2 = 0,
    m2 x2'' + c2 x2' + (k2+kc) x2 - kc x1 = 0 (kc carried by mass1, as in the sample).
    The impulse is applied at mid-step, which is its centroid for a force held over one step.
    """
    kc = p1["kc"]
    mass = np.diag([p1["m"], p2["m"]])
    stiff = np.array([[p1["k"] + kc, -kc], [-kc, p2["k"] + kc]])
    damp = np.diag([p1["c"], p2["c"]])
    a = np.block(
        [
            [np.zeros((2, 2)), np.eye(2)],
            [-np.linalg.solve(mass, stiff), -np.linalg.solve(mass, damp)],
        ]
    )
    step, half = expm(a * h), expm(a * h / 2)
    z = half @ np.array([0.0, 0.0, 0.0, impulse / p2["m"]])
    out = np.empty(n)
    for i in range(n):
        out[i] = z[1]
        z = step @ z
    return out


# --------------------------------------------------------------------------------------------


def test_fmpy_reads_and_validates_our_archive(two_mass, tmp_path):
    ssp = write_ssp(two_mass, tmp_path / "two_mass.ssp")
    ssd = read_ssd(str(ssp), validate=True)
    names = [e.name for e in ssd.system.elements]
    assert names == ["mass1", "mass2"]
    (binding,) = ssd.system.elements[0].parameterBindings
    assert binding.source == "resources/mass1.ssv"
    values = {p.name: float(p.value) for p in binding.parameterValues[0].parameters}
    assert values == two_mass.components["mass1"].parameters


@needs_libcosim
def test_libcosim_loads_our_archive_and_applies_bindings(two_mass, tmp_path):
    ssp = write_ssp(two_mass, tmp_path / "two_mass.ssp")
    ex = CosimExecution.from_ssp_file(str(ssp))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    assert ex.simulate_until(round(0.01e9))
    for name, comp in two_mass.components.items():
        idx = ex.slave_index_from_instance_name(name)
        refs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
        got = obs.last_real_values(idx, [refs[p] for p in comp.parameters])
        assert got == list(comp.parameters.values())


@needs_libcosim
def test_masters_agree_to_round_off_when_initial_outputs_are_zero(two_mass, tmp_path):
    """mass1 starts at x = 0 with v0 != 0: every output is 0 at t = 0, so fmpy's zero first
    inputs equal libcosim's initial outputs and both run the same Jacobi scheme."""
    system = copy.deepcopy(two_mass)
    system.components["mass1"].parameters.update(x0=0.0, v0=0.5)
    system.stop_time = 2.0
    ssp = write_ssp(system, tmp_path / "zero_start.ssp")
    h, stop = system.step_size, system.stop_time
    n = round(stop / h)
    t_f, x_f = run_fmpy(ssp, stop, h)
    cosim = run_libcosim(ssp, stop, h)
    # the bookkeeping facts this comparison relies on
    assert len(cosim["mass2.x"]) == n and np.array_equal(cosim["step"], np.arange(1, n + 1))
    np.testing.assert_allclose(cosim["time"], h * np.arange(1, n + 1), rtol=0, atol=1e-12)
    assert len(x_f) in (n, n + 1)  # fmpy's float time may take one extra step
    np.testing.assert_allclose(t_f[:n], cosim["time"], rtol=0, atol=1e-9)
    scale = np.abs(cosim["mass2.x"]).max()
    assert scale > 1e-2  # the masses do move
    np.testing.assert_allclose(x_f[:n], cosim["mass2.x"], rtol=0, atol=1e-12 * scale)


@needs_libcosim
def test_two_mass_masters_agree_within_the_startup_impulse(two_mass, tmp_path):
    """The sample as shipped (mass1 starts at x0 > 0): fmpy misses the coupling force
    F_out(0) = kc·x0 on mass2 during the first step. x2 differs between the masters by the
    response to that impulse, -kc·x0·h, predicted here to 2 % of its peak (the O(h) coupling
    error of the perturbation itself is about 0.5 % at h = 1 ms)."""
    ssp = write_ssp(two_mass, tmp_path / "two_mass.ssp")
    h, stop = two_mass.step_size, two_mass.stop_time
    n = round(stop / h)
    _, x_f = run_fmpy(ssp, stop, h)
    x_c = run_libcosim(ssp, stop, h)["mass2.x"]
    p1, p2 = two_mass.components["mass1"].parameters, two_mass.components["mass2"].parameters
    predicted = mass2_impulse_response(p1, p2, -p1["kc"] * p1["x0"] * h, h, n)
    diff = x_f[:n] - x_c
    peak = np.abs(predicted).max()
    assert np.abs(diff - predicted).max() <= 0.02 * peak
    # so the masters agree to within the predicted start-up difference, here about 0.1 % of
    # the amplitude of x2
    assert np.abs(diff).max() <= 1.05 * peak
    assert peak <= 2e-3 * np.abs(x_c).max()


@needs_libcosim
def test_libcosim_applies_our_linear_transformation(two_mass, tmp_path):
    """We write ssc:LinearTransformation where libcosim reads it (fmpy.ssp ignores it): the
    input of mass2 during step k is 2·F_out + 0.25 of mass1 at the end of step k-1."""
    system = copy.deepcopy(two_mass)
    system.connections[0].factor, system.connections[0].offset = 2.0, 0.25  # F_out -> F_in
    ssp = write_ssp(system, tmp_path / "transformed.ssp")
    out = run_libcosim(ssp, 0.05, system.step_size, ("mass1.F_out", "mass2.F_in"))
    f_out, f_in = out["mass1.F_out"], out["mass2.F_in"]
    assert np.abs(f_out).min() > 0.1
    np.testing.assert_allclose(f_in[1:], 2.0 * f_out[:-1] + 0.25, rtol=1e-14)


@needs_libcosim
def test_libcosim_runs_an_ssd_with_sources_up_the_tree(two_mass, tmp_path):
    """An .ssd (not an archive) whose sources go up with '..', laid out like the sample:
    libcosim accepts it (fmpy.ssp opens only .ssp archives)."""
    fmu_dir = tmp_path / "build" / "fmus"
    fmu_dir.mkdir(parents=True)
    fmu = next(iter(two_mass.components.values())).source_path
    (fmu_dir / fmu.name).write_bytes(fmu.read_bytes())
    ssd = tmp_path / "ssp" / "examples" / "two_mass.ssd"
    write_ssd(two_mass, ssd, fmu_dir_rel="../../build/fmus")
    assert read_system(ssd).components["mass1"].source_path == (fmu_dir / fmu.name).resolve()
    ex = CosimExecution.from_ssp_file(str(ssd))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    assert ex.simulate_until(round(0.01e9))
    idx = ex.slave_index_from_instance_name("mass1")
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    assert obs.last_real_values(idx, [refs["kc"]]) == [
        two_mass.components["mass1"].parameters["kc"]
    ]


@needs_libcosim
def test_single_vehicle_system_in_libcosim_matches_our_master(tmp_path):
    """The Yang & Yau sprung mass system (Traffic, QuarterCar, Bridge FMUs) exported as .ssp.

    libcosim (fixed-step Jacobi) against our Gauss-Seidel run and the published 2.407 mm.
    fmpy.ssp cannot run this system: its set_value has no String parameters (the Traffic FMU's
    convoy and the Bridge's supports are Strings), see docs/ssp.md.
    """
    from orchestrator.simulate import simulate
    from orchestrator.studies.systems import yang_yau_system

    system = yang_yau_system().system()
    h, stop = 1e-3, system.stop_time
    ssp = write_ssp(system, tmp_path / "yang_yau.ssp")
    theirs = -np.min(run_libcosim(ssp, stop, h, ("bridge.span[1].w_mid",))["bridge.span[1].w_mid"])
    ours = -np.min(simulate(system, ["bridge.span[1].w_mid"], step=h)["bridge.span[1].w_mid"])
    print(f"max mid-span deflection: libcosim {theirs * 1e3:.4f} mm, ours {ours * 1e3:.4f} mm")
    assert theirs == pytest.approx(ours, rel=2e-3)
    assert theirs == pytest.approx(2.407e-3, rel=5e-3)


@needs_libcosim
def test_our_master_against_libcosim_and_fmpy_on_the_two_mass_archive(two_mass, tmp_path):
    """The same .ssp in our master (Jacobi and Gauss-Seidel), libcosim and fmpy.ssp.

    Semantics (docs/master.md, docs/ssp.md): libcosim and our Jacobi both step every FMU from
    the outputs at t and pass initial outputs on before the first step, but our Jacobi
    re-evaluates mass1's feed-through force at t+h; fmpy.ssp starts from zero inputs.
    Measured: ours vs libcosim 4.8e-5 m, vs fmpy.ssp 6.4e-5 m on a 0.045 m motion.
    """
    from orchestrator.simulate import simulate

    h, stop = 1e-3, 2.0
    ssp = write_ssp(two_mass, tmp_path / "two_mass.ssp")
    lc = run_libcosim(ssp, stop, h)["mass2.x"]
    _, fm = run_fmpy(ssp, stop, h)
    ours = {}
    for algorithm in ("jacobi", "gauss-seidel"):
        run = simulate(two_mass, ["mass2.x"], step=h, stop=stop, algorithm=algorithm)
        ours[algorithm] = run["mass2.x"][1:]
    n = min(len(lc), len(ours["jacobi"]))
    amplitude = np.max(np.abs(ours["jacobi"]))
    spread = np.max(np.abs(ours["jacobi"][:n] - ours["gauss-seidel"][:n]))
    d_lc = np.max(np.abs(ours["jacobi"][:n] - lc[:n]))
    d_fm = np.max(np.abs(ours["jacobi"][: len(fm) - 1] - fm[: min(n, len(fm) - 1)]))
    print(f"ours (Jacobi) vs libcosim {d_lc:.2e} m, vs fmpy.ssp {d_fm:.2e} m; "
          f"GS-Jacobi spread {spread:.2e} m; amplitude {amplitude:.3f} m")  # fmt: skip
    # the three are first-order schemes that differ in start-up and feed-through timing: they
    # agree to the size of the coupling error itself (about 1e-4 m at 1 ms, closed form in
    # tests/system/test_master_two_mass.py), here within 0.2 % of the amplitude
    assert d_lc < 2e-3 * amplitude
    assert d_fm < 5e-3 * amplitude
