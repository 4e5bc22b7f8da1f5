"""Read and write SSP 1.0 system structures: .ssd files, .ssv parameter sets, .ssp archives.

This module owns the in-memory model of a co-simulation system (`System`, `Component`,
`Connector`, `Connection`), its translation from and to the SSP 1.0 XML formats, and the
structural checks that need no FMU (`check_system`). It is generic: it knows nothing about
bridges or vehicles. The master adds the checks that need the FMUs' model descriptions.

Files we write are meant to run unchanged in third-party masters: they validate against the
SSP 1.0 schema (as fmpy.ssp requires), use the literal prefixes ``ssd:``, ``ssc:``, ``ssv:``
and ``osp:`` (libcosim's parser matches prefixed names, not namespaces), declare a type on
every connector, put parameter bindings on components (libcosim ignores system-level ones)
and give the step size both in our own annotation and in the OSP one. docs/ssp.md lists what
each tool accepts.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from urllib.parse import unquote, urlsplit
from urllib.request import url2pathname
from xml.etree import ElementTree as ET

from orchestrator.errors import VbiError

NS_SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
NS_SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
NS_SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
NS_SSM = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
NS_OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
NS_VBI = "urn:org.vbi.master"

# libcosim looks elements up by these exact prefixed names, so we always write these prefixes.
for _prefix, _uri in (
    ("ssd", NS_SSD),
    ("ssc", NS_SSC),
    ("ssv", NS_SSV),
    ("osp", NS_OSP),
    ("vbi", NS_VBI),
):
    ET.register_namespace(_prefix, _uri)

VBI_ANNOTATION = "org.vbi.master"
OSP_ANNOTATION = "com.opensimulationplatform"
FMU_MIME = "application/x-fmu-sharedlibrary"
SSD_NAME = "SystemStructure.ssd"

KINDS = ("input", "output", "parameter", "calculatedParameter", "inout")
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
ParamValue = float | int | bool | str


class SspError(VbiError, ValueError):
    """A user error in an SSP file or system: one line naming the file, element and value."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))


@dataclass
class Connector:
    """One connector of a component (an FMU variable exposed to the system).

    ``type`` is None when the SSD does not declare it; the master fills it from the FMU.
    ``unit`` is the unit name as written (SSP: a reference into ``ssd:Units``).
    """

    name: str
    kind: str
    type: str | None
    unit: str | None = None


@dataclass
class Component:
    """An FMU instance of the system. ``parameters`` are the values of every binding merged,
    names relative to the component, system-level bindings taking precedence (SSP 1.0)."""

    name: str
    source: str
    source_path: Path | None
    connectors: list[Connector] = field(default_factory=list)
    parameters: dict[str, ParamValue] = field(default_factory=dict)
    #: where each parameter value was read (an .ssv file, or the .ssd for inline values)
    parameter_sources: dict[str, str] = field(default_factory=dict)

    def connector(self, name: str) -> Connector | None:
        """The connector called ``name``, or None."""
        for c in self.connectors:
            if c.name == name:
                return c
        return None


@dataclass
class Connection:
    """A connection from an output (start) to an input (end). An empty element name ("")
    stands for the system itself, as an omitted startElement/endElement does in SSP."""

    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    factor: float = 1.0
    offset: float = 0.0


@dataclass
class System:
    """A flat system of FMU components, its connections and its default experiment (s)."""

    name: str
    components: dict[str, Component]
    connections: list[Connection]
    start_time: float = 0.0
    stop_time: float | None = None
    step_size: float | None = None
    source: Path | None = None
    base_dir: Path | None = None
    connectors: list[Connector] = field(default_factory=list)  # the system's own connectors


# --------------------------------------------------------------------------------------------
# small helpers


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _parse_xml(data: bytes | None, where: str, path: Path | None = None) -> ET.Element:
    """Parse XML from bytes (or from ``path``), turning every failure into one SspError line."""
    try:
        if data is None:
            assert path is not None
            data = path.read_bytes()
        return ET.fromstring(data)
    except ET.ParseError as e:
        line, col = e.position
        msg = str(e).split(":")[0]
        raise SspError(f"{where}: malformed XML at line {line}, column {col}: {msg}") from None
    except OSError as e:
        raise SspError(f"{where}: cannot read file: {e.strerror or e}") from None


def _float(text: str | None, where: str, what: str) -> float:
    try:
        return float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise SspError(f"{where}: {what} must be a number, got {text!r}") from None


def _fmt_real(value: float) -> str:
    """xs:double text that round-trips exactly (INF/NaN spelled as the schema wants)."""
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "INF" if value > 0 else "-INF"
    return repr(float(value))


def _source_to_path(source: str, base_dir: Path, where: str) -> Path:
    """Resolve an SSP source URI (relative reference or file: URI) to an absolute path."""
    parts = urlsplit(source)
    if parts.fragment:
        raise SspError(f"{where}: source {source!r}: URI fragments are not supported")
    if parts.scheme == "file":
        return Path(url2pathname(parts.path)).resolve()
    if parts.scheme and len(parts.scheme) > 1:  # one letter is a Windows drive
        raise SspError(f"{where}: source {source!r}: URI scheme {parts.scheme!r} not supported")
    return (base_dir / unquote(source)).resolve()


