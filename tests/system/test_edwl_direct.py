"""The EDWL database's direct engine against the FMUs through the master, run for run.

The direct engine is the master's in-process engine: our FMUs' own Python code called in this
process instead of through their FMI functions, on the same schedule (orchestrator.inprocess).
The reference is the same case through the built FMUs (``edwl_build.run_fmu``): the numbers
must be the same, bit for bit. The cases cover the truck (four wheels, "S" path, lateral deck
coupling) on a rough road and on a smooth one, and the sedan over the bridge and over a rigid
deck (no Bridge FMU: the database's default for the quarter cars), on a short two-span bridge
the vehicle fully crosses.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from orchestrator.errors import VbiError
from orchestrator.studies.catalogue import ssv
from orchestrator.studies.edwl import DatabaseGrid, EdwlCase
from orchestrator.studies.edwl_build import run_edwl_case, run_fmu
from orchestrator.studies.systems import single_vehicle_system

ROAD = {"seed": 7, "roughness_mode": 2, "phi_n0_given": 32e-6}  # class B
BRIDGE = {k: v for k, v in ssv("bridge_5span").items() if k != "supports"}
SPANS = (20.0, 25.0)


def short_case(vtype: int, smooth: bool = False, coupled: bool = True) -> EdwlCase:
    grid = DatabaseGrid(speeds=(25.0,), lanes=(2,), types=(vtype,), tyre_seeds=(102,),
                        spans=SPANS, bridge=BRIDGE, approach=10.0,
                        coupled_types=(vtype,) if coupled else ())  # fmt: skip
    return next(c for c in grid.cases(ROAD) if c.smooth == smooth)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("vtype", "smooth", "coupled"),
    [(1, False, True), (1, True, True), (3, False, True), (3, False, False)],
)
def test_direct_engine_equals_the_fmus_through_the_master(vtype, smooth, coupled):
    case = short_case(vtype, smooth, coupled)
    assert case.rigid_deck is not coupled
    direct, fmu = run_fmu(case, engine="in-process"), run_fmu(case)
    assert direct["steps"] == fmu["steps"] > 2000
    for key in ("x", "Fz", "Fy", "w_mid"):
        np.testing.assert_array_equal(direct[key], fmu[key])
    assert direct["s_path"] == fmu["s_path"]
    if coupled:
        # the vehicle is really on the deck and shaking it: the check is not of zeros
        assert np.max(np.abs(fmu["w_mid"])) > 1e-5
    else:
        assert not np.any(fmu["w_mid"]) and not np.any(direct["w_mid"])  # no bridge in the run


@pytest.mark.slow
def test_a_rigid_deck_changes_the_cars_loads_by_about_one_per_cent():
    """The quarter cars' database runs leave the bridge out (edwl.COUPLED_TYPES): what that
    costs in their loads, on the short bridge (on the 5-span study bridge: 0.96-1.96 % rms of
    the dynamic load, docs/traffic_on_bridge.md section 3)."""
    coupled, rigid = (run_edwl_case(short_case(3, coupled=c)) for c in (True, False))
    grid = short_case(3).grid
    on = (grid > 0.0) & (grid < sum(SPANS))
    a, b = np.asarray(coupled["dFz"])[:, on], np.asarray(rigid["dFz"])[:, on]
    change = float(np.sqrt(np.mean((a - b) ** 2) / np.mean(a**2)))
    print(f"sedan on the deck: rms dynamic load {np.sqrt(np.mean(a**2)):.0f} N, a rigid deck "
          f"changes it by {change:.2%} rms")  # fmt: skip
    assert 0.0 < change < 0.01


@pytest.mark.slow
def test_both_engines_give_one_case_result():
    case = short_case(3)
    a = run_edwl_case(case)
    b = run_edwl_case(dataclasses.replace(case, engine="fmu"))
    np.testing.assert_array_equal(a["dFz"], b["dFz"])
    assert a["w_mid_max_abs"] == b["w_mid_max_abs"]


def test_an_unknown_engine_is_refused():
    with pytest.raises(VbiError, match="engine 'fast' is not one of"):
        DatabaseGrid(speeds=(25.0,)).cases(ROAD, engine="fast")


def test_the_command_line_offers_both_engines(capsys):
    from orchestrator.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["edwl", "build", "--engine", "fast"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "--engine: invalid choice: 'fast' (choose from 'direct', 'fmu')" in err


def test_the_quarter_cars_run_over_a_rigid_deck_unless_asked_otherwise():
    rigid = {c.vtype: c.rigid_deck for c in DatabaseGrid(speeds=(25.0,), lanes=(1,)).cases(ROAD)}
    assert rigid == {1: False, 2: True, 3: True}
    coupled = DatabaseGrid(speeds=(25.0,), lanes=(1,), coupled_types=(1, 2, 3)).cases(ROAD)
    assert not any(c.rigid_deck for c in coupled)
    builder = single_vehicle_system(next(c for c in coupled if c.vtype == 3))
    assert "bridge" in builder.components
    default = DatabaseGrid(speeds=(25.0,)).cases(ROAD)
    builder = single_vehicle_system(next(c for c in default if c.vtype == 3))
    assert "bridge" not in builder.components and "road" in builder.components
    with pytest.raises(VbiError, match=r"coupled_types \(4,\) must be among 1, 2, 3"):
        DatabaseGrid(speeds=(25.0,), coupled_types=(4,))


@pytest.mark.parametrize(
    ("option", "value", "kind"),
    [("--coupled-types", "1,x", "integers"), ("--speeds", "30,fast", "numbers")],
)
def test_a_bad_list_on_the_command_line_is_named_in_one_line(capsys, option, value, kind):
    from orchestrator.cli import main

    code = main(["edwl", "build", "--road-seed", "1", "--phi", "5e-6", option, value])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert (
        err
        == f"vbi: error: vbi edwl build: {option} {value!r} is not a comma-separated list of {kind}"
    )
