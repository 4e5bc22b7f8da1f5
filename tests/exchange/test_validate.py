"""``orchestrator.validate.validate_path``: fmpy's validation plus our interface contract.

Run on real FMUs: the C FMUs of c_fmus/ (each implements one role), our pythonfmu FMUs, an SSP
system, and FMUs broken on purpose (a missing variable, a wrong unit, an invalid XML).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest
from c_tools import build_c_fmu, gcc

from orchestrator.build import fmu_sources
from orchestrator.cli import main
from orchestrator.contract import detect_role
from orchestrator.errors import VbiError
from orchestrator.validate import validate_path

REPO_ROOT = Path(__file__).resolve().parents[2]

try:
    gcc()
except FileNotFoundError:  # pragma: no cover - the project's machines have gcc
    pytest.skip("gcc is needed to compile the C FMUs", allow_module_level=True)


def rewrite(fmu, out, old: str, new: str):
    """A copy of ``fmu`` with one text replacement in its modelDescription.xml."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                assert old in text
                data = text.replace(old, new, 1).encode()
            dst.writestr(info, data)
    return out


@pytest.mark.parametrize(
    "name, role",
    [("QuarterCarC", "vehicle"), ("BumpRoadC", "road"), ("DriverC", "traffic"),
     ("OscillatorC", None)],
)  # fmt: skip
def test_c_fmus_fulfil_their_role(name, role):
    from orchestrator.fmu import FmuDescription

    fmu = build_c_fmu(name)
    assert detect_role(FmuDescription(fmu).variables) == role
    assert validate_path(fmu) == []


@pytest.mark.parametrize(
    "source, role",
    [("fmus/vehicles/QuarterCar.py", "vehicle"), ("fmus/vehicles/Truck18.py", "vehicle"),
     ("fmus/road/Road.py", "road")],
)  # fmt: skip
def test_our_fmus_fulfil_their_role(fmu_builder, source, role):
    if not (REPO_ROOT / source).is_file():
        pytest.skip(f"{source} is not written yet")
    assert validate_path(fmu_builder(source), role=role) == []


ROLE_OF = {"Bridge": "bridge", "MovingLoad": "vehicle", "QuarterCar": "vehicle",
           "Truck18": "vehicle", "Road": "road", "Traffic": "traffic"}  # fmt: skip


@pytest.mark.parametrize("source", fmu_sources(), ids=lambda p: p.stem)
def test_every_fmu_we_build_validates_without_options(fmu_builder, source, capsys):
    from orchestrator.fmu import FmuDescription

    fmu = fmu_builder(source)
    assert detect_role(FmuDescription(fmu).variables) == ROLE_OF.get(source.stem)
    assert main(["validate", str(fmu)]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == f"{fmu}: OK"


@pytest.mark.parametrize("ssd", sorted((REPO_ROOT / "ssp").glob("*/*.ssd")), ids=lambda p: p.stem)
def test_every_shipped_system_validates(ssd, capsys):
    assert main(["validate", str(ssd)]) == 0, capsys.readouterr().out


def test_missing_variable_and_wrong_unit_are_named(tmp_path):
    car = build_c_fmu("QuarterCarC")
    no_deck_v = rewrite(car, tmp_path / "a.fmu", 'name="wheel[1].deck_v"', 'name="wheel[1].deckv"')
    problems = validate_path(no_deck_v)
    assert any("missing input 'wheel[1].deck_v' (Real, m)" in p for p in problems), problems
    in_mm = rewrite(car, tmp_path / "b.fmu", '<Real unit="N" start="0.0"/>', '<Real unit="kN"/>')
    problems = validate_path(in_mm)
    assert any("fmpy" in p and "kN" in p for p in problems), problems  # undefined unit


def test_forced_role_reports_the_gap():
    problems = validate_path(build_c_fmu("OscillatorC"), role="vehicle")
    assert any("no wheel[k].* variables" in p for p in problems)
    assert any("'x' is output, must be input 'x' (Real, m)" in p for p in problems)
    with pytest.raises(VbiError, match="--role 'boat'"):
        validate_path(build_c_fmu("OscillatorC"), role="boat")


def test_every_fmu_of_an_ssp_system(tmp_path):
    from orchestrator.ssp import read_system, write_ssd

    system = read_system(REPO_ROOT / "tests" / "exchange" / "ssp" / "quarter_car_bump.ssd")
    for comp, name in (("driver", "DriverC"), ("road", "BumpRoadC"), ("car", "OscillatorC")):
        system.components[comp].source_path = build_c_fmu(name)
        system.components[comp].source = str(build_c_fmu(name))
    ssd = tmp_path / "system.ssd"
    write_ssd(system, ssd, None, keep_unconnected_inputs=True)
    problems = validate_path(ssd)
    # 'car' is named like a vehicle but is an oscillator: every problem names the component
    assert problems and all(p.startswith("component 'car'") for p in problems), problems
    assert any("(as vehicle FMU): no wheel[k].* variables" in p for p in problems)