# --------------------------------------------------------------------------------------------
# SSV


def _parse_value(p: ET.Element, ns: str, where: str) -> ParamValue:
    """Value of an ssv:Parameter element (children ssv:Real, ssv:Integer, ...)."""
    name = p.get("name")
    for child in p:
        kind = _local(child.tag)
        if child.tag.startswith("{") and not child.tag.startswith("{" + ns):
            continue
        if kind == "Annotations":
            continue
        value = child.get("value")
        if value is None:
            raise SspError(f"{where}: parameter {name!r} has no value attribute")
        text = value.strip()
        if kind == "Real":
            try:
                return float(text)
            except ValueError:
                raise SspError(
                    f"{where}: parameter {name!r} is Real but its value {value!r} is not a number"
                ) from None
        if kind == "Integer":
            try:
                return int(text)
            except ValueError:
                raise SspError(
                    f"{where}: parameter {name!r} is Integer but its value {value!r} "
                    "is not an integer"
                ) from None
        if kind == "Boolean":
            if text in ("true", "1"):
                return True
            if text in ("false", "0"):
                return False
            raise SspError(
                f"{where}: parameter {name!r} is Boolean but its value {value!r} is not "
                "true/false/1/0"
            )
        if kind in ("String", "Enumeration"):
            return value
        raise SspError(f"{where}: parameter {name!r} has unsupported type {kind!r}")
    raise SspError(f"{where}: parameter {name!r} has no value element (ssv:Real, ...)")


def _parse_parameter_set(root: ET.Element, where: str) -> dict[str, ParamValue]:
    if root.tag != _q(NS_SSV, "ParameterSet"):
        raise SspError(f"{where}: expected an ssv:ParameterSet element, found {_local(root.tag)}")
    params: dict[str, ParamValue] = {}
    for p in root.iterfind(f"{{{NS_SSV}}}Parameters/{{{NS_SSV}}}Parameter"):
        name = p.get("name")
        if not name:
            raise SspError(f"{where}: an ssv:Parameter has no name")
        params[name] = _parse_value(p, NS_SSV, where)
    return params


def read_ssv(path: str | Path) -> dict[str, ParamValue]:
    """Read an SSV parameter set into ``{name: value}`` (float, int, bool or str).

    Units given in the file are not converted: values are taken as SI, as the project requires.
    """
    path = Path(path)
    if not path.is_file():
        raise SspError(f"{path}: parameter set file not found")
    return _parse_parameter_set(_parse_xml(None, str(path), path), str(path))


def _ssv_type(value: ParamValue, declared: str | None, where: str) -> str:
    if declared in TYPES:
        return declared
    if isinstance(value, bool):
        return "Boolean"
    if isinstance(value, int):
        return "Integer"
    if isinstance(value, float):
        return "Real"
    if isinstance(value, str):
        return "String"
    raise SspError(f"{where}: value {value!r} of type {type(value).__name__} is not supported")


def _ssv_text(value: ParamValue, typ: str, where: str) -> str:
    try:
        if typ == "Real":
            return _fmt_real(float(value))
        if typ == "Integer":
            if isinstance(value, float) and not value.is_integer():
                raise ValueError
            return str(int(value))
        if typ == "Boolean":
            if isinstance(value, str):
                value = {"true": True, "1": True, "false": False, "0": False}[value.strip()]
            return "true" if value else "false"
    except (ValueError, TypeError, KeyError):
        raise SspError(f"{where}: value {value!r} cannot be written as {typ}") from None
    return str(value)


def _parameter_set_element(
    params: dict[str, ParamValue], name: str, types: dict[str, str] | None, where: str
) -> ET.Element:
    root = ET.Element(_q(NS_SSV, "ParameterSet"), {"version": "1.0", "name": name})
    plist = ET.SubElement(root, _q(NS_SSV, "Parameters"))
    for pname, value in params.items():
        here = f"{where}: parameter {pname!r}"
        typ = _ssv_type(value, (types or {}).get(pname), here)
        p = ET.SubElement(plist, _q(NS_SSV, "Parameter"), {"name": pname})
        ET.SubElement(p, _q(NS_SSV, typ), {"value": _ssv_text(value, typ, here)})
    return root


def _write_xml(root: ET.Element, path: Path) -> None:
    ET.indent(root, space="  ")
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(path, encoding="UTF-8", xml_declaration=True)


def write_ssv(
    params: dict[str, ParamValue],
    path: Path,
    name: str = "parameters",
    types: dict[str, str] | None = None,
) -> None:
    """Write ``params`` as an SSV 1.0 parameter set.

    The SSV type of each value is ``types[name]`` if given (use it, or floats, for Real
    variables: libcosim skips an ssv:Integer value bound to a Real variable), else taken from
    the Python type: bool -> Boolean, int -> Integer, float -> Real, str -> String.
    """
    path = Path(path)
    _write_xml(_parameter_set_element(params, name, types, str(path)), path)


