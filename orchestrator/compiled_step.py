"""The master's plain Gauss–Seidel step made in C (``step_kernel.c``), for FMI 2.0 instances.

``CoSimulation._fast_step`` is a flat Python loop over the FMI calls of a step; with fast FMUs
(C-coded, or ours with compiled physics) the Python between the calls is most of the step.
``CompiledStep`` hands the same program to ``vbi_step`` in ``step_kernel.c``: the same calls, in
the same order, on the same arrays (the batches' values and the master's shared outputs),
called from C on the function pointers of each FMU's shared library. Where it stops on a
status, the instance's own error methods raise what the Python step raises.

It runs when every instance is an FMI 2.0 ``FmuInstance`` or an ``InProcessInstance`` whose
values the shim's direct get/set can move (orchestrator/inprocess.py), no String is
exchanged, and the kernel compiled (``fmus.common.kernel``: gcc on first use, cached;
``VBI_KERNELS=0`` turns it off). Otherwise ``compiled_step`` returns None with the reason and
the Python step runs.
"""

from __future__ import annotations

import ctypes
import time
from pathlib import Path
from typing import Any

import numpy as np

from fmus.common import kernel
from orchestrator.fmu import Batch, FmuInstance
from orchestrator.inprocess import InProcessInstance

SOURCE = Path(__file__).with_name("step_kernel.c")
_P, _I64, _I32, _D = ctypes.c_void_p, ctypes.c_int64, ctypes.c_int32, ctypes.c_double


class _Input(ctypes.Structure):
    _fields_ = [("set", _P), ("vr", _P), ("n", _I64), ("real", ctypes.c_int), ("source", _P),
                ("gather", _P), ("factor", _P), ("offset", _P), ("values", _P), ("sent", _P),
                ("sent_valid", _P), ("sets", _I64)]  # fmt: skip


class _Output(ctypes.Structure):
    _fields_ = [("get", _P), ("vr", _P), ("n", _I64), ("values", _P)]


class _Node(ctypes.Structure):
    _fields_ = [("component", _P), ("do_step", _P), ("n_inputs", _I64), ("n_outputs", _I64),
                ("inputs", _P), ("outputs", _P), ("settle", _I32), ("errors_logged", _P),
                ("seconds", _D)]  # fmt: skip


class _Reading(ctypes.Structure):
    _fields_ = [("node", _I64), ("get", _P), ("vr", _P), ("n", _I64), ("real", ctypes.c_int),
                ("values", _P), ("column", _I64)]  # fmt: skip


class _Stop(ctypes.Structure):
    _fields_ = [("node", _I64), ("call", _I64), ("index", _I64), ("status", _I64), ("at", _D)]


def clock_id(clock: Any) -> int:
    """The ``clock_gettime`` clock of the master's clock function: this thread's CPU time for
    ``time.thread_time`` (the benchmarks' choice), else the monotonic wall clock."""
    return time.CLOCK_THREAD_CPUTIME_ID if clock is time.thread_time else time.CLOCK_MONOTONIC


