"""``vbi validate``: is an FMU (or every FMU of an SSP system) fit to run in our studies?

Two checks, each problem one line a user can act on:

1. fmpy's own validation of the FMU (``fmpy.validation.validate_fmu``: modelDescription schema,
   variable names, units, structure);
2. our interface contract (docs/conventions.md) for the FMU's role in a vehicle-bridge system:
   a vehicle, road, bridge or traffic FMU must have the variables the other components are
   wired to, with the right causality, type and unit. The role is given (``role=``, or the
   SSP component's name ``vehicle*``/``car*``/``road*``/...) or read from the variables: the
   role at least half of whose contract the FMU has, by name and causality (``detect_role``).
   An FMU that fits no role (a generic FMU, or one of ours with another job, such as
   WheelLoads) gets check 1 only.

Entry point: ``validate_path(path, role=None) -> list[str]`` (empty: all good).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

from orchestrator.contract import ROLES, _role_from_name, _variables, check_contract, detect_role
from orchestrator.errors import VbiError


def validate_fmu(fmu: str | Path, role: str | None = None, label: str | None = None) -> list[str]:
    """fmpy's validation plus our contract for one FMU file."""
    from fmpy.validation import validate_fmu as fmpy_validate

    fmu = Path(fmu)
    label = label or fmu.name
    if not fmu.is_file():
        return [f"{label}: FMU file {fmu} not found (build it with `vbi build`?)"]
    if not zipfile.is_zipfile(fmu):
        return [f"{label}: {fmu} is not an FMU (not a zip archive)"]
    problems = [f"{label}: fmpy: {p.strip()}" for p in fmpy_validate(str(fmu))]
    try:
        variables = _variables(fmu)
    except VbiError as exc:
        return problems + [f"{label}: {exc}"]
    role = role or detect_role(variables)
    if role is not None:
        problems += check_contract(variables, role, label)
    return problems


def validate_path(path: str | Path, role: str | None = None) -> list[str]:
    """Problems of an FMU, or of every FMU of an SSP system (.ssd, .ssp, folder); [] if none.

    ``role`` (vehicle, road, bridge, traffic) forces the contract for an FMU; for a system,
    each component's role comes from ``role`` if given, else its name, else its variables.
    """
    from orchestrator.compose import ensure_fmus
    from orchestrator.ssp import read_system

    path = Path(path)
    if role is not None and role not in ROLES:
        raise VbiError(f"--role {role!r}: not one of {', '.join(ROLES)}")
    if not path.exists():
        raise VbiError(f"{path}: no such file or folder")
    if path.suffix.lower() == ".fmu":
        return validate_fmu(path, role)
    system = read_system(path)
    ensure_fmus(system)  # our FMUs it names, variants included, as `vbi run` builds them
    problems: list[str] = []
    for name, comp in system.components.items():
        comp_role = role or _role_from_name(name)
        label = f"component '{name}' ({Path(comp.source).name})"
        if comp.source_path is None:
            problems.append(f"{label}: FMU {comp.source!r} not found")
            continue
        problems += validate_fmu(comp.source_path, comp_role, label)
    return problems