# --------------------------------------------------------------------------------------------
# reading SSD / SSP


def _archive_dir(archive: Path) -> Path:
    """Extract an .ssp archive once into a cache folder named by its content hash."""
    try:
        digest = hashlib.sha256(archive.read_bytes()).hexdigest()[:16]
    except OSError as e:
        raise SspError(f"{archive}: cannot read file: {e.strerror or e}") from None
    target = Path(tempfile.gettempdir()) / "vbi-ssp" / digest
    if (target / SSD_NAME).is_file():
        return target
    if not zipfile.is_zipfile(archive):
        raise SspError(f"{archive}: not an SSP archive (not a zip file)")
    try:
        zf = zipfile.ZipFile(archive)
    except (zipfile.BadZipFile, OSError) as e:
        raise SspError(f"{archive}: not a readable SSP archive: {e}") from None
    with zf:
        names = zf.namelist()
        if SSD_NAME not in names:
            raise SspError(f"{archive}: archive has no {SSD_NAME} at its root")
        for member in names:
            p = PurePosixPath(member)
            if p.is_absolute() or ".." in p.parts:
                raise SspError(f"{archive}: archive member {member!r} points outside the archive")
        target.parent.mkdir(parents=True, exist_ok=True)
        # extract beside the target and rename, so that concurrent readers never see half a tree
        tmp = Path(tempfile.mkdtemp(prefix=digest + ".", dir=target.parent))
        try:
            zf.extractall(tmp)
        except (zipfile.BadZipFile, OSError) as e:
            shutil.rmtree(tmp, ignore_errors=True)
            raise SspError(f"{archive}: cannot extract the archive: {e}") from None
    try:
        os.rename(tmp, target)
    except OSError:  # another process won the race
        shutil.rmtree(tmp, ignore_errors=True)
    return target


def _ssd_path(path: Path) -> tuple[Path, Path]:
    """(the .ssd file to parse, the folder relative sources resolve against)."""
    if path.is_dir():
        ssd = path / SSD_NAME
        if not ssd.is_file():
            raise SspError(f"{path}: folder has no {SSD_NAME}")
        return ssd, path
    if not path.exists():
        raise SspError(f"{path}: file not found")
    if path.suffix.lower() == ".ssp":
        folder = _archive_dir(path)
        return folder / SSD_NAME, folder
    return path, path.parent


def _read_connectors(elem: ET.Element, where: str) -> list[Connector]:
    connectors = []
    seen = set()
    for c in elem.iterfind(f"{{{NS_SSD}}}Connectors/{{{NS_SSD}}}Connector"):
        name, kind = c.get("name"), c.get("kind")
        if not name:
            raise SspError(f"{where}: a connector has no name")
        if kind not in KINDS:
            raise SspError(
                f"{where}: connector {name!r} has kind {kind!r}, expected one of {KINDS}"
            )
        if name in seen:
            raise SspError(f"{where}: connector {name!r} is declared twice")
        seen.add(name)
        typ, unit = None, None
        for child in c:
            if child.tag.startswith("{" + NS_SSC + "}"):
                t = _local(child.tag)
                if t == "Binary":
                    raise SspError(f"{where}: connector {name!r}: Binary type is not supported")
                if t in TYPES:
                    typ, unit = t, child.get("unit")
        connectors.append(Connector(name=name, kind=kind, type=typ, unit=unit))
    return connectors


def _read_bindings(
    elem: ET.Element, base_dir: Path, where: str
) -> list[tuple[str, dict[str, ParamValue], str | None]]:
    """Every ParameterBinding of ``elem`` as (prefix, {name: value}, its .ssv file or None for
    inline values), in document order."""
    out = []
    for b in elem.iterfind(f"{{{NS_SSD}}}ParameterBindings/{{{NS_SSD}}}ParameterBinding"):
        btype = b.get("type", "application/x-ssp-parameter-set")
        if btype != "application/x-ssp-parameter-set":
            raise SspError(f"{where}: parameter binding type {btype!r} is not supported")
        if b.get("sourceBase", "SSD") != "SSD":
            raise SspError(f"{where}: parameter binding sourceBase='component' is not supported")
        if b.find(f"{{{NS_SSD}}}ParameterMapping") is not None:
            raise SspError(f"{where}: ssd:ParameterMapping is not supported")
        prefix = b.get("prefix", "")
        source = b.get("source")
        ssv_path = None
        if source:
            ssv_path = _source_to_path(source, base_dir, where)
            if not ssv_path.is_file():
                raise SspError(
                    f"{where}: parameter set {source!r} not found (looked at {ssv_path})"
                )
            params = read_ssv(ssv_path)
        else:
            sets = b.findall(f"{{{NS_SSD}}}ParameterValues/{{{NS_SSV}}}ParameterSet")
            if not sets:
                raise SspError(f"{where}: parameter binding has neither a source nor inline values")
            params = {}
            for s in sets:
                params.update(_parse_parameter_set(s, f"{where} (inline ParameterValues)"))
        out.append((prefix, params, None if ssv_path is None else str(ssv_path)))
    return out


