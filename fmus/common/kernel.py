"""Compiled inner loops of the physics: a C kernel beside its numpy reference, or the reference.

A kernel is one C file next to the physics module it speeds up (``fmus/bridge/bridge_kernel.c``
beside ``fmus/bridge/dynamics.py``), exporting plain functions on double arrays. The numpy code
stays the definition and the tests' reference; the kernel repeats its arithmetic to round-off
in the step that runs ten thousand times a simulated second.

Where the compiled library comes from, in this order:

1. ``<stem>-<hash>.so`` beside the C file: what ``vbi build`` puts into each FMU's resources,
   so an FMU runs its kernel on a host with no compiler;
2. the same file in the kernel cache, ``$VBI_CACHE/kernels`` (default
   ``~/.cache/vbi-cosim/kernels``), compiled there with gcc (or ``$CC``) on first use — once
   per source version and machine, a fraction of a second.

``<hash>`` is the C source's SHA-256 prefix, so an edited source never loads a stale library.
When neither works (no compiler, another platform, ``VBI_KERNELS=0`` in the environment), the
physics runs its numpy reference and ``Kernel.reason`` says why; the FMU adapters log it.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

#: gcc flags: no -ffast-math, so that NaN, inf and the order of sums stay IEEE (round-off
#: equal to numpy), and no -march, so that an FMU built here runs on any x86-64 host
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror")

_LOADED: dict[Path, Kernel] = {}


class Kernel:
    """One compiled kernel: ``functions[name]`` are its ctypes functions (``None`` if absent).

    ``lib`` is None when the kernel is not available; ``reason`` then tells why.
    """

    def __init__(self, source: Path, lib: ctypes.CDLL | None, reason: str) -> None:
        self.source = source
        self.lib = lib
        self.reason = reason

    @property
    def available(self) -> bool:
        return self.lib is not None

    def function(self, name: str, argtypes: list, restype: object = None) -> object:
        """The C function ``name`` with its prototype (a fresh ctypes object per call)."""
        if self.lib is None:
            raise RuntimeError(f"{self.source.name}: kernel not available: {self.reason}")
        func = self.lib[name]
        func.argtypes = argtypes
        func.restype = restype
        return func


def cache_dir() -> Path:
    """The folder compiled kernels are cached in (``$VBI_CACHE/kernels``)."""
    root = os.environ.get("VBI_CACHE")
    if not root:
        xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        root = str(Path(xdg) / "vbi-cosim")
    return Path(root) / "kernels"


_INCLUDE = re.compile(rb'^\s*#\s*include\s+"([^"]+)"', re.MULTILINE)


def sources_of(source: Path) -> list[Path]:
    """The C file and the local files it includes (``#include "..."``), recursively."""
    found: list[Path] = []
    pending = [Path(source).resolve()]
    while pending:
        path = pending.pop()
        if path in found:
            continue
        found.append(path)
        for name in _INCLUDE.findall(path.read_bytes()):
            pending.append((path.parent / name.decode()).resolve())
    return found


def library_name(source: Path) -> str:
    """``<stem>-<hash12>.so`` of a C source: the hash of its content and of the local files
    it includes, so that an edited source or included file never loads a stale library."""
    digest = hashlib.sha256()
    for path in sources_of(source):
        digest.update(path.read_bytes())
    return f"{Path(source).stem}-{digest.hexdigest()[:12]}.so"


def compile_kernel(source: Path, target: Path) -> None:
    """Compile ``source`` into the shared library ``target`` (atomically); raise OSError."""
    compiler = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if not compiler:
        raise OSError("no C compiler (gcc, cc or $CC) found")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, partial = tempfile.mkstemp(prefix=target.stem, suffix=".part", dir=target.parent)
    os.close(fd)
    try:
        cmd = [compiler, *CFLAGS, "-o", partial, str(source), "-lm"]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise OSError(f"compiling {source.name} failed: {done.stderr.strip()}")
        os.replace(partial, target)  # another process compiling the same file is harmless
    finally:
        if os.path.exists(partial):
            os.unlink(partial)


class Binding:
    """The start of a model's kernel binding (``BridgeKernel``, ``Truck18Kernel``, ...): the
    compiled library of one C file, whether it is ``available``, and if not the ``reason``
    (the model then runs its numpy step and its FMU adapter logs the reason)."""

    def __init__(self, source: str | Path) -> None:
        self.library = load(source)
        self.available = self.library.available
        self.reason = self.library.reason


def load(source: str | Path) -> Kernel:
    """The kernel compiled from the C file ``source`` (loaded once per process)."""
    source = Path(source).resolve()
    kernel = _LOADED.get(source)
    if kernel is None:
        kernel = _load(source)
        _LOADED[source] = kernel
    return kernel


def _load(source: Path) -> Kernel:
    if os.environ.get("VBI_KERNELS", "1").strip() in ("0", "off", "no", "false"):
        return Kernel(source, None, "VBI_KERNELS=0 in the environment")
    if not sys.platform.startswith("linux"):
        return Kernel(source, None, f"compiled kernels are built for Linux, not {sys.platform}")
    try:
        name = library_name(source)
    except OSError as exc:
        return Kernel(source, None, f"cannot read {source}: {exc}")
    beside, cached = source.with_name(name), cache_dir() / name
    errors = []
    for path in (beside, cached):
        if path.is_file():
            try:
                return Kernel(source, ctypes.CDLL(str(path)), "")
            except OSError as exc:  # built for another machine: compile our own below
                errors.append(f"{path}: {exc}")
    try:
        compile_kernel(source, cached)
        return Kernel(source, ctypes.CDLL(str(cached)), "")
    except OSError as exc:
        errors.append(str(exc))
    return Kernel(source, None, "; ".join(errors))


def pointer(array: object) -> int:
    """Address of a C-contiguous numpy array's data, for a ``c_void_p`` argument."""
    return array.ctypes.data  # type: ignore[attr-defined]
