"""Checks of a system against its FMUs' model descriptions, before any FMU is instantiated.

``orchestrator.ssp.check_system`` checks what the SSD says by itself; ``check_with_fmus``
compares it with what the FMUs declare, and stops at the first problem with one line naming
the file, the component, the variable and the value:

- every connector the SSD declares names a variable of the FMU, of the type the SSD declares
  for it (an ``Integer`` connector on a Real variable would be read as a whole number) and,
  where both give one, of the same unit (no unit is converted);
- every parameter or start value (from an .ssv, inline, or ``--set``) fits the variable's type:
  no Boolean for a Real, no 2.5 for an Integer, a number for a number;
- no algebraic loop: a cycle of connections through outputs that depend *directly* on the
  inputs they are fed by (the FMUs' ModelStructure dependencies), which a fixed-step master
  can only break by lagging one value. Outputs whose dependencies an FMU does not declare are
  not held against it (FMI reads that as "may depend": the master orders them as feed-through).
  With fixed-point iteration (``--iterations N``) the master resolves such a loop: every pass
  of the repeated step re-evaluates the feed-through outputs, until they settle.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from orchestrator.errors import VbiError
from orchestrator.ssp import Component, System

#: SSP connector types each FMI variable type accepts (the master reads Enumeration as Integer)
_SAME_TYPE = {"Real": {"Real"}, "Integer": {"Integer", "Enumeration"}, "Boolean": {"Boolean"},
              "String": {"String"}}  # fmt: skip
_WORDS = {"true": True, "false": False}


def check_with_fmus(
    system: System,
    descriptions: Mapping[str, Any],
    overrides: Mapping[tuple[str, str], Any] | None = None,
    loops_iterated: bool = False,
) -> None:
    """Raise VbiError for the first connector, value or loop the FMUs contradict.

    ``descriptions`` maps component names to ``orchestrator.fmu.FmuDescription``;
    ``overrides`` are the ``--set`` values, {(instance, variable): text};
    ``loops_iterated``: the master iterates every step to a fixed point, which resolves an
    algebraic loop (not an error then).
    """
    where = str(system.source or f"system {system.name!r}")
    for name, comp in system.components.items():
        _check_connectors(comp, descriptions[name], f"{where}: component {name!r}")
        _check_values(comp, descriptions[name])
    for (inst, var), text in (overrides or {}).items():
        desc = descriptions.get(inst)
        variable = desc.variables.get(var) if desc is not None else None
        if variable is not None:  # unknown names: the master says which exist
            problem = _problem(text, variable)
            if problem:
                raise VbiError(f"--set {inst}.{var}={text}: {problem}")
    if not loops_iterated:
        _check_algebraic_loops(system, descriptions, where)


def _check_connectors(comp: Component, desc: Any, where: str) -> None:
    for c in comp.connectors:
        variable = desc.variables.get(c.name)
        if variable is None:
            raise VbiError(f"{where}: connector {c.name!r} names no variable of {desc.path.name}")
        if c.type is not None and c.type not in _SAME_TYPE.get(variable.type, {variable.type}):
            raise VbiError(
                f"{where}: connector {c.name!r} is declared {c.type}, but {desc.path.name} "
                f"has {c.name} as {variable.type}"
            )
        if c.unit and variable.unit and c.unit != variable.unit:
            raise VbiError(
                f"{where}: connector {c.name!r} has unit {c.unit!r}, but {desc.path.name} "
                f"gives {c.name} in {variable.unit!r} (no unit is converted)"
            )


def _check_values(comp: Component, desc: Any) -> None:
    for var, value in comp.parameters.items():
        variable = desc.variables.get(var)
        origin = comp.parameter_sources.get(var, "")
        where = f"{origin + ': ' if origin else ''}component {comp.name!r}: parameter {var!r}"
        if variable is None:
            raise VbiError(f"{where} = {value!r}: {desc.path.name} has no variable {var!r}")
        problem = _problem(value, variable)
        if problem:
            raise VbiError(f"{where} = {value!r}: {problem}")


def _problem(value: Any, variable: Any) -> str | None:
    """Why ``value`` cannot be given to ``variable`` (an Enumeration also takes the names of
    its items); None if it can."""
    problem = _value_problem(variable.enumeration_value(value), variable.type)
    if problem and variable.items:
        items = ", ".join(f"{n} ({v})" for n, v in variable.items.items())
        return f"{value!r} is not an item of the Enumeration {variable.name} ({items})"
    return problem


def _value_problem(value: Any, vtype: str) -> str | None:
    """Why ``value`` (a typed SSV value, or ``--set`` text) cannot be a ``vtype``; None if it
    can."""
    if isinstance(value, str) and vtype != "String":
        text = value.strip().lower()
        if text in _WORDS:
            value = _WORDS[text]
        else:
            try:
                value = int(text)
            except ValueError:
                try:
                    value = float(text)
                except ValueError:
                    return f"{value!r} is not a {vtype} value"
    if vtype == "Real":
        if isinstance(value, bool):
            return "a Boolean value for a Real variable"
        if not isinstance(value, int | float):
            return f"a {type(value).__name__} value for a Real variable"
    elif vtype == "Integer":
        if isinstance(value, bool):
            return "a Boolean value for an Integer variable"
        if isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
            return "not a whole number, for an Integer variable"
        if not isinstance(value, int | float):
            return f"a {type(value).__name__} value for an Integer variable"
        if not -(2**31) <= value < 2**31:
            return "outside the 32-bit range of an FMI Integer"
    elif vtype == "Boolean":
        if not isinstance(value, bool) and value not in (0, 1):
            return "not a Boolean value (true/false/1/0)"
    elif vtype == "String" and not isinstance(value, str):
        return f"a {type(value).__name__} value for a String variable"
    return None


#: the structures found free of algebraic loops: the connections and the components' model
#: descriptions (which ``FmuDescription`` shares per FMU file), all the check depends on; a
#: study checks the same structure for every case
_LOOP_FREE: set[tuple] = set()


def _check_algebraic_loops(system: System, descriptions: Mapping[str, Any], where: str) -> None:
    """Raise VbiError naming the first cycle of direct feed-through connections."""
    structure = (
        tuple((c.start_element, c.start_connector, c.end_element, c.end_connector)
              for c in system.connections),
        tuple((name, desc.model_description) for name, desc in descriptions.items()
              if name in system.components),
    )  # fmt: skip
    if structure in _LOOP_FREE:
        return
    fed_by: dict[str, list[str]] = {}  # "comp.input" -> the outputs it directly drives
    used = {(c.start_element, c.start_connector) for c in system.connections}
    for name, desc in descriptions.items():
        if name not in system.components:
            continue
        for output, inputs in _declared_dependencies(desc).items():
            if (name, output) in used:
                for u in inputs:
                    fed_by.setdefault(f"{name}.{u}", []).append(f"{name}.{output}")
    succ: dict[str, list[str]] = {}
    for c in system.connections:
        if c.start_element and c.end_element:
            succ.setdefault(f"{c.start_element}.{c.start_connector}", []).append(
                f"{c.end_element}.{c.end_connector}"
            )
    for node, outs in fed_by.items():
        succ.setdefault(node, []).extend(outs)
    cycle = _find_cycle(succ)
    if cycle:
        shown = " -> ".join(cycle + [cycle[0]])
        raise VbiError(
            f"{where}: algebraic loop between direct feed-through FMUs: {shown} (each output "
            "depends on the input before it within the same step; break it with an FMU that "
            "holds its output over a step, or resolve it by fixed-point iteration, "
            "--iterations N)"
        )
    if len(_LOOP_FREE) >= 64:
        _LOOP_FREE.clear()
    _LOOP_FREE.add(structure)


def _declared_dependencies(desc: Any) -> dict[str, list[str]]:
    """{output: the inputs it directly depends on}, for outputs with declared dependencies."""
    inputs = {v.name for v in desc.model_description.modelVariables if v.causality == "input"}
    result = {}
    for unknown in desc.model_description.outputs:
        if unknown.dependencies is not None:
            result[unknown.variable.name] = [
                d.name for d in unknown.dependencies if d.name in inputs
            ]
    return result


def _find_cycle(succ: dict[str, list[str]]) -> list[str] | None:
    """One cycle of the directed graph ``succ`` (iterative depth-first search), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    for root in succ:
        if root in state:
            continue
        path, stack = [root], [iter(succ.get(root, ()))]
        state[root] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                return path[path.index(nxt) :]
            elif nxt not in state:
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(succ.get(nxt, ())))
    return None