def _read_step_size(
    annotations: ET.Element | None, where: str
) -> tuple[float | None, float | None]:
    """(our org.vbi.master stepSize, OSP FixedStepAlgorithm baseStepSize) from ssd:Annotations."""
    vbi = osp = None
    if annotations is None:
        return vbi, osp
    for a in annotations.iterfind(f"{{{NS_SSC}}}Annotation"):
        if a.get("type") == VBI_ANNOTATION:
            # the schema allows no extra attribute on ssc:Annotation, so we write stepSize on a
            # child element; we also read it from the Annotation itself, for hand-written files
            for e in [a, *a.iter()]:
                if e.get("stepSize") is not None:
                    vbi = _float(e.get("stepSize"), where, "org.vbi.master stepSize")
                    break
        elif a.get("type") == OSP_ANNOTATION:
            for e in a.iter():
                if _local(e.tag) == "FixedStepAlgorithm" and e.get("baseStepSize") is not None:
                    osp = _float(e.get("baseStepSize"), where, "OSP baseStepSize")
    return vbi, osp


def _check_fmu(comp: Component, where: str) -> None:
    fmu = comp.source_path
    if fmu is None or not fmu.is_file():
        raise SspError(f"{where}: FMU {comp.source!r} not found (looked at {fmu})")
    if not zipfile.is_zipfile(fmu):
        raise SspError(f"{where}: FMU {comp.source!r} is not an FMU (not a zip file): {fmu}")


def check_fmus(system: System) -> None:
    """Raise SspError for the first component whose FMU is missing or is not a zip file."""
    where = str(system.source or f"system {system.name!r}")
    for comp in system.components.values():
        _check_fmu(comp, f"{where}: component {comp.name!r}")


def read_system(path: str | Path, *, require_fmus: bool = False) -> System:
    """Read a system from an .ssd file, an .ssp archive, or a folder with SystemStructure.ssd.

    Component sources resolve against the SSD's folder (an .ssp is extracted once to a cache
    folder under the temp dir) into ``source_path``, whether or not the FMU exists yet, so
    that a caller can build missing FMUs first and then call `check_fmus`; with
    ``require_fmus`` that check runs here. Runs `check_system` before returning.

    Raises
    ------
    SspError
        On any problem with the files, with one line naming the file, element and value.
    """
    given = Path(path).resolve()
    ssd_file, base_dir = _ssd_path(given)
    where = str(given) if given == ssd_file else f"{given} ({ssd_file.name})"
    root = _parse_xml(None, where, ssd_file)
    if root.tag != _q(NS_SSD, "SystemStructureDescription"):
        raise SspError(
            f"{where}: root element is {root.tag!r}, expected ssd:SystemStructureDescription "
            f"in namespace {NS_SSD}"
        )
    sys_elem = root.find(_q(NS_SSD, "System"))
    if sys_elem is None:
        raise SspError(f"{where}: no ssd:System element")
    sys_name = sys_elem.get("name") or root.get("name") or ssd_file.stem

    components: dict[str, Component] = {}
    elements = sys_elem.find(_q(NS_SSD, "Elements"))
    for e in [] if elements is None else list(elements):
        kind = _local(e.tag)
        ename = e.get("name", "")
        if kind != "Component":
            raise SspError(f"{where}: element {ename!r}: ssd:{kind} is not supported (flat only)")
        here = f"{where}: component {ename!r}"
        if not ename:
            raise SspError(f"{where}: a component has no name")
        if ename in components:
            raise SspError(f"{here} is declared twice")
        ctype = e.get("type", FMU_MIME)
        if ctype != FMU_MIME:
            raise SspError(f"{here}: type {ctype!r} is not supported, only {FMU_MIME}")
        impl = e.get("implementation", "any")
        if impl == "ModelExchange":
            raise SspError(f"{here}: implementation='ModelExchange' is not supported")
        source = e.get("source")
        if not source:
            raise SspError(f"{here}: no source attribute")
        fmu = _source_to_path(source, base_dir, here)
        comp = Component(ename, source, fmu, _read_connectors(e, here), {})
        if require_fmus:
            _check_fmu(comp, here)
        for prefix, params, origin in _read_bindings(e, base_dir, here):
            comp.parameters.update({prefix + k: v for k, v in params.items()})
            comp.parameter_sources.update({prefix + k: origin or where for k in params})
        components[ename] = comp

    # system-level bindings come last: SSP gives the higher hierarchy level precedence
    for prefix, params, origin in _read_bindings(
        sys_elem, base_dir, f"{where}: system {sys_name!r}"
    ):
        for k, v in params.items():
            full = prefix + k
            cname, dot, var = full.partition(".")
            if not dot or cname not in components:
                raise SspError(
                    f"{where}: system parameter {full!r} names no component "
                    "(system-level names are 'Component.variable')"
                )
            components[cname].parameters[var] = v
            components[cname].parameter_sources[var] = origin or where

    connections = []
    cons = sys_elem.find(_q(NS_SSD, "Connections"))
    for c in [] if cons is None else cons.iterfind(_q(NS_SSD, "Connection")):
        for attr in ("startConnector", "endConnector"):
            if not c.get(attr):
                raise SspError(f"{where}: a connection has no {attr}")
        factor, offset = 1.0, 0.0
        for child in c:
            t = _local(child.tag)
            if t == "LinearTransformation":
                factor = _float(child.get("factor", "1.0"), where, "LinearTransformation factor")
                offset = _float(child.get("offset", "0.0"), where, "LinearTransformation offset")
            elif t.endswith("MappingTransformation"):
                raise SspError(f"{where}: connection transformation {t} is not supported")
        connections.append(
            Connection(
                c.get("startElement", ""),
                c.get("startConnector", ""),
                c.get("endElement", ""),
                c.get("endConnector", ""),
                factor,
                offset,
            )
        )

    start_time, stop_time, step_size = 0.0, None, None
    exp = root.find(_q(NS_SSD, "DefaultExperiment"))
    vbi = osp = None
    if exp is not None:
        start_time = _float(exp.get("startTime", "0.0"), where, "DefaultExperiment startTime")
        if exp.get("stopTime") is not None:
            stop_time = _float(exp.get("stopTime"), where, "DefaultExperiment stopTime")
        vbi, osp = _read_step_size(exp.find(_q(NS_SSD, "Annotations")), where)
    if vbi is None and osp is None:
        vbi, osp = _read_step_size(root.find(_q(NS_SSD, "Annotations")), where)
    step_size = vbi if vbi is not None else osp

    system = System(
        name=sys_name,
        components=components,
        connections=connections,
        start_time=start_time,
        stop_time=stop_time,
        step_size=step_size,
        source=given,
        base_dir=base_dir,
        connectors=_read_connectors(sys_elem, f"{where}: system {sys_name!r}"),
    )
    check_system(system, where=where)
    return system


