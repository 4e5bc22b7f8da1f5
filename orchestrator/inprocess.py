"""The in-process engine: our own FMUs' Python slaves called directly, without FMI calls.

An FMU built by this project (pythonfmu, a ``VbiSlave`` adapter) carries its Python code in
``resources/``. ``InProcessInstance`` imports that code into this process, as pythonfmu's
binary does when a Python host loads the FMU, and calls the slave's methods directly: the
same physics and the same numbers as through FMI, without pythonfmu's C++ layer and the Python
lists it builds for every get and set. The master drives it exactly as an ``FmuInstance``
(the same schedule code); ``in_process_capable`` tells which FMUs can run this way — any
other tool's FMU always goes through FMI.

The master's compiled step (orchestrator/compiled_step.py) drives it from C too: the slave's
direct get/set table (fmus/common/direct_io.py) is made here, without a pyshim in front of
pythonfmu, and the C step calls the shim's own fmi2Get/fmi2Set on it (the shim's library,
``orchestrator.shim.shim_library``: the same code that moves our FMUs' values in any host)
and the slave's ``do_step`` through a C callback. Where the table does not hold every value
a batch moves, or the shim cannot be compiled, the Python step runs.
"""

from __future__ import annotations

import ctypes
import functools
import importlib
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from fmus.common import direct_io
from orchestrator.errors import VbiError
from orchestrator.fmu import (
    AnyBatch,
    Batch,
    FmuDescription,
    TextBatch,
    _extracted,
    _to_bool,
    make_batches,
)

#: the methods a slave needs beyond pythonfmu's (fmus/common/slave.py has them)
_NEEDED = ("get_into", "set_from", "_get_fmu_state", "_set_fmu_state")
_CLASS = re.compile(r"^class (\w+)\(", re.MULTILINE)
_CONVERT = {"Real": float, "Integer": int, "Boolean": _to_bool, "String": str}
#: fmi2DoStep's signature, for the slave's do_step called from C
_DO_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                            ctypes.c_int)  # fmt: skip
_ERROR = 3  # fmi2Error


@functools.cache
def _shim() -> ctypes.CDLL:
    """The pyshim's library, compiled for this Python: its fmi2Get/Set move a table's values."""
    from orchestrator.shim import shim_library

    return ctypes.CDLL(str(shim_library()))


def _resources(description: FmuDescription) -> Path:
    return _extracted(description.path) / "resources"


def in_process_capable(description: FmuDescription) -> bool:
    """Whether an FMU is one of ours (pythonfmu, built by ``vbi build``), FMI 2.0."""
    if description.fmi_version != "2.0":
        return False
    resources = _resources(description)
    return (resources / "slavemodule.txt").is_file() and (resources / "build_info.json").is_file()


def _slave_class(resources: Path) -> type:
    """The adapter class an FMU's resources hold (as pythonfmu finds it)."""
    module_name = (resources / "slavemodule.txt").read_text().strip()
    source = (resources / f"{module_name}.py").read_text()
    names = _CLASS.findall(source)
    if str(resources) not in sys.path:
        sys.path.insert(0, str(resources))  # what pythonfmu's binary does too
    module = importlib.import_module(module_name)
    for name in names:
        cls = getattr(module, name, None)
        if isinstance(cls, type) and all(hasattr(cls, m) for m in _NEEDED):
            return cls
    raise VbiError(f"{resources}: no slave class with {', '.join(_NEEDED)} in {module_name}.py")


