"""The interface contract of a vehicle-bridge system: what each role's FMU must have.

A vehicle, road, bridge or traffic FMU must have the variables the other components are wired
to (docs/conventions.md), with the right causality, type and unit: ``CONTRACT`` lists them
per role (``Need``), ``check_contract`` names what an FMU's variables lack, ``detect_role``
reads the role from the variables (the role at least half of whose contract they fulfil, by
name and causality). Used by the system builder (orchestrator/compose.py) and by
``vbi validate`` (orchestrator/validate.py).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from orchestrator.errors import VbiError

ROLES = ("vehicle", "road", "bridge", "traffic")


@dataclass(frozen=True)
class Need:
    """One variable a role needs: name pattern ({} is the 1-based index), causality, type.

    ``wired`` names the variables of the other roles it is connected to in our systems
    (``role.name``, {} there the other's own index: a vehicle's wheel j is the bridge's slot j
    and the road's point j of that system); the domain layer wires vehicles from it.
    """

    name: str
    causality: str
    type: str
    unit: str | None
    wired: tuple[str, ...] = ()


_R, _I, _B = "Real", "Integer", "Boolean"
CONTRACT: dict[str, tuple[list[Need], list[Need], str]] = {
    # role: (scalars, per-index fields, the indexed family's counting field)
    "vehicle": (
        [Need("x", "input", _R, "m", ("traffic.slot[{}].x",)),
         Need("v", "input", _R, "m/s", ("traffic.slot[{}].v",)),
         Need("y", "input", _R, "m", ("traffic.slot[{}].y",)),
         Need("active", "input", _B, None, ("traffic.slot[{}].active",))],
        [Need("wheel[{}].road_r", "input", _R, "m", ("road.point[{}].r",)),
         Need("wheel[{}].road_drdx", "input", _R, "1", ("road.point[{}].drdx",)),
         Need("wheel[{}].deck_w", "input", _R, "m", ("bridge.slot[{}].w",)),
         Need("wheel[{}].deck_dwdt", "input", _R, "m/s", ("bridge.slot[{}].dwdt",)),
         Need("wheel[{}].deck_dwdx", "input", _R, "1", ("bridge.slot[{}].dwdx",)),
         Need("wheel[{}].deck_v", "input", _R, "m", ("bridge.slot[{}].v",)),
         Need("wheel[{}].x", "output", _R, "m", ("bridge.slot[{}].x", "road.point[{}].x")),
         Need("wheel[{}].y", "output", _R, "m", ("bridge.slot[{}].y", "road.point[{}].y")),
         Need("wheel[{}].Fz", "output", _R, "N", ("bridge.slot[{}].Fz",)),
         Need("wheel[{}].Fy", "output", _R, "N", ("bridge.slot[{}].Fy",)),
         Need("wheel[{}].Fx", "output", _R, "N")],
        "wheel",
    ),
    "road": (
        [],
        [Need("point[{}].x", "input", _R, "m"), Need("point[{}].y", "input", _R, "m"),
         Need("point[{}].r", "output", _R, "m"), Need("point[{}].drdx", "output", _R, "1")],
        "point",
    ),
    "bridge": (
        [],
        [Need("slot[{}].x", "input", _R, "m"), Need("slot[{}].y", "input", _R, "m"),
         Need("slot[{}].Fz", "input", _R, "N"), Need("slot[{}].Fy", "input", _R, "N"),
         Need("slot[{}].w", "output", _R, "m"), Need("slot[{}].dwdt", "output", _R, "m/s"),
         Need("slot[{}].dwdx", "output", _R, "1"), Need("slot[{}].v", "output", _R, "m")],
        "slot",
    ),
    "traffic": (
        [],
        [Need("slot[{}].active", "output", _B, None), Need("slot[{}].type", "output", _I, None),
         Need("slot[{}].lane", "output", _I, None), Need("slot[{}].y", "output", _R, "m"),
         Need("slot[{}].x", "output", _R, "m"), Need("slot[{}].v", "output", _R, "m/s")],
        "slot",
    ),
}  # fmt: skip
_INDEX = re.compile(r"^(\w+)\[(\d+)\]\.")


@dataclass(frozen=True)
class _Var:
    causality: str
    type: str
    unit: str | None


def _variables(fmu: Path) -> dict[str, _Var]:
    from orchestrator.fmu import FmuDescription

    desc = FmuDescription(fmu)
    return {n: _Var(v.causality, v.type, v.unit) for n, v in desc.variables.items()}


def detect_role(variables: dict[str, object]) -> str | None:
    """The role whose contract the variables fulfil best, or None for a generic FMU.

    A role counts when at least half of what it needs is there by name and causality, its
    scalars (a vehicle's x, v, y, active) all among them: a vehicle FMU with a wheel variable
    missing is still a vehicle (and told what it lacks), while an FMU that only shares name
    patterns with a role (WheelLoads' per-wheel deck inputs and loads, for a whole traffic's
    slots) is not held to that role's contract.
    """
    shares = {role: _share_of_contract(variables, role) for role in ROLES}
    best = max(ROLES, key=shares.__getitem__)  # the first of equals
    return best if shares[best] >= 0.5 else None


def _share_of_contract(variables: dict[str, object], role: str) -> float:
    """Fraction of ``role``'s needs present by name with the right causality (0 if its
    indexed family or one of its scalars is absent)."""
    scalars, fields, family = CONTRACT[role]
    indices = {
        int(m.group(2)) for n in variables if (m := _INDEX.match(n)) and m.group(1) == family
    }
    if not indices or any(
        getattr(variables.get(need.name), "causality", None) != need.causality for need in scalars
    ):
        return 0.0
    needs = list(scalars) + [Need(f.name.format(k), f.causality, f.type, f.unit)
                             for k in sorted(indices) for f in fields]  # fmt: skip
    met = sum(
        getattr(variables.get(need.name), "causality", None) == need.causality for need in needs
    )
    return met / len(needs)


def _role_from_name(component: str) -> str | None:
    low = component.lower()
    for role, prefixes in {
        "vehicle": ("vehicle", "car", "truck", "veh"),
        "road": ("road",),
        "bridge": ("bridge", "deck"),
        "traffic": ("traffic",),
    }.items():
        if low.startswith(prefixes):
            return role
    return None


def check_contract(variables: dict[str, _Var], role: str, label: str) -> list[str]:
    """Problems of ``variables`` against the interface of ``role`` (docs/conventions.md)."""
    if role not in CONTRACT:
        raise VbiError(f"--role {role!r}: not one of {', '.join(ROLES)}")
    scalars, fields, family = CONTRACT[role]
    where = f"{label} (as {role} FMU)"
    indices = sorted(
        {int(m.group(2)) for n in variables if (m := _INDEX.match(n)) and m.group(1) == family}
    )
    problems = []
    if not indices:
        problems.append(
            f"{where}: no {family}[k].* variables; a {role} FMU needs "
            f"{', '.join(f.name.format('k') for f in fields)} (docs/conventions.md)"
        )
    elif indices != list(range(1, len(indices) + 1)):
        problems.append(
            f"{where}: {family} indices {indices} are not 1..{len(indices)} (1-based, no gaps)"
        )
    needs = list(scalars) + [
        Need(f.name.format(k), f.causality, f.type, f.unit) for k in indices for f in fields
    ]
    for need in needs:
        var = variables.get(need.name)
        unit = f", {need.unit}" if need.unit else ""
        what = f"{need.causality} {need.name!r} ({need.type}{unit})"
        if var is None:
            problems.append(f"{where}: missing {what}")
        elif var.causality != need.causality:
            problems.append(f"{where}: {need.name!r} is {var.causality}, must be {what}")
        elif var.type != need.type:
            problems.append(f"{where}: {need.name!r} is {var.type}, must be {need.type}")
        elif need.unit and var.unit and var.unit != need.unit:
            problems.append(
                f"{where}: {need.name!r} has unit {var.unit!r}, must be {need.unit!r} (SI)"
            )
    return problems