# --------------------------------------------------------------------------------------------
# structural checks


_STARTS = {"output", "calculatedParameter", "inout"}  # kinds that can feed a component input
_ENDS = {"input", "parameter", "inout"}


def check_system(system: System, where: str | None = None) -> None:
    """Check the structure of ``system`` without its FMUs.

    Checks: every connection names a known component and connector; data flows from an
    output (or calculatedParameter) to an input (or parameter), or through a system connector
    of the same kind; both ends have the same type and, where both declare one, the same
    unit (we convert no units); a linear transformation joins Real connectors only; no input
    is fed twice; the default experiment is consistent. Connectors without a declared type
    are skipped by the type check (the master checks them against the FMUs).

    Raises
    ------
    SspError
        The first problem found, in one line.
    """
    where = where or str(system.source or f"system {system.name!r}")
    own = {c.name: c for c in system.connectors}

    def lookup(element: str, connector: str, side: str, conn: Connection) -> Connector:
        label = f"{where}: connection {_label(conn)}"
        if element:
            comp = system.components.get(element)
            if comp is None:
                raise SspError(f"{label}: {side} element {element!r} is not a component")
            c = comp.connector(connector)
            if c is None:
                raise SspError(f"{label}: component {element!r} has no connector {connector!r}")
            return c
        if connector not in own:
            raise SspError(f"{label}: the system has no connector {connector!r}")
        return own[connector]

    fed: dict[tuple[str, str], Connection] = {}
    for conn in system.connections:
        label = f"{where}: connection {_label(conn)}"
        a = lookup(conn.start_element, conn.start_connector, "start", conn)
        b = lookup(conn.end_element, conn.end_connector, "end", conn)
        # a system connector seen from inside acts the opposite way: its input feeds components
        a_ok = a.kind in ({"input", "parameter", "inout"} if not conn.start_element else _STARTS)
        b_ok = b.kind in (
            {"output", "calculatedParameter", "inout"} if not conn.end_element else _ENDS
        )
        if not a_ok:
            raise SspError(
                f"{label}: start connector has kind {a.kind!r}; a connection must start at an "
                "output (or calculatedParameter) and end at an input (or parameter)"
            )
        if not b_ok:
            raise SspError(
                f"{label}: end connector has kind {b.kind!r}; a connection must start at an "
                "output (or calculatedParameter) and end at an input (or parameter)"
            )
        if a.type and b.type and a.type != b.type:
            raise SspError(f"{label}: type mismatch {a.type} -> {b.type}")
        if a.unit and b.unit and a.unit != b.unit:
            raise SspError(
                f"{label}: unit mismatch {a.unit!r} -> {b.unit!r} (no unit conversion is done)"
            )
        if (conn.factor != 1.0 or conn.offset != 0.0) and "Real" not in (a.type, b.type):
            if a.type or b.type:
                raise SspError(f"{label}: a LinearTransformation needs Real connectors")
        if not (math.isfinite(conn.factor) and math.isfinite(conn.offset)):
            raise SspError(f"{label}: LinearTransformation factor/offset must be finite")
        key = (conn.end_element, conn.end_connector)
        if key in fed:
            raise SspError(f"{label}: input already fed by connection {_label(fed[key])}")
        fed[key] = conn

    if not math.isfinite(system.start_time):
        raise SspError(f"{where}: DefaultExperiment startTime {system.start_time!r} is not finite")
    if system.stop_time is not None and not system.stop_time > system.start_time:
        raise SspError(
            f"{where}: DefaultExperiment stopTime {system.stop_time!r} must be greater than "
            f"startTime {system.start_time!r}"
        )
    if system.step_size is not None and not (
        math.isfinite(system.step_size) and system.step_size > 0
    ):
        raise SspError(f"{where}: step size {system.step_size!r} must be a positive number")


