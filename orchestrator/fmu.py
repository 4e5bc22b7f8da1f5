"""Load FMI 2.0 (and 3.0) co-simulation FMUs through fmpy; batched get/set by value references.

``FmuInstance`` is one instance of one FMU in a co-simulation. ``Batch`` holds the value
references of a list of variables of one type and the numpy array their values live in (its
own, or a slice of a larger array the master shares between instances), prepared once, so the
master's per-step get/set is one raw FMI call per type: the FMU's C functions called through
ctypes on those addresses, without fmpy's Python wrappers, and a set is skipped when the values
have not changed since the last one. ``TextBatch`` does the same for String variables (their
values are Python strings, copied out of the FMU at each get). Log messages of the FMU are
collected per instance, so that an error names what the FMU itself said.

What the master does with each FMI status a call returns (docs/master.md has the table):
fmi2OK and fmi2Warning go on; fmi2Discard from doStep ends the run cleanly when the FMU says
it terminated the simulation (``FmuTerminated``) and is ``StepDiscarded`` otherwise; fmi2Error,
fmi2Fatal and fmi2Pending stop the run with a ``VbiError``. After fmi2Error an instance is only
freed (not terminated), after fmi2Fatal no function of its FMU is called again.
"""

from __future__ import annotations

import atexit
import ctypes
import shutil
import tempfile
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, platform, read_model_description, supported_platforms
from fmpy.fmi1 import FMICallException

from orchestrator.errors import VbiError, describe_os_error

TYPES = ("Real", "Integer", "Boolean", "String")
_STATUS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]
_DISCARD, _ERROR, _FATAL, _PENDING = 2, 3, 4, 5
_TERMINATED, _LAST_SUCCESSFUL_TIME = 3, 2  # fmi2StatusKind: fmi2Terminated, fmi2LastSuccessfulTime
#: numpy type of the values of each variable type (String: Python str objects)
DTYPES: dict[str, Any] = {"Real": np.float64, "Integer": np.int32, "Boolean": np.int32,
                          "String": object}  # fmt: skip


class FmuTerminated(Exception):
    """An FMU ended the simulation: its doStep returned fmi2Discard and
    fmi2GetBooleanStatus(fmi2Terminated) said true.

    Not an error: the master ends the run cleanly. ``time`` is where the refused step began,
    ``last_successful_time`` what the FMU reports it reached (fmi2LastSuccessfulTime; ``time``
    when it cannot say), ``message`` what it logged.
    """

    def __init__(self, instance: str, time: float, last_successful_time: float, message: str):
        super().__init__(
            f"instance '{instance}' ended the simulation at t={last_successful_time:g} s"
            + (f": {message}" if message else "")
        )
        self.instance = instance
        self.time = time
        self.last_successful_time = last_successful_time
        self.message = message


class StepDiscarded(VbiError):
    """doStep returned fmi2Discard without ending the simulation: the step was not taken.

    Not a failure of the FMU (it may be able to go on with a shorter step); a fixed-step master
    cannot, so the run stops here.
    """


@dataclass(frozen=True)
class Variable:
    """What the master needs of one model variable."""

    name: str
    value_reference: int
    type: str  # Real | Integer | Boolean | String (Enumeration is read as Integer)
    causality: str
    variability: str
    unit: str | None
    start: Any
    description: str
    #: an Enumeration's items, {name: value}; empty for every other type
    items: dict[str, int] = field(default_factory=dict)

    def enumeration_value(self, value: Any) -> Any:
        """An Enumeration's item name as its value (``"high"`` -> 2); anything else as given."""
        if self.items and isinstance(value, str) and value.strip() in self.items:
            return self.items[value.strip()]
        return value


def _variable_type(v: Any) -> str:
    if v.type in ("Real", "Float64", "Float32"):
        return "Real"
    if v.type in ("Integer", "Enumeration", "Int32", "Int64", "Int16", "Int8", "UInt32"):
        return "Integer"
    return v.type


