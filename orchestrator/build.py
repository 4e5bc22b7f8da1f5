"""Build our Python FMUs with pythonfmu, skipping those whose sources did not change.

The FMUs go to the FMU cache (``orchestrator.paths.FMU_CACHE``) unless told otherwise.

An FMU source is an adapter file ``fmus/<component>/<Name>.py`` (capitalised name: the FMU's
model name, unique across fmus/). Its FMU carries, under resources/:

- the adapter, as pythonfmu requires, and the physics it imports: ``fmus/common/``,
  ``fmus/<component>/`` and every other ``fmus`` package those import (``fmus`` is a
  namespace package, so several FMUs, each with its own copy, load in one process);
- each C kernel of those folders compiled beside its source (fmus/common/kernel.py), so that
  the FMU runs it on a host without a compiler; without gcc here, the FMU carries none and
  its physics runs the numpy code;
- ``structure.json``: the structural parameters of this build (number of slots, wheels, ...);
- ``build_info.json``: the content hash of all of the above, which decides whether a rebuild
  is needed;
- ``requirements.txt``: the packages the Python code needs on a host (``pythonfmu deploy``).

pythonfmu reads the FMU's variables by importing the adapter; that import runs in a child
Python process, so that the modules it loads are the staged files of this build, never
modules an earlier build (or the host program) left imported in this process. The finished
FMU is copied beside its target under a temporary name and renamed onto it: whatever the file
systems of the staging and the target folders, a reader of the target sees the old FMU or
the whole new one.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import secrets
import shutil
import subprocess
import sys
import tempfile
import warnings
import zipfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fmus.common import kernel
from orchestrator.errors import VbiError
from orchestrator.paths import FMU_CACHE, FMUS_DIR
from orchestrator.shim import install_shim, source_digest

REQUIREMENTS = "numpy\nscipy\n"
_ADAPTER = re.compile(r"^[A-Z][A-Za-z0-9]*\.py$")


@dataclass(frozen=True)
class BuildResult:
    """What ``build_fmu`` did for one FMU."""

    path: Path
    rebuilt: bool
    content_hash: str


def fmu_sources(fmus_dir: Path = FMUS_DIR) -> list[Path]:
    """Every adapter file under ``fmus_dir``, sorted; model names must be unique."""
    sources = sorted(
        p for p in fmus_dir.glob("*/*.py") if _ADAPTER.match(p.name) and p.parent.name != "common"
    )
    seen: dict[str, Path] = {}
    for p in sources:
        if p.stem in seen:
            raise VbiError(
                f"{p}: FMU model name {p.stem!r} is also used by {seen[p.stem]}; "
                "two FMUs with one Python module name clash in one process"
            )
        seen[p.stem] = p
    return sources


_FMUS_IMPORT = re.compile(r"^\s*(?:from|import)\s+fmus\.(\w+)", re.MULTILINE)


def carried_packages(component_dir: Path) -> list[Path]:
    """The packages an FMU carries: fmus/common, its own, and every fmus package those
    import (an FMU that drives vehicles on a road carries fmus/vehicles and fmus/road)."""
    packages = [FMUS_DIR / "common", component_dir]
    k = 0
    while k < len(packages):
        for f in sorted(packages[k].glob("*.py")):
            for name in _FMUS_IMPORT.findall(f.read_text()):
                package = FMUS_DIR / name
                if package.is_dir() and package not in packages:
                    packages.append(package)
        k += 1
    return packages


def _payload_files(source_py: Path) -> list[tuple[Path, str]]:
    """(file, path inside resources/) for the adapter and the packages it carries."""
    component_dir = source_py.parent
    files = [(source_py, source_py.name)]
    for package in carried_packages(component_dir):
        for f in sorted(package.rglob("*")):
            if f.is_file() and "__pycache__" not in f.parts and f != source_py:
                if f.suffix in {".pyc", ".so"}:
                    continue
                files.append((f, f"fmus/{f.relative_to(FMUS_DIR).as_posix()}"))
    return files


def content_hash(source_py: Path, structure: dict[str, Any]) -> str:
    """SHA-256 over the carried files, the structure and the pythonfmu version."""
    import pythonfmu

    digest = hashlib.sha256()
    for f, arcname in _payload_files(source_py):
        digest.update(arcname.encode())
        digest.update(f.read_bytes())
    digest.update(json.dumps(structure, sort_keys=True).encode())
    digest.update(pythonfmu.__version__.encode())
    digest.update(source_digest().encode())
    return digest.hexdigest()


def _stored_hash(fmu: Path) -> str | None:
    try:
        with zipfile.ZipFile(fmu) as zf:
            return json.loads(zf.read("resources/build_info.json"))["content_hash"]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def fmu_file_name(source_py: Path, structure: dict[str, Any] | None) -> str:
    """``Name.fmu`` for the default structure, ``Name-<hash8>.fmu`` for a variant."""
    if not structure:
        return f"{source_py.stem}.fmu"
    key = hashlib.sha256(json.dumps(structure, sort_keys=True).encode()).hexdigest()[:8]
    return f"{source_py.stem}-{key}.fmu"


def build_fmu(
    source_py: str | Path,
    out_dir: str | Path = FMU_CACHE,
    structure: dict[str, Any] | None = None,
    force: bool = False,
) -> BuildResult:
    """Build the FMU of one adapter file into ``out_dir``; skip if its content hash matches.

    Parameters
    ----------
    source_py : path
        The adapter, ``fmus/<component>/<Name>.py``.
    out_dir : path
        Output folder (created if missing).
    structure : dict, optional
        Structural parameters written to ``resources/structure.json`` (e.g. ``{"n_slots": 64}``);
        a non-empty structure gives the file name ``Name-<hash8>.fmu``.
    force : bool
        Rebuild even if the hash matches.
    """
    source_py = Path(source_py).resolve()
    if not source_py.is_file():
        raise VbiError(f"{source_py}: FMU source not found")
    structure = dict(structure or {})
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / fmu_file_name(source_py, structure)
    digest = content_hash(source_py, structure)
    if not force and target.is_file() and _stored_hash(target) == digest:
        return BuildResult(target, False, digest)

    with tempfile.TemporaryDirectory(prefix="vbi_build_") as tmp:
        stage = Path(tmp) / "stage"
        stage.mkdir()
        for f, arcname in _payload_files(source_py):
            dest = stage / arcname
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, dest)
            if f.suffix == ".c":
                _compile_kernel(f, dest.with_name(kernel.library_name(f)))
        (stage / "structure.json").write_text(json.dumps(structure, indent=2, sort_keys=True))
        (stage / "requirements.txt").write_text(REQUIREMENTS)
        (stage / "build_info.json").write_text(
            json.dumps({"content_hash": digest, "source": source_py.name}, indent=2)
        )
        project_files = [stage / p for p in ("fmus", "structure.json", "requirements.txt")]
        project_files.append(stage / "build_info.json")
        partial = Path(tmp) / target.name
        _pythonfmu_build(source_py, stage / source_py.name, partial, project_files)
        add_c_host_shim(partial)
        _place(partial, target)  # a half-written FMU never sits at the target path
    return BuildResult(target, True, digest)


#: run by ``_pythonfmu_build`` in a child process: pythonfmu's build, its error on one line
_BUILDER = """
import json, sys
from pythonfmu.builder import FmuBuilder
args = json.loads(sys.argv[1])
try:
    FmuBuilder.build_FMU(args["script"], dest=args["dest"],
                         project_files=args["project_files"], canGetAndSetFMUstate=True)