def _label(conn: Connection) -> str:
    a = (
        f"{conn.start_element}.{conn.start_connector}"
        if conn.start_element
        else conn.start_connector
    )
    b = f"{conn.end_element}.{conn.end_connector}" if conn.end_element else conn.end_connector
    return f"{a} -> {b}"


# --------------------------------------------------------------------------------------------
# units: SSP wants every unit used by a connector defined in ssd:Units with its SI exponents

_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
# symbol -> (factor to SI, exponents over _BASE)
_SYMBOLS: dict[str, tuple[float, tuple[int, ...]]] = {
    "kg": (1.0, (1, 0, 0, 0, 0, 0, 0, 0)),
    "g": (1e-3, (1, 0, 0, 0, 0, 0, 0, 0)),
    "t": (1e3, (1, 0, 0, 0, 0, 0, 0, 0)),
    "m": (1.0, (0, 1, 0, 0, 0, 0, 0, 0)),
    "km": (1e3, (0, 1, 0, 0, 0, 0, 0, 0)),
    "mm": (1e-3, (0, 1, 0, 0, 0, 0, 0, 0)),
    "s": (1.0, (0, 0, 1, 0, 0, 0, 0, 0)),
    "h": (3600.0, (0, 0, 1, 0, 0, 0, 0, 0)),
    "A": (1.0, (0, 0, 0, 1, 0, 0, 0, 0)),
    "K": (1.0, (0, 0, 0, 0, 1, 0, 0, 0)),
    "mol": (1.0, (0, 0, 0, 0, 0, 1, 0, 0)),
    "cd": (1.0, (0, 0, 0, 0, 0, 0, 1, 0)),
    "rad": (1.0, (0, 0, 0, 0, 0, 0, 0, 1)),
    "N": (1.0, (1, 1, -2, 0, 0, 0, 0, 0)),
    "kN": (1e3, (1, 1, -2, 0, 0, 0, 0, 0)),
    "Pa": (1.0, (1, -1, -2, 0, 0, 0, 0, 0)),
    "J": (1.0, (1, 2, -2, 0, 0, 0, 0, 0)),
    "W": (1.0, (1, 2, -3, 0, 0, 0, 0, 0)),
    "Hz": (1.0, (0, 0, -1, 0, 0, 0, 0, 0)),
    "cycle": (1.0, (0, 0, 0, 0, 0, 0, 0, 0)),  # the paper's PSD unit m^3/cycle
    "1": (1.0, (0, 0, 0, 0, 0, 0, 0, 0)),
}
_TOKEN = re.compile(r"^([A-Za-z]+|1)(-?\d+)?$")


def _unit_definition(unit: str) -> tuple[float, tuple[int, ...]] | None:
    """Factor and SI exponents of a unit such as 'm/s2', 'N.s/m' or 'kg.m2'; None if unknown."""
    factor, exps = 1.0, [0] * len(_BASE)
    num, *dens = unit.replace("*", ".").replace("^", "").split("/")
    for sign, part in [(1, num)] + [(-1, d) for d in dens]:
        for tok in filter(None, part.split(".")):
            m = _TOKEN.match(tok)
            if not m or m.group(1) not in _SYMBOLS:
                return None
            f, e = _SYMBOLS[m.group(1)]
            n = sign * int(m.group(2) or 1)
            factor *= f**n
            exps = [x + n * y for x, y in zip(exps, e, strict=True)]
    return factor, tuple(exps)


# --------------------------------------------------------------------------------------------
# writing


def _fmu_variable_types(fmu: Path | None) -> dict[str, str]:
    """{variable name: FMI type} from an FMU's modelDescription.xml ({} if unreadable)."""
    if fmu is None or not zipfile.is_zipfile(fmu):
        return {}
    try:
        with zipfile.ZipFile(fmu) as zf:
            md = ET.fromstring(zf.read("modelDescription.xml"))
    except (KeyError, OSError, ET.ParseError):
        return {}
    types = {}
    for sv in md.iterfind("ModelVariables/ScalarVariable"):
        for child in sv:
            if child.tag in TYPES:
                types[sv.get("name", "")] = child.tag
    return types