class FmuDescription:
    """The parts of an FMU's modelDescription the master uses, read once per file (and
    version of it) per process: a study describes the same FMUs for every case."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise VbiError(f"{self.path}: FMU file not found")
        stat = self.path.stat()
        key = (self.path.resolve(), stat.st_mtime_ns, stat.st_size)
        known = _DESCRIBED.get(key)
        if known is None:
            self._read()
            _DESCRIBED[key] = {k: v for k, v in vars(self).items() if k != "path"}
        else:
            vars(self).update(known)
        #: an instance returned fmi2Fatal: no function of this FMU may be called again
        self.fatal = False

    def _read(self) -> None:
        if not zipfile.is_zipfile(self.path):
            raise VbiError(f"{self.path}: not an FMU (not a zip archive)")
        version = _fmi_version(self.path)
        if version not in ("2.0", "3.0"):
            raise VbiError(f"{self.path}: FMI version {version} is not supported (2.0 or 3.0 only)")
        try:
            md = read_model_description(str(self.path), validate=False)
        except Exception as exc:  # fmpy raises plain Exceptions for a bad modelDescription
            raise VbiError(f"{self.path}: cannot read modelDescription.xml: {exc}") from exc
        if md.fmiVersion not in ("2.0", "3.0"):
            raise VbiError(
                f"{self.path}: FMI version {md.fmiVersion} is not supported (2.0 or 3.0 only)"
            )
        if md.coSimulation is None:
            raise VbiError(f"{self.path}: not a co-simulation FMU (Model Exchange only)")
        platforms = supported_platforms(str(self.path))
        # fmpy names an FMI 3.0 FMU's binaries/x86_64-linux folder "linux64" too
        here = platform if md.fmiVersion == "2.0" else _fmi3_platform()
        if here not in platforms and platform not in platforms:
            raise VbiError(
                f"{self.path}: FMU has binaries for {', '.join(platforms) or 'no platform'}, "
                f"not for this machine ({here})"
            )
        self.model_description = md
        self.fmi_version = md.fmiVersion
        self.model_identifier = md.coSimulation.modelIdentifier
        self.can_get_set_state = bool(getattr(md.coSimulation, "canGetAndSetFMUstate", False))
        self.variable_step = bool(
            getattr(md.coSimulation, "canHandleVariableCommunicationStepSize", False)
        )
        unit_of = {}
        self.variables: dict[str, Variable] = {}
        for v in md.modelVariables:
            unit = v.unit if getattr(v, "unit", None) else None
            if unit is None and getattr(v, "declaredType", None) is not None:
                unit = getattr(v.declaredType, "unit", None)
            unit_of[v.name] = unit
            items = {}
            if v.type == "Enumeration" and getattr(v, "declaredType", None) is not None:
                items = {i.name: int(i.value) for i in getattr(v.declaredType, "items", [])}
            self.variables[v.name] = Variable(
                v.name,
                v.valueReference,
                _variable_type(v),
                v.causality,
                v.variability,
                unit,
                v.start,
                v.description or "",
                items,
            )
        self.feedthrough_outputs = _feedthrough_outputs(md)

    def variable(self, name: str, where: str = "") -> Variable:
        """The variable called ``name``, or a VbiError naming the FMU and the variable."""
        try:
            return self.variables[name]
        except KeyError:
            raise VbiError(
                f"{where or self.path.name}: FMU {self.path.name} has no variable {name!r}"
            ) from None


_DESCRIBED: dict[tuple[Path, int, int], dict[str, Any]] = {}


# One FMI 2.0 callback struct and logger for the whole process. fmpy's printf-formatting
# logger proxy keeps a single global target, so a logger per instance would send every message
# to the instance created last, and crash the process once that instance's logger is garbage
# collected. The one logger dispatches on the instance name; messages of instances it does not
# know (FMUs loaded with fmpy directly) are printed as fmpy prints them.
_LOG_SINKS: dict[str, Callable[[int, str], Any]] = {}
_CALLBACKS: Any = None


def _dispatch_log(component: Any, instance: bytes, status: int, category: bytes, msg: bytes):
    text = msg.decode("utf-8", "replace") if msg else ""
    sink = _LOG_SINKS.get(instance.decode("utf-8", "replace") if instance else "")
    if sink is None:
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        print(f"[{label}] {text}")
    else:
        sink(status, text)


def log_callbacks(instance_name: str, sink: Callable[[int, str], Any]) -> Any:
    """The process-wide fmi2CallbackFunctions, with ``sink(status, message)`` receiving the log
    messages of the instance called ``instance_name`` (pass to FMU2Slave.instantiate)."""
    global _CALLBACKS
    if _CALLBACKS is None:
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )
        from fmpy.logging import addLoggerProxy

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(_dispatch_log)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(callbacks))  # formats the FMU's printf-style messages
        _CALLBACKS = callbacks  # lives as long as the process, and so do its callables
    _LOG_SINKS[instance_name] = sink
    return _CALLBACKS


def forget_log(instance_name: str, sink: Callable[[int, str], Any]) -> None:
    """Stop collecting the messages of an instance (if ``sink`` is still its sink)."""
    if _LOG_SINKS.get(instance_name) is sink:
        del _LOG_SINKS[instance_name]


_EXTRACTED: dict[tuple[Path, float], Path] = {}


def _extracted(path: Path) -> Path:
    """One extraction per FMU file (and modification time) per process, removed at exit.

    An archive that cannot be unpacked (a damaged member, a full disk) is a VbiError naming
    the FMU file and the reason; what was unpacked of it is removed.
    """
    key = (Path(path).resolve(), Path(path).stat().st_mtime)
    if key not in _EXTRACTED:
        if not _EXTRACTED:
            atexit.register(lambda: [shutil.rmtree(d, True) for d in _EXTRACTED.values()])
        folder: Path | None = None
        try:
            folder = Path(tempfile.mkdtemp(prefix="vbi_fmu_"))
            extract(str(path), unzipdir=str(folder))
        except (OSError, zipfile.BadZipFile, zlib.error, EOFError, ValueError) as exc:
            if folder is not None:
                shutil.rmtree(folder, ignore_errors=True)
            reason = describe_os_error(exc) if isinstance(exc, OSError) else str(exc)
            raise VbiError(f"{path}: cannot unpack the FMU: {reason}") from exc
        _EXTRACTED[key] = folder
    return _EXTRACTED[key]


def _fmi_version(path: Path) -> str:
    """The fmiVersion attribute of the modelDescription, read before fmpy parses it."""
    import xml.etree.ElementTree as ET

    try:
        with zipfile.ZipFile(path) as zf:
            root = ET.fromstring(zf.read("modelDescription.xml"))
    except KeyError:
        raise VbiError(f"{path}: no modelDescription.xml in the FMU") from None
    except ET.ParseError as exc:
        raise VbiError(f"{path}: modelDescription.xml is not valid XML: {exc}") from None
    return root.get("fmiVersion", "unknown")


def _fmi3_platform() -> str:
    from fmpy import platform_tuple

    return platform_tuple


def _feedthrough_outputs(md: Any) -> set[str]:
    """Outputs that depend directly on an input (no ``dependencies`` list counts as yes)."""
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    result = set()
    for unknown in md.outputs:
        deps = unknown.dependencies
        if deps is None:
            if inputs:
                result.add(unknown.variable.name)
        elif any(d.causality == "input" for d in deps):
            result.add(unknown.variable.name)
    return result


class _Sending:
    """What a set does with a batch's values: skip what was sent last (``unchanged``, each
    batch's own comparison), forget it after a state was set back."""

    n: int
    values: np.ndarray
    _sent: Any

    def unchanged(self) -> bool:
        raise NotImplementedError

    def forget_sent(self) -> None:
        """The next ``unchanged`` is False (after the FMU's state was set back)."""
        self._sent = None

    def to_send(self, values: np.ndarray | None) -> bool:
        """Take ``values`` (if given) as the batch's values; whether a set must send them
        (there are variables, and the values differ from the last ones sent)."""
        if values is not None:
            self.values[:] = values
        return self.n > 0 and not self.unchanged()