class InProcessInstance:
    """One instance of one of our FMUs, its slave object called in this process."""

    def __init__(self, name: str, description: FmuDescription) -> None:
        self.name = name
        self.description = description
        self.messages: list[tuple[str, str]] = []
        resources = _resources(description)
        try:
            self.slave: Any = _slave_class(resources)(
                instance_name=name, resources=str(resources), visible=False
            )
        except Exception as exc:  # the adapter's constructor failed: as an FMI instantiate
            raise VbiError(f"instance '{name}': instantiate failed: {exc}") from exc
        # for the compiled step: the direct table (enabled by the slave once initialised),
        # the component the shim's functions take (its instance struct: pythonfmu's instance,
        # none here, and the table), the slave's error count and do_step as C sees them
        self._direct = (direct_io.in_this_process(self.slave)
                        if hasattr(self.slave, "_direct") else None)  # fmt: skip
        table = 0 if self._direct is None else self._direct.table.ctypes.data
        self._component = (ctypes.c_void_p * 2)(None, table)
        self._do_step = _DO_STEP(self._c_do_step)
        self._hook_error: BaseException | None = None
        self.errors_logged = getattr(self.slave, "errors_logged", None)

    # ------------------------------------------------------------------ messages
    def _drain(self) -> None:
        queue = self.slave.log_queue
        while queue:
            msg = queue.pop(0)
            self.messages.append((msg.status.name.upper(), msg.msg))

    def last_error(self) -> str:
        """The slave's own last error message, or ''."""
        self._drain()
        for status, msg in reversed(self.messages):
            if status in ("ERROR", "FATAL"):
                return msg
        return ""

    def _failed(self, what: str, time: float | None) -> VbiError:
        at = f" at t={time:g} s" if time is not None else ""
        return VbiError(f"instance '{self.name}': {what} failed{at}: {self.last_error()}")

    # ------------------------------------------------------------------ life cycle
    def setup(self, start_time: float, stop_time: float | None) -> None:
        self.slave.setup_experiment(start_time, stop_time, None)
        self.slave.enter_initialization_mode()

    def exit_initialization(self) -> None:
        seen = len(self.messages)
        self.slave.exit_initialization_mode()
        self._drain()
        errors = [m for s, m in self.messages[seen:] if s in ("ERROR", "FATAL")]
        if errors:
            raise VbiError(f"instance '{self.name}': initialization failed: {errors[-1]}")

    def do_step(self, time: float, step: float) -> None:
        if not self.slave.do_step(time, step):
            raise self._failed("doStep", time)

    # ------------------------------------------------------------------ the compiled step
    def compiled_calls(self, batches: list[Batch]) -> str:
        """'' if the compiled step can move ``batches`` and step this instance from C, else
        why not."""
        if self._direct is None or self.errors_logged is None:
            return f"instance '{self.name}': its slave has no direct get/set table"
        for batch in batches:
            if not self._direct.covers(list(batch.key), batch.type):
                return f"instance '{self.name}': a {batch.type} batch lies outside its table"
        try:
            _shim()
        except (VbiError, OSError) as exc:
            return f"the pyshim's library: {exc}"
        return ""

    @property
    def component_address(self) -> int:
        return ctypes.addressof(self._component)

    def c_function(self, name: str) -> int:
        """The C function the compiled step calls for the FMI function ``name``."""
        function = self._do_step if name == "fmi2DoStep" else getattr(_shim(), name)
        return ctypes.cast(function, ctypes.c_void_p).value

    def _c_do_step(self, component: int, time: float, step: float, no_set_prior: int) -> int:
        try:  # nothing may cross into C: an exception is raised by step_failed
            return 0 if self.slave.do_step(time, step) else _ERROR
        except BaseException as exc:  # noqa: BLE001
            self._hook_error = exc
            return _ERROR

    def step_failed(self, status: int, time: float, step: float) -> None:
        """Raise what ``do_step`` raises for the failed step the compiled step stopped at."""
        error, self._hook_error = self._hook_error, None
        if error is not None:
            raise error
        raise self._failed("doStep", time)

    def get_failed(self, batch: Batch, status: int, time: float | None) -> None:
        raise self._failed("get " + batch.type, time)

    def get_logged_error(self, batch: Batch, time: float | None) -> None:
        """A get after which the slave logged an error."""
        raise self._failed("get " + batch.type, time)

    def set_failed(self, batch: Batch, status: int, time: float | None) -> None:
        batch.forget_sent()
        raise self._failed("set " + batch.type, time)

    def terminate_and_free(self) -> None:
        if self.slave is not None:
            self.slave.terminate()
            self.slave = None

    # ------------------------------------------------------------------ values
    def batch(self, names: list[str], where: str = "") -> dict[str, tuple[AnyBatch, list[int]]]:
        return make_batches(self.description, names, where or self.name)

    def reader(self, batch: AnyBatch) -> Callable[..., np.ndarray]:
        """``get`` for numbers, ``get_text`` for strings (as ``FmuInstance.reader``)."""
        return self.get_text if isinstance(batch, TextBatch) else self.get

    def writer(self, batch: AnyBatch) -> Callable[..., None]:
        """``set`` for numbers, ``set_text`` for strings (as ``FmuInstance.writer``)."""
        return self.set_text if isinstance(batch, TextBatch) else self.set

    def get_text(self, batch: TextBatch, time: float | None = None) -> np.ndarray:
        if batch.n:
            batch.values[:] = [str(v) for v in self.slave.get_string(list(batch.key))]
            if self.slave.log_queue and self.last_error():
                raise self._failed("get String", time)
        return batch.values

    def set_text(
        self, batch: TextBatch, values: np.ndarray | None = None, time: float | None = None
    ) -> None:
        if batch.to_send(values):
            self.slave.set_string(list(batch.key), [str(v) for v in batch.values])

    def warnings(self) -> tuple[int, str]:
        """How many warnings the slave logged, and the last one ('' if none)."""
        self._drain()
        logged = [m for s, m in self.messages if s == "WARNING"]
        return len(logged), (logged[-1] if logged else "")

    def get(self, batch: Batch, time: float | None = None) -> np.ndarray:
        if batch.n:
            self.slave.get_into(batch.key, batch.values)
            if self.slave.log_queue and self.last_error():
                raise self._failed("get " + batch.type, time)
        return batch.values

    def set(
        self, batch: Batch, values: np.ndarray | None = None, time: float | None = None
    ) -> None:
        if batch.to_send(values):
            self.slave.set_from(batch.key, batch.values)

    def set_start_value(self, name: str, value: Any, where: str = "") -> None:
        var = self.description.variable(name, where or self.name)
        try:
            converted = _CONVERT[var.type](var.enumeration_value(value))
        except (TypeError, ValueError) as exc:
            raise VbiError(
                f"{where or self.name}: value {value!r} for {self.name}.{name} is not a "
                f"valid {var.type}"
            ) from exc
        self.slave.vars[var.value_reference].setter(converted)

    def get_value(self, name: str) -> Any:
        var = self.description.variable(name)
        getter = {
            "Real": self.slave.get_real, "Integer": self.slave.get_integer,
            "Boolean": self.slave.get_boolean, "String": self.slave.get_string,
        }[var.type]  # fmt: skip
        return getter([var.value_reference])[0]

    # ------------------------------------------------------------------ state
    def get_state(self) -> Any:
        return self.slave._get_fmu_state()

    def set_state(self, state: Any) -> None:
        self.slave._set_fmu_state(state)

    def free_state(self, state: Any) -> None:
        """Nothing to free: the state is a Python object."""