def _connector_element(parent: ET.Element, c: Connector, where: str) -> None:
    if c.type is None:
        raise SspError(
            f"{where}: connector {c.name!r} has no type; libcosim needs one on every connector"
        )
    if c.kind not in KINDS:
        raise SspError(f"{where}: connector {c.name!r} has kind {c.kind!r}")
    e = ET.SubElement(parent, _q(NS_SSD, "Connector"), {"name": c.name, "kind": c.kind})
    attrs = {}
    if c.type == "Real" and c.unit:
        attrs["unit"] = c.unit
    if c.type == "Enumeration":
        raise SspError(f"{where}: connector {c.name!r}: Enumeration connectors are not written")
    ET.SubElement(e, _q(NS_SSC, c.type), attrs)


def _ssd_tree(
    system: System,
    sources: dict[str, str],
    bindings: dict[str, ET.Element | str],
    keep_unconnected_inputs: bool,
) -> ET.Element:
    """The SSD element tree; ``sources`` and ``bindings`` are per component name."""
    where = f"system {system.name!r}"
    root = ET.Element(
        _q(NS_SSD, "SystemStructureDescription"),
        {"version": "1.0", "name": system.name, "generationTool": "vbi-cosim orchestrator.ssp"},
    )
    sys_elem = ET.SubElement(root, _q(NS_SSD, "System"), {"name": system.name})
    if system.connectors:
        cs = ET.SubElement(sys_elem, _q(NS_SSD, "Connectors"))
        for c in system.connectors:
            _connector_element(cs, c, where)
    fed = {(c.end_element, c.end_connector) for c in system.connections}
    units: dict[str, None] = {}
    elements = ET.SubElement(sys_elem, _q(NS_SSD, "Elements"))
    for comp in system.components.values():
        here = f"{where}: component {comp.name!r}"
        e = ET.SubElement(
            elements, _q(NS_SSD, "Component"), {"name": comp.name, "source": sources[comp.name]}
        )
        # fmpy.ssp drives every declared input connector (0.0 if unconnected) and mis-wires an
        # unconnected one, so by default we declare only the inputs that are connected
        conns = [
            c
            for c in comp.connectors
            if keep_unconnected_inputs or c.kind != "input" or (comp.name, c.name) in fed
        ]
        if conns:
            cs = ET.SubElement(e, _q(NS_SSD, "Connectors"))
            for c in conns:
                _connector_element(cs, c, here)
                if c.type == "Real" and c.unit:
                    units[c.unit] = None
        binding = bindings.get(comp.name)
        if binding is not None:
            pbs = ET.SubElement(e, _q(NS_SSD, "ParameterBindings"))
            if isinstance(binding, str):
                ET.SubElement(pbs, _q(NS_SSD, "ParameterBinding"), {"source": binding})
            else:
                pb = ET.SubElement(pbs, _q(NS_SSD, "ParameterBinding"))
                ET.SubElement(pb, _q(NS_SSD, "ParameterValues")).append(binding)
    for c in system.connectors:
        if c.type == "Real" and c.unit:
            units[c.unit] = None
    if system.connections:
        cons = ET.SubElement(sys_elem, _q(NS_SSD, "Connections"))
        for conn in system.connections:
            attrs = {}
            if conn.start_element:
                attrs["startElement"] = conn.start_element
            attrs["startConnector"] = conn.start_connector
            if conn.end_element:
                attrs["endElement"] = conn.end_element
            attrs["endConnector"] = conn.end_connector
            ce = ET.SubElement(cons, _q(NS_SSD, "Connection"), attrs)
            if conn.factor != 1.0 or conn.offset != 0.0:
                ET.SubElement(
                    ce,
                    _q(NS_SSC, "LinearTransformation"),
                    {"factor": _fmt_real(conn.factor), "offset": _fmt_real(conn.offset)},
                )
    if units:
        us = ET.SubElement(root, _q(NS_SSD, "Units"))
        for u in units:
            d = _unit_definition(u)
            if d is None:
                raise SspError(
                    f"{where}: unit {u!r} is not one we can define in ssd:Units "
                    f"(use SI symbols such as m, s, kg, N, Pa, rad, e.g. 'm/s2', 'N.s/m')"
                )
            factor, exps = d
            ue = ET.SubElement(us, _q(NS_SSC, "Unit"), {"name": u})
            base = {k: str(v) for k, v in zip(_BASE, exps, strict=True) if v}
            if factor != 1.0:
                base["factor"] = _fmt_real(factor)
            ET.SubElement(ue, _q(NS_SSC, "BaseUnit"), base)
    exp = ET.SubElement(
        root, _q(NS_SSD, "DefaultExperiment"), {"startTime": _fmt_real(system.start_time)}
    )
    if system.stop_time is not None:
        exp.set("stopTime", _fmt_real(system.stop_time))
    if system.step_size is not None:
        anns = ET.SubElement(exp, _q(NS_SSD, "Annotations"))
        a = ET.SubElement(anns, _q(NS_SSC, "Annotation"), {"type": VBI_ANNOTATION})
        ET.SubElement(a, _q(NS_VBI, "Master"), {"stepSize": _fmt_real(system.step_size)})
        # libcosim's from_ssp_file needs an algorithm when it is given no step size
        a = ET.SubElement(anns, _q(NS_SSC, "Annotation"), {"type": OSP_ANNOTATION})
        alg = ET.SubElement(a, _q(NS_OSP, "Algorithm"))
        ET.SubElement(
            alg, _q(NS_OSP, "FixedStepAlgorithm"), {"baseStepSize": _fmt_real(system.step_size)}
        )
    return root