class CompiledStep:
    """The program of ``CoSimulation._compile`` (one entry per instance, in step order) as
    ``vbi_step``'s nodes. ``seconds()`` is the time spent on each instance so far."""

    def __init__(self, program: list, clock: int, shared_real: np.ndarray, library: Any) -> None:
        self.library = library  # step_kernel.c's, compiled (``kernel.load``)
        self._keep: list[Any] = []  # every array and struct the nodes point at
        self._program = program
        self._nodes = (_Node * len(program))()
        self._inputs: list[Any] = []  # each node's input structs
        for node, (sim_node, inputs, factor, offset, settle, outputs) in zip(
            self._nodes, program, strict=True
        ):
            instance: FmuInstance = sim_node.instance
            node.component = instance.component_address
            node.do_step = instance.c_function("fmi2DoStep")
            ins = (_Input * max(len(inputs), 1))()
            for slot, (source, gather, batch, _) in zip(ins, inputs, strict=False):
                real = batch.type == "Real"
                positions = np.ascontiguousarray(gather, dtype=np.int64)
                sent = np.empty_like(batch.values)
                batch.hand_sent_to(sent)
                self._keep += [positions, sent]
                slot.set = instance.c_function(f"fmi2Set{batch.type}")
                slot.vr, slot.n, slot.real = batch.vr_address, batch.n, int(real)
                slot.source, slot.gather = source.ctypes.data, positions.ctypes.data
                if real and factor is not None:
                    slot.factor, slot.offset = factor.ctypes.data, offset.ctypes.data
                slot.values, slot.sent = batch.address, sent.ctypes.data
                slot.sent_valid = batch.sent_valid.ctypes.data
            outs = (_Output * max(len(outputs), 1))()
            for slot, (_, batch) in zip(outs, outputs, strict=False):
                slot.get = instance.c_function(f"fmi2Get{batch.type}")
                slot.vr, slot.n, slot.values = batch.vr_address, batch.n, batch.address
            self._keep += [ins, outs]
            self._inputs.append(ins)
            node.n_inputs, node.n_outputs = len(inputs), len(outputs)
            node.inputs, node.outputs = ctypes.addressof(ins), ctypes.addressof(outs)
            node.settle = int(settle)
            node.errors_logged = instance.errors_logged.ctypes.data
        self._stop = _Stop()
        self._clock = clock
        self._step = self.library.function(
            "vbi_step", [_P, _I64, _D, _D, ctypes.c_int, _P, _P, _I64], ctypes.c_int
        )
        self._keep.append(shared_real)
        self._stop_ref = ctypes.addressof(self._stop)
        self._args = (ctypes.addressof(self._nodes), len(program), clock, self._stop_ref,
                      shared_real.ctypes.data, shared_real.size)  # fmt: skip

    def step(self, t: float, h: float) -> bool:
        """One step from ``t`` of length ``h``; raises what the Python step raises. Whether
        every Real coupling output is finite (False: their sum is not)."""
        nodes, n, clock, stop, real, n_real = self._args
        done = self._step(nodes, n, t, h, clock, stop, real, n_real)
        if done == 1:
            self._raise(h)
        return done == 0

    def _raise(self, h: float) -> None:
        stop = self._stop
        sim_node, inputs, _, _, _, outputs = self._program[stop.node]
        instance: FmuInstance = sim_node.instance
        status, at, k = int(stop.status), float(stop.at), int(stop.index)
        if stop.call == 1:
            instance.set_failed(inputs[k][2], status, at)  # (it forgets what was sent)
        elif stop.call == 2:
            instance.step_failed(status, at, h)
        elif stop.call == 3:
            instance.get_failed(outputs[k][1], status, at)
        else:  # a get that returned fine, after which the FMU logged an error
            instance.get_logged_error(outputs[k][1], at)

    def sampler(self, readers: list[tuple[FmuInstance, Batch, int, int]], rows: np.ndarray
                ) -> Sampler | None:  # fmt: skip
        """The recording of ``readers`` (``_Block.readers``: instance, batch, first and end
        column) into a row of ``rows``, in C; the instances must be those of the program.
        None where C cannot read one of them (an in-process instance's batch outside its
        table): the recording stays in Python."""
        for instance, batch, _, _ in readers:
            if isinstance(instance, InProcessInstance) and instance.compiled_calls([batch]):
                return None
        return Sampler(self, readers, rows)

    def sets(self) -> dict[tuple[str, int], int]:
        """{(instance, position among its input batches): sets made so far} (unchanged
        values are not set again)."""
        return {(entry[0].name, k): int(self._inputs[i][k].sets)
                for i, entry in enumerate(self._program) for k in range(len(entry[1]))}  # fmt: skip

    def seconds(self) -> list[float]:
        """The time spent on each instance of the program, s."""
        return [node.seconds for node in self._nodes]

    def clock_cost(self, reads: int = 20000) -> float:
        """The seconds one reading of the step's clock takes."""
        cost = self.library.function("vbi_clock_cost", [ctypes.c_int, _I64], _D)
        return float(cost(self._clock, reads))


def compiled_step(
    program: list, clock: int, shared_real: np.ndarray
) -> tuple[CompiledStep | None, str]:
    """(the compiled step of ``program`` over the master's shared Real outputs, '') where it
    can run, else (None, why not)."""
    for sim_node, inputs, *_, outputs in program:
        instance = sim_node.instance
        batches = [b for _, _, b, _ in inputs] + [b for _, b in outputs]
        if any(not isinstance(b, Batch) for b in batches):
            return None, f"instance '{sim_node.name}' exchanges a String"
        if isinstance(instance, InProcessInstance):
            why = instance.compiled_calls(batches)
            if why:
                return None, why
        elif not isinstance(instance, FmuInstance) or not instance.is_fmi2:
            return None, f"instance '{sim_node.name}' is not an FMI 2.0 instance"
    library = kernel.load(SOURCE)
    if not library.available:
        return None, library.reason
    return CompiledStep(program, clock, shared_real, library), ""


class Sampler:
    """One recorded row of ``_Block`` in C (``vbi_sample``): each batch got into its array, then
    copied (as floats) into its columns; the time spent adds up in the instance's seconds."""

    def __init__(self, step: CompiledStep, readers: list[tuple[FmuInstance, Batch, int, int]],
                 rows: np.ndarray) -> None:  # fmt: skip
        node_of = {id(entry[0].instance): k for k, entry in enumerate(step._program)}
        self._readers = readers
        self._readings = (_Reading * max(len(readers), 1))()
        for slot, (instance, batch, start, _) in zip(self._readings, readers, strict=False):
            slot.node = node_of[id(instance)]
            slot.get = instance.c_function(f"fmi2Get{batch.type}")
            slot.vr, slot.n, slot.real = batch.vr_address, batch.n, int(batch.type == "Real")
            slot.values, slot.column = batch.address, start
        self._step = step
        self._sample = step.library.function(
            "vbi_sample", [_P, _I64, _P, _P, _D, ctypes.c_int, _P], ctypes.c_int
        )
        self._args = (ctypes.addressof(self._readings), len(readers))
        self._nodes = ctypes.addressof(step._nodes)
        if rows.dtype != np.float64 or not rows.flags.c_contiguous:
            raise ValueError("Sampler: the rows must be a C-contiguous float64 array")
        self._rows = rows  # kept alive: the C calls write into it
        self._base, self._stride = rows.ctypes.data, rows.strides[0]

    def sample(self, row: int, at: float) -> None:
        """Record the values at ``at`` into row ``row`` of the rows."""
        step = self._step
        readings, n = self._args
        address = self._base + row * self._stride
        if self._sample(readings, n, address, self._nodes, at, step._clock, step._stop_ref):
            stop = step._stop
            instance, batch, _, _ = self._readers[stop.index]
            if stop.call == 3:
                instance.get_failed(batch, int(stop.status), at)
            else:  # the get returned fine, and the FMU logged an error
                instance.get_logged_error(batch, at)
