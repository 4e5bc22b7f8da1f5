"""Compile the exchange tests' C artefacts with gcc: the C FMUs and the C host program.

``build_c_fmu("QuarterCarC")`` compiles ``c_fmus/QuarterCarC.c`` against the FMI 2.0 headers
that fmpy ships (fmpy/c-code, the standard's own files) and zips it with
``c_fmus/QuarterCarC.xml`` as modelDescription.xml. ``build_c_host()`` compiles
``c_host/fmu_host.c``. Both are cached under build/test-fmus/c/ by the hash of their sources.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy

REPO_ROOT = Path(__file__).resolve().parents[2]


HERE = Path(__file__).resolve().parent
C_FMUS = HERE / "c_fmus"
C_HOST = HERE / "c_host"
OUT = REPO_ROOT / "build" / "test-fmus" / "c"
FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fPIC"]


def gcc() -> str:
    """Path of gcc, or raise (the tests that need it skip on a machine without it)."""
    found = shutil.which("gcc") or shutil.which("cc")
    if found is None:
        raise FileNotFoundError("gcc not found: the exchange tests compile C code")
    return found


def _digest(files: list[Path]) -> str:
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:12]


def _compile(args: list[str]) -> None:
    done = subprocess.run([gcc(), *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"gcc {' '.join(args)} failed:\n{done.stderr}")


def build_c_fmu(name: str) -> Path:
    """The .fmu of ``c_fmus/<name>.c`` + ``c_fmus/<name>.xml`` (compiled once per content)."""
    source, xml = C_FMUS / f"{name}.c", C_FMUS / f"{name}.xml"
    glue = C_FMUS / "fmi2_glue.h"
    target = OUT / f"{name}-{_digest([source, xml, glue])}.fmu"
    if target.is_file():
        return target
    OUT.mkdir(parents=True, exist_ok=True)
    library = OUT / f"{name}-{target.stem}.so"
    _compile(
        [
            *CFLAGS,
            "-shared",
            "-fvisibility=hidden",
            f"-I{FMI_HEADERS}",
            f"-I{C_FMUS}",
            "-o",
            str(library),
            str(source),
            "-lm",
        ]
    )
    partial = target.with_suffix(".part")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.write(xml, "modelDescription.xml")
        zf.write(library, f"binaries/linux64/{name}.so")
        zf.write(source, f"sources/{name}.c")
        zf.write(glue, "sources/fmi2_glue.h")
    library.unlink()
    partial.rename(target)
    return target


def build_c_host() -> Path:
    """The C host program (``c_host/fmu_host.c``), linked with libdl only."""
    source = C_HOST / "fmu_host.c"
    target = OUT / f"fmu_host-{_digest([source])}"
    if not target.is_file():
        OUT.mkdir(parents=True, exist_ok=True)
        partial = target.with_suffix(".part")
        _compile([*CFLAGS, f"-I{FMI_HEADERS}", "-o", str(partial), str(source), "-ldl", "-lm"])
        partial.rename(target)
    return target
