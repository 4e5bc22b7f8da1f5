"""The master against the closed-form two-mass oscillator: coupling error and its order.

Each Oscillator FMU integrates exactly with held inputs, so the difference to the exact solution
of the coupled 4-state system is the coupling error of the master alone.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from orchestrator.master import CoSimulation, MasterOptions
from orchestrator.simulate import simulate
from orchestrator.ssp import read_system

REPO_ROOT = Path(__file__).resolve().parents[2]

SSD = REPO_ROOT / "ssp" / "examples" / "two_mass.ssd"
STOP = 2.0


def exact_x2(times: np.ndarray, p1: dict, p2: dict) -> np.ndarray:
    """Displacement of mass 2 from the exact solution of the coupled linear system."""
    m = np.diag([p1["m"], p2["m"]])
    kc = p1["kc"]
    k = np.array([[p1["k"] + kc, -kc], [-kc, p2["k"] + kc]])
    c = np.diag([p1["c"], p2["c"]])
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(m, k), -np.linalg.solve(m, c)]])
    z0 = np.array([p1["x0"], p2["x0"], p1["v0"], p2["v0"]])
    return np.array([(expm(a * t) @ z0)[1] for t in times])


@pytest.fixture(scope="module")
def system(fmu_builder):
    path = fmu_builder("fmus/examples/Oscillator.py")
    sys_ = read_system(SSD)
    for comp in sys_.components.values():
        comp.source_path = path
    return sys_


def coupling_error(system, step: float, **options) -> float:
    run = simulate(system, ["mass2.x"], step=step, stop=STOP, **options)
    p1 = {k: float(v) for k, v in system.components["mass1"].parameters.items()}
    p2 = {k: float(v) for k, v in system.components["mass2"].parameters.items()}
    return float(np.max(np.abs(run["mass2.x"] - exact_x2(run.times, p1, p2))))


@pytest.mark.parametrize(
    "options, order",
    [
        ({"algorithm": "gauss-seidel"}, 1),
        ({"algorithm": "jacobi"}, 1),
        ({"algorithm": "gauss-seidel", "extrapolation": "linear"}, 2),
        ({"algorithm": "jacobi", "extrapolation": "linear"}, 2),
        ({"algorithm": "jacobi", "extrapolation": "linear", "iterations": 5}, 2),
    ],
)
def test_coupling_error_has_expected_order(system, options, order):
    steps = [4e-3, 2e-3, 1e-3]
    errors = [coupling_error(system, h, **options) for h in steps]
    observed = np.log2(errors[0] / errors[1]), np.log2(errors[1] / errors[2])
    print(options, "errors", errors, "observed order", observed)
    assert errors[-1] < 2e-4  # under 0.2 % of the 0.1 m initial amplitude at h = 1 ms
    for p in observed:
        assert abs(p - order) < 0.25


def test_feedthrough_fmu_steps_after_its_source(system):
    # mass1.F_out depends directly on mass1.x_in, which mass2 provides: mass2 goes first.
    assert CoSimulation(system, MasterOptions(stop=1.0)).order == ["mass2", "mass1"]


def test_iteration_reduces_error_of_plain_jacobi(system):
    plain = coupling_error(system, 2e-3, algorithm="jacobi")
    iterated = coupling_error(system, 2e-3, algorithm="jacobi", iterations=10, tolerance=1e-12)
    assert iterated < plain