class Batch(_Sending):
    """Value references of variables of one type, with the array their values land in.

    ``values`` is the numpy array (float64 for Real, int32 for Integer and Boolean); pass
    ``values`` to use a slice of a larger array. ``vr`` and ``buffer`` are ctypes views of the
    references and the values, ``vr_address`` and ``address`` their addresses for raw calls.
    """

    _DTYPES = {"Real": np.float64, "Integer": np.int32, "Boolean": np.int32}
    _CTYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int}

    def __init__(self, vtype: str, vrs: list[int], values: np.ndarray | None = None) -> None:
        if vtype not in self._CTYPES:
            raise VbiError(f"cannot exchange variables of type {vtype} at every step")
        self.type = vtype
        self.n = len(vrs)
        self.key = tuple(int(v) for v in vrs)  # what an in-process slave's plans are keyed by
        self._vr = np.array(vrs, dtype=np.uint32)
        if values is None:
            values = np.zeros(self.n, dtype=self._DTYPES[vtype])
        if values.dtype != self._DTYPES[vtype] or values.shape != (self.n,):
            raise ValueError(f"Batch values must be ({self.n},) {self._DTYPES[vtype]}")
        if not values.flags.c_contiguous:
            raise ValueError("Batch values must be a contiguous array")
        self.values = values
        n = max(self.n, 1)  # ctypes views of the numpy memory (fmpy's wrappers take these)
        self.vr = (ctypes.c_uint * self.n).from_address(self._vr.ctypes.data) if self.n else None
        self.buffer = (self._CTYPES[vtype] * n).from_address(values.ctypes.data)
        self.vr_address = self._vr.ctypes.data
        self.address = values.ctypes.data
        self._sent: bytes | None = None  # the values last set, for skipping repeats
        # the compiled step's record of the same (orchestrator/compiled_step.py)
        self.sent_valid = np.zeros(1, dtype=np.int32)

    def forget_sent(self) -> None:
        """The next set sends, from Python or from the compiled step."""
        super().forget_sent()
        self.sent_valid[0] = 0

    def hand_sent_to(self, sent: np.ndarray) -> None:
        """From now on the compiled step (orchestrator/compiled_step.py) sets this batch and
        keeps the values it set last in ``sent`` (``sent_valid``): start it from ours."""
        if self._sent is not None:
            sent[:] = np.frombuffer(self._sent, dtype=self.values.dtype)
            self.sent_valid[0] = 1

    def unchanged(self) -> bool:
        """Whether ``values`` equal those of the last call, bit for bit (and remember them if
        not). The bytes of a batch compare faster than any numpy or ctypes call returns."""
        now = self.values.tobytes()
        if now == self._sent:
            return True
        self._sent = now
        return False


