"""A whole SSP system as one FMU (``orchestrator.export``), run in fmpy and in the C host.

The two-mass benchmark (ssp/examples/two_mass.ssd, two pythonfmu Oscillators) is packed into a
single FMI 2.0 co-simulation FMU, as a Simulink or Modelica user would drop it in. Its run in
fmpy and in c_host/fmu_host.c is compared with our master's run of the same system and with
the closed-form solution.
"""

from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from c_tools import build_c_host, gcc
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from test_foreign_fmus import exact_x2

from fmus.examples.oscillator_model import MassSpringDamper
from orchestrator.errors import VbiError
from orchestrator.export import export_fmu
from orchestrator.simulate import simulate
from orchestrator.ssp import read_system

REPO_ROOT = Path(__file__).resolve().parents[2]

SSD = REPO_ROOT / "ssp" / "examples" / "two_mass.ssd"
STEP, STOP = 1e-3, 2.0


@pytest.fixture(scope="module")
def system(fmu_builder):
    sys_ = read_system(SSD)
    path = fmu_builder("fmus/examples/Oscillator.py")
    for comp in sys_.components.values():
        comp.source_path = path
    return sys_


@pytest.fixture(scope="module")
def container(system, tmp_path_factory):
    return export_fmu(system, tmp_path_factory.mktemp("export") / "two_mass.fmu", step=STEP)


def master_run(system, algorithm):
    run = simulate(system, ["mass2.x"], step=STEP, stop=STOP, algorithm=algorithm)
    return run.times, run["mass2.x"]


def test_exported_fmu_is_valid_and_exposes_the_system(container):
    assert validate_fmu(str(container)) == []
    md = read_model_description(str(container))
    names = {v.name: v for v in md.modelVariables}
    assert md.coSimulation.modelIdentifier == "container_fmu"
    assert names["mass1.kc"].causality == "parameter" and float(names["mass1.kc"].start) == 5.0
    assert names["mass2.x"].causality == "output"
    assert names["mass1.F_in"].causality == "input"  # not fed by a connection
    assert "mass2.F_in" not in names  # fed by mass1.F_out inside


def container_scheme(system, n_steps):
    """The container's coupling, solved with the Oscillator physics: the independent reference.

    Measured from its FMI call log: the container steps every FMU, then passes outputs to
    inputs in connection order (mass1.F_out is read before mass1.x_in is updated); during
    initialisation it passes the values from before exitInitializationMode (x = 0).
    """
    p = {n: {k: float(v) for k, v in c.parameters.items()} for n, c in system.components.items()}
    m1 = MassSpringDamper(*(p["mass1"][k] for k in ("m", "k", "c", "kc", "x0", "v0")))
    m2 = MassSpringDamper(*(p["mass2"][k] for k in ("m", "k", "c", "kc", "x0", "v0")))
    f_in2, x_in1 = 0.0, 0.0
    x2 = [m2.state[0]]
    for _ in range(n_steps):
        m1.step(STEP, 0.0, x_in1)
        m2.step(STEP, f_in2, 0.0)
        f_in2 = m1.coupling_force(x_in1)
        x_in1 = m2.state[0]
        x2.append(m2.state[0])
    return np.array(x2)


def test_exported_fmu_in_fmpy_matches_the_coupling_it_implements(system, container):
    result = simulate_fmu(str(container), stop_time=STOP, step_size=STEP, output_interval=STEP,
                          output=["mass2.x"])  # fmt: skip
    times, jacobi = master_run(system, "jacobi")
    np.testing.assert_allclose(result["time"], times, atol=1e-9)
    x2 = result["mass2.x"]
    reference = container_scheme(system, len(times) - 1)
    exact = exact_x2(times, system)
    d_ref = np.max(np.abs(x2 - reference))
    d_master = np.max(np.abs(x2 - jacobi))
    d_exact = np.max(np.abs(x2 - exact))
    print(f"container in fmpy: vs its scheme {d_ref:.2e} m, vs our Jacobi master "
          f"{d_master:.2e} m, vs exact {d_exact:.2e} m (0.1 m amplitude)")  # fmt: skip
    assert d_ref < 1e-12
    # both are first-order couplings of the same system: they differ by O(h)
    assert d_master < 2e-4
    assert d_exact < 5e-4


def test_exported_fmu_in_the_c_host_matches_our_master(system, container, tmp_path):
    try:
        gcc()
    except FileNotFoundError:  # pragma: no cover
        pytest.skip("gcc is needed to compile the C host")
    md = read_model_description(str(container))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with zipfile.ZipFile(container) as zf:
        zf.extractall(tmp_path)
    done = subprocess.run(
        [str(build_c_host()), str(tmp_path), "container_fmu", md.guid, repr(STOP), repr(STEP),
         "-o", str(vr["mass2.x"])],
        capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"}, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    table = np.array([[float(x) for x in line.split(",")] for line in done.stdout.split()])
    result = simulate_fmu(str(container), stop_time=STOP, step_size=STEP, output_interval=STEP,
                          output=["mass2.x"])  # fmt: skip
    np.testing.assert_allclose(table[:, 0], result["time"], atol=1e-9)
    diff = np.max(np.abs(table[:, 1] - result["mass2.x"]))
    print(f"container in the C host vs in fmpy: max |dx2| = {diff:.2e} m")
    assert diff < 1e-12
    times, jacobi = master_run(system, "jacobi")
    assert np.max(np.abs(table[:, 1] - jacobi)) < 2e-4


def test_export_refuses_a_connection_with_a_factor(system, tmp_path):
    system.connections[0].factor = 2.0
    try:
        with pytest.raises(VbiError, match="factor/offset"):
            export_fmu(system, tmp_path / "x.fmu", step=STEP)
    finally:
        system.connections[0].factor = 1.0
