"""Compose a system from our FMU adapters in code, and write it as an SSD users can edit.

``SystemBuilder`` takes components (an adapter such as ``fmus/bridge/Bridge.py`` with its
structural parameters, or any FMU file), parameters and connections by name; it fills each
connector's type and unit from the FMU's modelDescription, and writes the SSD with sources
relative to it. FMUs built with a non-default structure get a hashed file name
(``Bridge-1a2b3c4d.fmu``); the builder records how to rebuild each of them in
``fmu_variants.json`` beside the SSD, which ``ensure_fmus`` reads, so that a fresh clone can run
a generated SSD after ``vbi build`` has only built the default FMUs.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from orchestrator.build import build_fmu, fmu_sources
from orchestrator.contract import check_contract
from orchestrator.errors import VbiError
from orchestrator.fmu import FmuDescription
from orchestrator.paths import FMU_CACHE, PACKAGE_ROOT
from orchestrator.ssp import Component, Connection, Connector, System, write_ssd

VARIANTS_FILE = "fmu_variants.json"


class SystemBuilder:
    """Collect components and connections, then ``write(path)`` an SSD.

    Parameters
    ----------
    name : str
        System name.
    stop, step : float
        Default experiment stop time and communication step, s.
    fmu_dir : Path
        Where FMUs are built (default the FMU cache, ``orchestrator.paths``).
    """

    def __init__(
        self, name: str, stop: float, step: float = 1e-3, fmu_dir: Path = FMU_CACHE
    ) -> None:
        self.name = name
        self.stop = stop
        self.step = step
        self.fmu_dir = Path(fmu_dir)
        self.components: dict[str, Component] = {}
        self.connections: list[Connection] = []
        self._descriptions: dict[str, FmuDescription] = {}
        self._variants: dict[str, dict[str, Any]] = {}

    def add(
        self,
        name: str,
        adapter: str | Path,
        parameters: dict[str, Any] | None = None,
        structure: dict[str, Any] | None = None,
        role: str | None = None,
    ) -> FmuDescription:
        """Add an instance of an adapter (built here) or of an FMU file; return its description.

        With ``role`` (vehicle, road, bridge, traffic) the FMU is checked against that role's
        interface contract (orchestrator.validate): a foreign FMU that lacks a variable the
        system wires stops here with one line naming what is missing.
        """
        adapter = Path(adapter)
        if adapter.suffix == ".fmu":
            path = adapter.resolve()
        else:
            source = adapter if adapter.is_absolute() else PACKAGE_ROOT / adapter
            path = build_fmu(source, self.fmu_dir, structure).path
            if structure:
                self._variants[path.name] = {
                    "adapter": source.relative_to(PACKAGE_ROOT).as_posix(),
                    "structure": structure,
                }
        if name in self.components:
            raise VbiError(f"system {self.name}: component {name!r} added twice")
        desc = FmuDescription(path)
        if role is not None:
            problems = check_contract(
                {n: v for n, v in desc.variables.items()}, role, f"{name} ({path.name})"
            )
            if problems:
                raise VbiError(f"system {self.name}: " + "; ".join(problems))
        self._descriptions[name] = desc
        self.components[name] = Component(name, path.name, path, [], dict(parameters or {}))
        for key in self.components[name].parameters:
            desc.variable(key, f"system {self.name}: parameter of {name}")
        return desc

    def connect(self, start: str, end: str) -> None:
        """Connect ``"a.var"`` (an output) to ``"b.var"`` (an input)."""
        (a, av), (b, bv) = start.split(".", 1), end.split(".", 1)
        for comp, var in ((a, av), (b, bv)):
            if comp not in self.components:
                raise VbiError(f"system {self.name}: no component {comp!r} for {comp}.{var}")
            self._connector(comp, var)
        self.connections.append(Connection(a, av, b, bv))

    def _connector(self, comp: str, var: str) -> None:
        component = self.components[comp]
        if component.connector(var) is None:
            v = self._descriptions[comp].variable(var, f"system {self.name}: {comp}")
            kind = v.causality if v.causality in ("input", "output") else "parameter"
            component.connectors.append(Connector(var, kind, v.type, v.unit))

    def system(self) -> System:
        """The composed system (sources as absolute paths)."""
        return System(self.name, self.components, self.connections, 0.0, self.stop, self.step)

    def write(self, path: str | Path) -> Path:
        """Write the SSD (sources relative to it) and the variants registry beside it."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        system = self.system()
        for comp in system.components.values():
            comp.source = Path(os.path.relpath(comp.source_path, path.parent)).as_posix()
        write_ssd(system, path, fmu_dir_rel=None, keep_unconnected_inputs=True)
        if self._variants:
            registry = path.parent / VARIANTS_FILE
            known = json.loads(registry.read_text()) if registry.is_file() else {}
            known.update(self._variants)
            registry.write_text(json.dumps(known, indent=2, sort_keys=True) + "\n")
        return path


def ensure_fmus(system: System) -> None:
    """Point the components that name our own FMUs at the FMU cache, built there if needed.

    Our FMUs are those in the FMU cache, and those a system names in a ``build/fmus/`` folder:
    shipped systems name them so, relative to the source tree (``../../build/fmus/Bridge.fmu``:
    the cache of a checkout), and an installation takes them from its own cache instead.
    Default builds are found by adapter name (``Bridge.fmu`` from ``fmus/bridge/Bridge.py``),
    variants through ``fmu_variants.json`` beside the SSD. Missing or stale ones are built.
    """
    adapters = {p.stem: p for p in fmu_sources()}
    variants: dict[str, dict[str, Any]] = {}
    if system.base_dir is not None and (Path(system.base_dir) / VARIANTS_FILE).is_file():
        variants = json.loads((Path(system.base_dir) / VARIANTS_FILE).read_text())
    for comp in system.components.values():
        if comp.source_path is None:
            continue
        path = Path(comp.source_path)
        in_cache = path.parent.resolve() == FMU_CACHE.resolve()
        if not (in_cache or path.parent.parts[-2:] == ("build", "fmus")):
            continue
        if path.name in variants:
            entry = variants[path.name]
            built = build_fmu(PACKAGE_ROOT / entry["adapter"], FMU_CACHE, entry["structure"])
        elif path.stem in adapters:
            built = build_fmu(adapters[path.stem], FMU_CACHE)
        else:
            continue
        comp.source_path = built.path