class TextBatch(_Sending):
    """Value references of String variables, with the array of Python strings they land in.

    As ``Batch``, but ``values`` is a numpy array of ``str`` objects, and ``buffer`` the
    ``fmi2String`` (char pointer) array of the FMI call: a get copies the FMU's strings out of
    it (their memory is the FMU's, valid only until its next call), a set encodes ``values``
    into it (UTF-8). A set of the same strings as the last one is skipped.
    """

    type = "String"

    def __init__(self, vrs: list[int], values: np.ndarray | None = None) -> None:
        self.n = len(vrs)
        self.key = tuple(int(v) for v in vrs)
        self._vr = np.array(vrs, dtype=np.uint32)
        if values is None:
            values = np.full(self.n, "", dtype=object)
        if values.dtype != object or values.shape != (self.n,):
            raise ValueError(f"TextBatch values must be ({self.n},) object")
        self.values = values
        self.vr = (ctypes.c_uint * self.n).from_address(self._vr.ctypes.data) if self.n else None
        self.buffer = (ctypes.c_char_p * max(self.n, 1))()
        self.vr_address = self._vr.ctypes.data
        self.address = ctypes.addressof(self.buffer)
        self._sent: list[str] | None = None

    def unchanged(self) -> bool:
        """Whether ``values`` equal those of the last call (and remember them if not)."""
        now = self.values.tolist()
        if now == self._sent:
            return True
        self._sent = now
        return False

    def encode(self) -> None:
        """Put ``values`` into ``buffer`` as UTF-8 (the array keeps the bytes alive)."""
        for k, text in enumerate(self.values):
            self.buffer[k] = str(text).encode("utf-8")

    def decode(self) -> None:
        """Copy the strings ``buffer`` points at into ``values`` (a null pointer is '')."""
        for k in range(self.n):
            raw = self.buffer[k]
            self.values[k] = raw.decode("utf-8", "replace") if raw is not None else ""


AnyBatch = Batch | TextBatch


def new_batch(vtype: str, vrs: list[int], values: np.ndarray | None = None) -> AnyBatch:
    """The batch for variables of type ``vtype``: a ``TextBatch`` for String, else a ``Batch``."""
    if vtype == "String":
        return TextBatch(vrs, values)
    return Batch(vtype, vrs, values)


class _RawFmi2:
    """The FMI 2.0 functions of a loaded FMU library called per step, with our prototypes.

    ``dll[name]`` gives a ctypes function object of its own (fmpy's stay as they are); its
    arguments are plain ints and floats: the component and array addresses.
    """

    def __init__(self, dll: Any) -> None:
        p, size, c_int, c_double = ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int, ctypes.c_double

        def function(name: str, argtypes: list) -> Any:
            f = dll[name]
            f.argtypes = argtypes
            f.restype = c_int
            return f

        self.do_step = function("fmi2DoStep", [p, c_double, c_double, c_int])
        self.get = {t: function(f"fmi2Get{t}", [p, p, size, p]) for t in TYPES}
        self.set = {t: function(f"fmi2Set{t}", [p, p, size, p]) for t in TYPES}


def make_batches(
    description: FmuDescription, names: list[str], where: str
) -> dict[str, tuple[AnyBatch, list[int]]]:
    """Group ``names`` by type into batches; returns {type: (batch, positions in names)}."""
    by_type: dict[str, tuple[list[int], list[int]]] = {}
    for pos, name in enumerate(names):
        var = description.variable(name, where)
        vrs, positions = by_type.setdefault(var.type, ([], []))
        vrs.append(var.value_reference)
        positions.append(pos)
    return {t: (new_batch(t, vrs), pos) for t, (vrs, pos) in by_type.items()}