def _parameter_types(comp: Component) -> dict[str, str]:
    types = _fmu_variable_types(comp.source_path)
    types.update({c.name: c.type for c in comp.connectors if c.type})
    return types


def _fmu_name(comp: Component) -> str:
    if comp.source_path is not None:
        return comp.source_path.name
    return PurePosixPath(unquote(urlsplit(comp.source).path)).name


def write_ssd(
    system: System,
    path: Path,
    fmu_dir_rel: str | None = "resources",
    *,
    keep_unconnected_inputs: bool = False,
) -> None:
    """Write ``system`` as an SSD file, parameters inline in each component's binding.

    Each component's source becomes ``f"{fmu_dir_rel}/{fmu file name}"`` (a path relative to
    the SSD, with forward slashes); ``fmu_dir_rel=None`` keeps ``component.source`` as it is.
    Unconnected input connectors are left out unless ``keep_unconnected_inputs`` (fmpy.ssp
    forces declared inputs to 0.0 and wires an unconnected one to a wrong output).
    """
    path = Path(path)
    check_system(system)
    sources, bindings = {}, {}
    for comp in system.components.values():
        if fmu_dir_rel is None:
            sources[comp.name] = comp.source
        else:
            rel = fmu_dir_rel.strip("/").replace("\\", "/")
            sources[comp.name] = (
                f"{rel}/{_fmu_name(comp)}" if rel not in ("", ".") else _fmu_name(comp)
            )
        if comp.parameters:
            bindings[comp.name] = _parameter_set_element(
                comp.parameters, comp.name, _parameter_types(comp), f"component {comp.name!r}"
            )
    _write_xml(_ssd_tree(system, sources, bindings, keep_unconnected_inputs), path)


def write_ssp(system: System, path: Path, *, keep_unconnected_inputs: bool = False) -> Path:
    """Write ``system`` as an .ssp archive and return its path.

    The archive holds SystemStructure.ssd at its root and, under resources/, every distinct
    FMU once and one ``<component>.ssv`` per component with parameters (bound by a
    component-level ParameterBinding, names relative to the component).
    """
    path = Path(path)
    check_system(system)
    sources: dict[str, str] = {}
    bindings: dict[str, ET.Element | str] = {}
    fmus: dict[Path, str] = {}  # FMU file -> name inside the archive
    ssvs: dict[str, bytes] = {}
    used: set[str] = set()
    for comp in system.components.values():
        here = f"{path}: component {comp.name!r}"
        if comp.source_path is None or not comp.source_path.is_file():
            raise SspError(f"{here}: FMU {comp.source!r} not found, cannot bundle it")
        fmu = comp.source_path.resolve()
        if fmu not in fmus:
            stem, name, i = fmu.stem, fmu.name, 1
            while f"resources/{name}" in used:  # two different FMUs with one file name
                i += 1
                name = f"{stem}_{i}.fmu"
            fmus[fmu] = f"resources/{name}"
            used.add(fmus[fmu])
        sources[comp.name] = fmus[fmu]
        if comp.parameters:
            base = re.sub(r"[^A-Za-z0-9_.-]", "_", comp.name)
            name, i = f"resources/{base}.ssv", 1
            while name in used:
                i += 1
                name = f"resources/{base}_{i}.ssv"
            used.add(name)
            elem = _parameter_set_element(comp.parameters, comp.name, _parameter_types(comp), here)
            ET.indent(elem, space="  ")
            ssvs[name] = ET.tostring(elem, encoding="UTF-8", xml_declaration=True)
            bindings[comp.name] = name
    ssd = _ssd_tree(system, sources, bindings, keep_unconnected_inputs)
    ET.indent(ssd, space="  ")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(SSD_NAME, ET.tostring(ssd, encoding="UTF-8", xml_declaration=True))
        for fmu, arcname in fmus.items():
            zf.write(fmu, arcname, compress_type=zipfile.ZIP_STORED)  # FMUs are zips already
        for arcname, data in ssvs.items():
            zf.writestr(arcname, data)
    os.replace(tmp, path)
    return path
