"""``vbi export-fmu SYSTEM``: a whole SSP system packed as one FMI 2.0 co-simulation FMU.

A Simulink or Modelica user drops the result in as one block. The packing is fmpy's container
FMU (fmpy.container_fmu, a compiled FMI 2.0/3.0 wrapper that loads the nested FMUs from its
resources/ and exchanges their values at a fixed internal step): this module translates our
``System`` into fmpy's ``Configuration``:

- every component's FMU is nested once per instance (the container's own loader gives each
  instance its own copy), our pythonfmu FMUs with the pyshim already in them, so the container
  also loads in C hosts;
- every SSP connection becomes a container connection (factor and offset must be 1 and 0: the
  container has no linear transformation);
- the container's variables: every output of every component, ``instance.variable``; every
  input no connection feeds, as a container input of the same name; every parameter bound in
  the SSP, as a container parameter whose start value is the bound value;
- the internal step is the SSD's step (``step=`` overrides it); the stop time is left free.

What the container does each step (its Rust source is not shipped, measured in
tests/exchange/test_export_fmu.py): it passes outputs to inputs at t for all components, then
steps each one: Jacobi coupling, like ``MasterOptions(algorithm="jacobi")``.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import uuid
from pathlib import Path
from typing import Any

import attrs

from orchestrator.errors import VbiError
from orchestrator.ssp import System

_FMI3_NAMES = {"Real": "Float64", "Integer": "Int32"}


def _container_variable(name: str, source: Any, causality: str, start: Any = None) -> Any:
    from fmpy.model_description import ModelVariable

    var = ModelVariable(
        name=name,
        type=source.type,
        causality=causality,
        variability=source.variability if causality != "parameter" else "fixed",
        description=source.description,
    )
    var.unit = getattr(source, "unit", None)
    if causality == "parameter":
        var.initial = "exact"
        var.start = _literal(start, source.type)
    elif causality == "input":
        var.start = source.start if source.start is not None else _literal(0, source.type)
    return var


def _second() -> Any:
    from fmpy.model_description import BaseUnit, Unit

    unit = Unit(name="s")
    unit.baseUnit = BaseUnit()
    unit.baseUnit.s = 1
    return unit


def _literal(value: Any, vtype: str) -> str:
    if vtype == "Boolean":
        return "true" if str(value).strip().lower() in ("1", "true") else "false"
    if vtype == "Integer":
        return str(int(float(value)))
    if vtype == "Real":
        return repr(float(value))
    return str(value)


def export_fmu(
    system_path: str | Path | System,
    out: str | Path,
    step: float | None = None,
    name: str | None = None,
) -> Path:
    """Pack the SSP system at ``system_path`` into the FMU ``out``; returns its path.

    Parameters
    ----------
    system_path : path or orchestrator.ssp.System
        .ssd, .ssp or folder (or a system already read). Its FMUs must exist (``vbi build``).
    out : path
        The .fmu to write (its folder is created).
    step : float, optional
        Internal step of the container, s (default: the SSD's step size).
    name : str, optional
        Model name of the container (default: the system's name).
    """
    from fmpy import read_model_description
    from fmpy.container_fmu import Configuration
    from fmpy.container_fmu.cli import create_container_fmu
    from fmpy.container_fmu.config import Component, Connection
    from fmpy.model_description import (
        CoSimulation,
        DefaultExperiment,
        ModelDescription,
        ModelVariable,
        Unknown,
    )

    from orchestrator.ssp import check_fmus, read_system

    system = system_path if isinstance(system_path, System) else read_system(system_path)
    check_fmus(system)
    where = str(system.source or system_path)
    if step is None:
        step = system.step_size
        if step is None:
            raise VbiError(f"{where}: no step size; give one (export-fmu --step 0.001)")
    if not (math.isfinite(step) and step > 0):
        raise VbiError(f"--step {step!r}: the container's step must be a positive time in s")
    out = Path(out)
    if out.suffix != ".fmu":
        raise VbiError(f"{out}: the exported file must end in .fmu")

    with tempfile.TemporaryDirectory(prefix="vbi_export_") as tmp:
        tmp = Path(tmp)
        components: dict[str, Any] = {}
        variables: dict[str, dict[str, Any]] = {}
        for cname, comp in system.components.items():
            # one nested copy per instance, named after it: resources/<instance>/
            nested = tmp / "nested" / f"{cname}.fmu"
            nested.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(comp.source_path, nested)
            md = read_model_description(str(nested), validate=False)
            if md.fmiVersion not in ("2.0", "3.0") or md.coSimulation is None:
                raise VbiError(f"{where}: component '{cname}': not an FMI 2.0/3.0 CS FMU")
            components[cname] = Component(name=cname, filename=nested, modelDescription=md)
            variables[cname] = {v.name: v for v in md.modelVariables}

        def lookup(cname: str, vname: str) -> Any:
            try:
                return variables[cname][vname]
            except KeyError:
                raise VbiError(f"{where}: component '{cname}' has no variable {vname!r}") from None

        def connector(cname: str, vname: str) -> Any:
            # fmpy 0.3.32 writes a connection's FMI 2.0 type name ("Real") where the container
            # binary expects the FMI 3.0 one ("Float64"): hand it a renamed copy
            var = lookup(cname, vname)
            return attrs.evolve(var, type=_FMI3_NAMES.get(var.type, var.type))

        connections, fed = [], set()
        for c in system.connections:
            if not c.start_element or not c.end_element:
                raise VbiError(f"{where}: connections to the system's own connectors are not "
                               "supported by export-fmu")  # fmt: skip
            if c.factor != 1.0 or c.offset != 0.0:
                raise VbiError(
                    f"{where}: connection {c.start_element}.{c.start_connector} -> "
                    f"{c.end_element}.{c.end_connector} has factor/offset; the container "
                    "cannot scale values"
                )
            connections.append(
                Connection(
                    startElement=components[c.start_element],
                    startConnectors=[connector(c.start_element, c.start_connector)],
                    endElement=components[c.end_element],
                    endConnectors=[connector(c.end_element, c.end_connector)],
                )
            )
            fed.add((c.end_element, c.end_connector))

        mappings: dict[Any, list] = {}
        for cname, comp in system.components.items():
            for vname, value in comp.parameters.items():
                var = lookup(cname, vname)
                mappings[_container_variable(f"{cname}.{vname}", var, "parameter", value)] = [
                    (components[cname], var)
                ]
            for vname, var in variables[cname].items():
                if var.causality == "output":
                    mappings[_container_variable(f"{cname}.{vname}", var, "output")] = [
                        (components[cname], var)
                    ]
                elif var.causality == "input" and (cname, vname) not in fed:
                    mappings[_container_variable(f"{cname}.{vname}", var, "input")] = [
                        (components[cname], var)
                    ]

        token = str(uuid.uuid4())
        md = ModelDescription(fmiVersion="2.0", modelName=name or system.name)
        md.guid = md.instantiationToken = token
        md.description = f"SSP system {system.name} packed by vbi export-fmu (fmpy container)"
        md.generationTool = "vbi-cosim orchestrator.export"
        md.coSimulation = CoSimulation(modelIdentifier="container_fmu")
        md.coSimulation.fixedInternalStepSize = step
        md.defaultExperiment = DefaultExperiment(
            startTime=str(system.start_time), stopTime=str(system.stop_time or 1.0),
            stepSize=str(step),
        )  # fmt: skip
        # The container binary reads value reference k as its variable k - 1: reference 0 is
        # time (an independent variable, as in FMI 3.0), not in the mappings.
        time = ModelVariable(name="time", type="Real", causality="independent",
                             variability="continuous", description="Simulation time")  # fmt: skip
        time.unit = "s"
        md.modelVariables = [time, *mappings]
        # outputs are "calculated" (the default): each is an Output and an InitialUnknown
        outputs = [v for v in md.modelVariables if v.causality == "output"]
        md.outputs = [Unknown(variable=v) for v in outputs]
        md.initialUnknowns = [Unknown(variable=v) for v in outputs]
        units: dict[str, Any] = {}
        for component in components.values():
            for unit in component.modelDescription.unitDefinitions:
                units.setdefault(unit.name, unit)
        units.setdefault("s", _second())
        used = {v.unit for v in md.modelVariables if v.unit}
        md.unitDefinitions = [units[u] for u in sorted(used) if u in units]
        for v in md.modelVariables:
            if v.unit and v.unit not in units:
                v.unit = None  # a nested FMU that uses a unit it does not define
        config = Configuration(
            parallelDoStep=False,
            modelDescription=md,
            components=list(components.values()),
            connections=connections,
            variableMappings=mappings,
        )
        unzipdir = tmp / "container"
        unzipdir.mkdir()
        out.parent.mkdir(parents=True, exist_ok=True)
        # written beside the target and renamed: never half an FMU at ``out``, even when the
        # temporary folder is on another file system
        partial = out.with_name(f".{out.name}.{os.getpid()}.part")
        try:
            create_container_fmu(config, unzipdir, partial)
            os.replace(partial, out)
        finally:
            partial.unlink(missing_ok=True)
    return out