class FmuInstance:
    """One instance of an FMU: instantiate, initialise, step, get/set, state, free."""

    def __init__(
        self, name: str, description: FmuDescription, unzip_dir: Path | None = None
    ) -> None:
        self.name = name
        self.description = description
        self.messages: list[tuple[str, str]] = []  # (status, message) as the FMU logged them
        self._unzip_dir = Path(unzip_dir) if unzip_dir else _extracted(description.path)
        md = description.model_description
        if description.fmi_version == "2.0":
            from fmpy.fmi2 import FMU2Slave

            self._sink = self._collect  # one bound method, so forget_log can compare it
            callbacks = log_callbacks(name, self._sink)
            self.fmu = FMU2Slave(
                guid=md.guid,
                unzipDirectory=str(self._unzip_dir),
                modelIdentifier=description.model_identifier,
                instanceName=name,
            )
            self._call("instantiate", self.fmu.instantiate, callbacks=callbacks, loggingOn=True)
            try:
                categories = [c.name for c in md.logCategories] if md.logCategories else []
                if categories:
                    self.fmu.setDebugLogging(True, categories)
            except Exception:
                pass  # logging is a courtesy; an FMU may refuse it
            self._raw = _RawFmi2(self.fmu.dll)
            component = self.fmu.component  # an int or a c_void_p, by fmpy version
            self._component = getattr(component, "value", component)
            self._get = {
                "Real": self.fmu.fmi2GetReal,
                "Integer": self.fmu.fmi2GetInteger,
                "Boolean": self.fmu.fmi2GetBoolean,
            }
            self._set = {
                "Real": self.fmu.fmi2SetReal,
                "Integer": self.fmu.fmi2SetInteger,
                "Boolean": self.fmu.fmi2SetBoolean,
            }
        else:
            from fmpy.fmi3 import FMU3Slave

            self.fmu = FMU3Slave(
                guid=md.guid,
                unzipDirectory=str(self._unzip_dir),
                modelIdentifier=description.model_identifier,
                instanceName=name,
            )
            self._call(
                "instantiate",
                self.fmu.instantiate,
                loggingOn=True,
                logMessage=self._log3,
            )
            # FMI 3.0 getters take the number of values too (arrays); scalars: nValues = nvr
            self._get = {
                "Real": lambda c, vr, n, buf: self.fmu.fmi3GetFloat64(c, vr, n, buf, n),
                "Integer": lambda c, vr, n, buf: self.fmu.fmi3GetInt32(c, vr, n, buf, n),
            }
            self._set = {
                "Real": lambda c, vr, n, buf: self.fmu.fmi3SetFloat64(c, vr, n, buf, n),
                "Integer": lambda c, vr, n, buf: self.fmu.fmi3SetInt32(c, vr, n, buf, n),
            }
            self._native3 = {v.valueReference: v.type for v in md.modelVariables}
            self._raw = None
        self._fmi3 = description.fmi_version == "3.0"
        self._seen = 0  # messages already looked at for errors after a get
        self.errors_logged = np.zeros(1, dtype=np.int32)  # ERROR or FATAL messages logged
        self.worst = 0  # worst status returned: after ERROR only free, after FATAL nothing

    # ------------------------------------------------------------------ logging and errors
    def _collect(self, status: int, text: str) -> None:
        if status >= _ERROR:
            self.errors_logged[0] += 1
        self.messages.append((_STATUS[status] if 0 <= status < len(_STATUS) else str(status), text))

    def _log3(self, instance_env: Any, status: int, category: bytes, msg: bytes) -> None:
        self._collect(status, msg.decode("utf-8", "replace") if msg else "")

    @property
    def is_fmi2(self) -> bool:
        """Whether the instance is reached through FMI 2.0 C functions (``c_function``)."""
        return self._raw is not None

    @property
    def component_address(self) -> int:
        """The FMI 2.0 component (``fmi2Component``) of the instance, as an address."""
        return self._component

    def c_function(self, name: str) -> int:
        """The address of the FMI 2.0 function ``name`` (``"fmi2DoStep"``) of its library."""
        return ctypes.cast(self.fmu.dll[name], ctypes.c_void_p).value

    def last_error(self) -> str:
        """The FMU's own last error or fatal message, or ''."""
        for status, msg in reversed(self.messages):
            if status in ("ERROR", "FATAL") and not msg.startswith("Fatal py exception"):
                return msg
        for status, msg in reversed(self.messages):
            if status in ("ERROR", "FATAL"):
                return msg.splitlines()[0]
        return ""

    def _call(self, what: str, func: Any, *args: Any, time: float | None = None, **kw: Any):
        try:
            return func(*args, **kw)
        except (FMICallException, Exception) as exc:
            self._returned(getattr(exc, "status", _ERROR))
            said = self.last_error()
            at = f" at t={time:g} s" if time is not None else ""
            detail = said or str(exc)
            raise VbiError(f"instance '{self.name}': {what} failed{at}: {detail}") from exc

    # ------------------------------------------------------------------ life cycle
    def setup(self, start_time: float, stop_time: float | None) -> None:
        """Set up the experiment and enter initialisation mode."""
        if self._fmi3:
            self._call(
                "enter initialization",
                self.fmu.enterInitializationMode,
                startTime=start_time,
                stopTime=stop_time,
            )
        else:
            self._call(
                "setup experiment",
                self.fmu.setupExperiment,
                startTime=start_time,
                stopTime=stop_time,
            )
            self._call("enter initialization", self.fmu.enterInitializationMode)

    def exit_initialization(self) -> None:
        """Leave initialisation; an error the FMU logged meanwhile fails it (see slave.py)."""
        logged = len(self.messages)
        self._call("initialization", self.fmu.exitInitializationMode)
        errors = [m for s, m in self.messages[logged:] if s in ("ERROR", "FATAL")]
        if errors:
            raise VbiError(f"instance '{self.name}': initialization failed: {errors[-1]}")

    def do_step(self, time: float, step: float) -> None:
        if self._fmi3:
            _, terminate, early, _ = self._call("doStep", self.fmu.doStep, time, step, time=time)
            if terminate or early:
                said = self.last_error()
                raise VbiError(
                    f"instance '{self.name}': doStep at t={time:g} s "
                    f"{'asked to terminate' if terminate else 'returned early'}"
                    + (f": {said}" if said else "")
                )
        else:
            status = self._raw.do_step(self._component, time, step, 1)
            if status > 1:  # fmi2Warning (1) goes on; the FMU's log says what it warned of
                self.step_failed(status, time, step)

    def step_failed(self, status: int, time: float, step: float) -> None:
        """Raise what an FMI 2.0 doStep from ``time`` that returned ``status`` > fmi2Warning
        means: FmuTerminated, StepDiscarded, or a VbiError."""
        if status == _DISCARD:
            self._discarded(time, step)
        if status == _PENDING:
            self.worst = _ERROR  # an asynchronous step we did not ask for: cancel, free
            raise VbiError(
                f"instance '{self.name}': doStep at t={time:g} s returned fmi2Pending "
                "(an asynchronous step), but the master steps synchronously"
            )
        self._failed("doStep", status, time)

    def _discarded(self, time: float, step: float) -> None:
        """doStep returned fmi2Discard: raise FmuTerminated if the FMU ended the simulation,
        else StepDiscarded (the step was not taken).

        A discard that comes with an error the FMU logged last is a failure: pythonfmu
        answers a failed step (do_step returned False) with fmi2Discard and fmi2Terminated
        true, and our adapters log why they failed before.
        """
        if self.messages and self.messages[-1][0] in ("ERROR", "FATAL"):
            self._failed("doStep", _DISCARD, time)
        said = self._last_message("DISCARD")
        try:
            terminated = self.fmu.getBooleanStatus(_TERMINATED)
        except Exception:  # an FMU that cannot tell did not terminate
            terminated = False
        if terminated:
            try:
                reached = float(self.fmu.getRealStatus(_LAST_SUCCESSFUL_TIME))
            except Exception:  # cannot tell: nothing of the step was done
                reached = time
            raise FmuTerminated(self.name, time, reached, said)
        raise StepDiscarded(
            f"instance '{self.name}': discarded the step from t={time:g} s to "
            f"{time + step:g} s (fmi2Discard: the step was not taken, and the FMU did not end "
            "the simulation; a fixed-step master cannot take a shorter one)"
            + (f": {said}" if said else "")
        )

    def _returned(self, status: int) -> None:
        """Remember a call's status >= fmi2Error: what may be called afterwards depends on it."""
        self.worst = max(self.worst, status)
        if status == _FATAL:
            self.description.fatal = True

    def _last_message(self, status: str) -> str:
        """The FMU's last message logged with ``status``, or ''."""
        for logged, msg in reversed(self.messages):
            if logged == status:
                return msg
        return ""

    def get_failed(self, batch: Batch, status: int, time: float | None) -> None:
        """Raise the VbiError of a get of ``batch`` that returned ``status`` > fmi2Warning."""
        self._failed("get " + batch.type, status, time)

    def _failed(self, what: str, status: int, time: float | None) -> None:
        """Raise the VbiError of an FMI call that returned ``status``."""
        self._returned(status)
        label = "fmi2" + (_STATUS[status].title() if 0 <= status < len(_STATUS) else str(status))
        said = self.last_error()
        at = f" at t={time:g} s" if time is not None else ""
        said = f" ({label}): {said}" if said else f": {label}"
        raise VbiError(f"instance '{self.name}': {what} failed{at}{said}")

    def terminate_and_free(self) -> None:
        """Terminate and free the instance; never raises (used while cleaning up an error).

        The shared library stays loaded (no dlclose): a pythonfmu binary unloaded while Python
        objects it created are still alive crashes the process at the next garbage collection.
        Instances of one FMU file share one extraction, so the library is loaded once.
        """
        if self.fmu is None:
            return
        free = self.fmu.fmi3FreeInstance if self._fmi3 else self.fmu.fmi2FreeInstance
        calls = [self.fmu.terminate, lambda: free(self.fmu.component)]
        # FMI 2.0, 2.1.3: after fmi2Error only fmi2FreeInstance (or fmi2Reset) may be called;
        # after fmi2Fatal no function of any instance of the FMU (the instance is left as is)
        if self.description.fatal:
            calls = []
        elif self.worst >= _ERROR:
            calls = calls[1:]
        for func in calls:
            try:
                func()
            except Exception:
                pass
        if not self._fmi3:
            forget_log(self.name, self._sink)
        self.fmu = None

    # ------------------------------------------------------------------ values
    def batch(self, names: list[str], where: str = "") -> dict[str, tuple[AnyBatch, list[int]]]:
        """Group ``names`` by type into batches; returns {type: (batch, positions in names)}."""
        return make_batches(self.description, names, where or self.name)

    def reader(self, batch: AnyBatch) -> Callable[..., np.ndarray]:
        """The method that reads ``batch``: ``get`` (numbers) or ``get_text`` (strings).

        The master binds it once per batch, so that a system without String variables pays
        nothing per step for them.
        """
        return self.get_text if isinstance(batch, TextBatch) else self.get

    def writer(self, batch: AnyBatch) -> Callable[..., None]:
        """The method that writes ``batch``: ``set`` (numbers) or ``set_text`` (strings)."""
        return self.set_text if isinstance(batch, TextBatch) else self.set

    def get_text(self, batch: TextBatch, time: float | None = None) -> np.ndarray:
        """Read String variables into ``batch.values`` (copies of the FMU's strings)."""
        if batch.n:
            if self._fmi3:
                vrs = list(batch.key)
                batch.values[:] = self._call("get String", self.fmu.getString, vrs, time=time)
                return batch.values
            status = self._raw.get["String"](
                self._component, batch.vr_address, batch.n, batch.address
            )
            if status > 1:
                self._failed("get String", status, time)
            batch.decode()
        return batch.values

    def set_text(
        self, batch: TextBatch, values: np.ndarray | None = None, time: float | None = None
    ) -> None:
        """Write String variables (``values``, or ``batch.values``); repeats are skipped."""
        if batch.to_send(values):
            if self._fmi3:
                texts = [str(v) for v in batch.values]
                self._call("set String", self.fmu.setString, list(batch.key), texts, time=time)
                return
            batch.encode()
            status = self._raw.set["String"](
                self._component, batch.vr_address, batch.n, batch.address
            )
            if status > 1:
                batch.forget_sent()
                self._failed("set String", status, time)

    def warnings(self) -> tuple[int, str]:
        """How many warnings the FMU logged, and the last one ('' if none)."""
        logged = [m for s, m in self.messages if s == "WARNING"]
        return len(logged), (logged[-1] if logged else "")

    def get(self, batch: Batch, time: float | None = None) -> np.ndarray:
        """Read the batch's variables into ``batch.values`` (and return that array)."""
        if batch.n:
            if self._fmi3:
                self._get3_batch(batch, time)
                return batch.values
            status = self._raw.get[batch.type](
                self._component, batch.vr_address, batch.n, batch.address
            )
            if status > 1:
                self.get_failed(batch, status, time)
            if len(self.messages) != self._seen:  # a pythonfmu getter logs its failures
                self._seen = len(self.messages)
                if self.messages[-1][0] in ("ERROR", "FATAL"):
                    self.get_logged_error(batch, time)
        return batch.values

    def get_logged_error(self, batch: Batch, time: float | None) -> None:
        """Raise the VbiError of a get of ``batch`` after which the FMU logged an error."""
        self._seen = len(self.messages)
        at = f" at t={time:g} s" if time is not None else ""
        raise VbiError(
            f"instance '{self.name}': get {batch.type} failed{at}: {self.messages[-1][1]}"
        )

    def set_failed(self, batch: Batch, status: int, time: float | None) -> None:
        """Raise the VbiError of a set of ``batch`` that returned ``status`` > fmi2Warning."""
        batch.forget_sent()
        self._failed("set " + batch.type, status, time)

    def set(
        self, batch: Batch, values: np.ndarray | None = None, time: float | None = None
    ) -> None:
        """Write ``values`` (or what is already in ``batch.values``) to the FMU; a set of the
        same values as the last one is skipped (inputs keep their values in FMI)."""
        if batch.to_send(values):
            if self._fmi3:
                self._set3_batch(batch, time)
                return
            status = self._raw.set[batch.type](
                self._component, batch.vr_address, batch.n, batch.address
            )
            if status > 1:
                self.set_failed(batch, status, time)

    def _get3_batch(self, batch: Batch, time: float | None) -> None:
        if self._fmi3_special(batch):
            self._get3(batch, time)
            return
        self._call(
            "get " + batch.type, self._get[batch.type], self.fmu.component, batch.vr, batch.n,
            batch.buffer, time=time,
        )  # fmt: skip

    def _set3_batch(self, batch: Batch, time: float | None) -> None:
        if self._fmi3_special(batch):
            self._set3(batch, time)
            return
        self._call(
            "set " + batch.type, self._set[batch.type], self.fmu.component, batch.vr, batch.n,
            batch.buffer, time=time,
        )  # fmt: skip

    def set_start_value(self, name: str, value: Any, where: str = "") -> None:
        """Set a parameter or start value by name, converting to the variable's type (an
        Enumeration takes an item's name or its value)."""
        var = self.description.variable(name, where or self.name)
        value = var.enumeration_value(value)
        try:
            if self._fmi3:
                converted = {"Real": float, "Integer": int, "Boolean": _to_bool, "String": str}
                value3 = converted[var.type](value)
                _, setter = _FMI3_ACCESS[self._native3[var.value_reference]]
                getattr(self.fmu, setter)([var.value_reference], [value3])
            elif var.type == "Real":
                self.fmu.setReal([var.value_reference], [float(value)])
            elif var.type == "Integer":
                self.fmu.setInteger([var.value_reference], [int(value)])
            elif var.type == "Boolean":
                self.fmu.setBoolean([var.value_reference], [_to_bool(value)])
            elif var.type == "String":
                self.fmu.setString([var.value_reference], [str(value)])
        except (TypeError, ValueError) as exc:
            raise VbiError(
                f"{where or self.name}: value {value!r} for {self.name}.{name} is not a "
                f"valid {var.type}"
            ) from exc
        except FMICallException as exc:
            raise VbiError(
                f"{where or self.name}: instance '{self.name}' refused {name} = {value!r}: "
                f"{self.last_error() or exc}"
            ) from exc

    def get_value(self, name: str) -> Any:
        """Read one variable by name (slow path, for summaries and tests)."""
        var = self.description.variable(name)
        if self._fmi3:
            getter3, _ = _FMI3_ACCESS[self._native3[var.value_reference]]
            return getattr(self.fmu, getter3)([var.value_reference])[0]
        getter = {
            "Real": self.fmu.getReal if not self._fmi3 else self.fmu.getFloat64,
            "Integer": self.fmu.getInteger if not self._fmi3 else self.fmu.getInt32,
            "Boolean": self.fmu.getBoolean,
            "String": self.fmu.getString,
        }[var.type]
        return getter([var.value_reference])[0]

    # ------------------------------------------------------------------ FMI 3.0 values
    def _fmi3_special(self, batch: Batch) -> bool:
        """Whether an FMI 3.0 batch needs more than one fmi3GetFloat64/Int32 call.

        Booleans are 1-byte fmi3Boolean, not the int buffer of the batch; Real and Integer
        batches holding Float32, Int64, Enumeration... variables go per native type.
        """
        if not hasattr(batch, "fmi3"):  # False: fast path; None: per variable; else bool buffer
            fast = {"Real": "Float64", "Integer": "Int32"}.get(batch.type)
            natives = {self._native3[vr] for vr in batch.vr}
            if batch.type == "Boolean" and natives == {"Boolean"}:
                from fmpy.fmi3 import fmi3Boolean

                batch.fmi3 = (fmi3Boolean * batch.n)()
            elif fast is not None and natives == {fast}:
                batch.fmi3 = False
            else:
                batch.fmi3 = None
        return batch.fmi3 is not False

    def _get3(self, batch: Batch, time: float | None) -> None:
        booleans = batch.fmi3
        if booleans is not None:
            fmu = self.fmu
            args = (fmu.component, batch.vr, batch.n, booleans, batch.n)
            self._call("get Boolean", fmu.fmi3GetBoolean, *args, time=time)
            batch.values[:] = np.ctypeslib.as_array(booleans)
            return
        for pos, vr in enumerate(batch.vr):
            native = self._native3[vr]
            getter = getattr(self.fmu, _FMI3_ACCESS[native][0])
            batch.values[pos] = self._call("get " + native, getter, [vr], time=time)[0]

    def _set3(self, batch: Batch, time: float | None) -> None:
        booleans = batch.fmi3
        if booleans is not None:
            booleans[:] = [bool(v) for v in batch.values]
            fmu = self.fmu
            args = (fmu.component, batch.vr, batch.n, booleans, batch.n)
            self._call("set Boolean", fmu.fmi3SetBoolean, *args, time=time)
            return
        for pos, vr in enumerate(batch.vr):
            native = self._native3[vr]
            _, setter = _FMI3_ACCESS[native]
            value = batch.values[pos]
            value = float(value) if native.startswith("Float") else int(value)
            self._call("set " + native, getattr(self.fmu, setter), [vr], [value], time=time)

    # ------------------------------------------------------------------ state
    def get_state(self) -> Any:
        return self._call(
            "get FMU state", self.fmu.getFMUState if self._fmi3 else self.fmu.getFMUstate
        )

    def set_state(self, state: Any) -> None:
        setter = self.fmu.setFMUState if self._fmi3 else self.fmu.setFMUstate
        self._call("set FMU state", setter, state)

    def free_state(self, state: Any) -> None:
        """Free a saved state (not after fmi2Error: freeing the instance frees it then)."""
        if self.fmu is None or self.worst >= _ERROR or self.description.fatal:
            return
        freer = self.fmu.freeFMUState if self._fmi3 else self.fmu.freeFMUstate
        self._call("free FMU state", freer, state)


# fmpy's FMU3Slave accessor names per FMI 3.0 type (get, set), for the slow paths
_FMI3_ACCESS = {
    t: (f"get{t}", f"set{t}")
    for t in ("Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
              "Int64", "UInt64", "Boolean", "String")
}  # fmt: skip
_FMI3_ACCESS["Enumeration"] = ("getInt64", "setInt64")


def _to_bool(value: Any) -> bool:
    if isinstance(value, str):
        low = value.strip().lower()
        if low in ("true", "1"):
            return True
        if low in ("false", "0"):
            return False
        raise ValueError(value)
    return bool(value)