except Exception as exc:
    print("vbi-build-error: " + (" ".join(str(exc).split()) or type(exc).__name__),
          file=sys.stderr)
    sys.exit(3)
"""


def _pythonfmu_build(source_py: Path, script: Path, dest: Path, project_files: list[Path]) -> None:
    """pythonfmu's FmuBuilder on the staged ``script``, in a fresh Python process.

    In this process, a second build of an adapter would import what the first left in
    ``sys.modules`` (the ``fmus`` modules of a staging folder since deleted) and describe the
    FMU by stale code.
    """
    args = {
        "script": str(script),
        "dest": str(dest),
        "project_files": [str(f) for f in project_files],
    }
    done = subprocess.run(
        [sys.executable, "-c", _BUILDER, json.dumps(args)],
        cwd=script.parent,
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines()
        said = [
            ln[len("vbi-build-error: ") :] for ln in lines if ln.startswith("vbi-build-error: ")
        ]
        reason = said[-1] if said else (lines[-1] if lines else f"exit status {done.returncode}")
        raise VbiError(f"{source_py}: FMU build failed: {reason}")


def _place(built: Path, target: Path) -> None:
    """Put ``built`` at ``target`` in one rename: copied beside it first (the staging folder
    may be on another file system, where a move copies into the target in place).

    Copies left by a build that was killed are removed (their process is gone).
    """
    for stray in target.parent.glob(f".{target.name}.*.part"):
        pid = stray.name[len(target.name) + 2 :].split("-")[0]
        if pid.isdigit() and not _alive(int(pid)):
            stray.unlink(missing_ok=True)
    beside = target.with_name(f".{target.name}.{os.getpid()}-{secrets.token_hex(4)}.part")
    try:
        shutil.copyfile(built, beside)
        os.replace(beside, target)
    finally:
        beside.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _compile_kernel(source: Path, target: Path) -> None:
    """Compile a C kernel into the FMU; without a compiler, warn (the numpy code runs)."""
    try:
        kernel.compile_kernel(source, target)
    except OSError as exc:
        warnings.warn(f"{source.name}: no compiled kernel in the FMU: {exc}", stacklevel=3)


def add_c_host_shim(fmu: Path) -> None:
    """Let C hosts (dlopen, RTLD_LOCAL) load ``fmu`` on Linux: orchestrator/shim, in place.

    Where the shim cannot be made (no gcc, a statically linked Python) the FMU is left as
    pythonfmu built it, with a warning: it still runs in Python hosts such as fmpy.
    """
    try:
        install_shim(fmu)
    except VbiError as exc:
        warnings.warn(f"{fmu.name}: not loadable by C hosts: {exc}", stacklevel=2)


def build_all(
    out_dir: str | Path = FMU_CACHE, force: bool = False, fmus_dir: Path = FMUS_DIR
) -> list[BuildResult]:
    """Build every FMU under ``fmus_dir`` with its default structure, one per core at a time
    (a build is mostly child processes: pythonfmu's builder, the C compiler; each stages in a
    folder of its own and moves its FMU into place whole). In the order of ``fmu_sources``."""
    sources = fmu_sources(fmus_dir)
    workers = max(1, min(len(sources), len(os.sched_getaffinity(0))))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(lambda src: build_fmu(src, out_dir, None, force), sources))
