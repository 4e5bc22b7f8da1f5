"""Hosts that keep our FMUs alive until the process ends exit cleanly (rc 0, nothing on stderr).

A Python script holds one instance of every FMU ``vbi build`` makes, at module level, and never
frees it: the interpreter's and the C library's teardown then run with the FMUs loaded. Run
with the normal allocator ten times in a row, and once with every allocation in its own memory
mapping (``glibc.malloc.mmap_threshold=0``): a free then unmaps the memory, so a later write
into a freed block is a segmentation fault every time instead of a heap corruption that aborts
only now and then ("free(): corrupted unsorted chunks").
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.build import fmu_sources

HOLD_ALL = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

HELD = []
for path in sys.argv[2:]:
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="held")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 1e-3)
    if sys.argv[1] == "free":  # fmpy's own clean-up: terminate, free, unload the library
        fmu.terminate()
        fmu.freeInstance()
    HELD.append(fmu)
print("held", len(HELD))
"""

EVERY_ALLOCATION_MAPPED = "glibc.malloc.mmap_threshold=0"


@pytest.fixture(scope="module")
def every_fmu(fmu_builder) -> list[str]:
    return [str(fmu_builder(src)) for src in fmu_sources()]


def _host(tmp_path: Path, fmus: list[str], mode: str = "hold", tunables: str = ""):
    script = tmp_path / "hold.py"
    script.write_text(HOLD_ALL)
    env = dict(os.environ)
    if tunables:
        env["GLIBC_TUNABLES"] = tunables
    return subprocess.run([sys.executable, str(script), mode, *fmus], capture_output=True,
                          text=True, env=env, timeout=300)  # fmt: skip


def _assert_clean(done: subprocess.CompletedProcess, n: int) -> None:
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == f"held {n}"
    assert done.stderr == ""


@pytest.mark.slow
def test_a_script_holding_every_fmu_exits_cleanly_ten_times(every_fmu, tmp_path):
    assert len(every_fmu) >= 9
    for _ in range(10):
        _assert_clean(_host(tmp_path, every_fmu), len(every_fmu))


# pythonfmu's binary is the same in every FMU: two light ones show it (every allocation
# mapped makes a heavy FMU's start slow)
LIGHT = ("Oscillator", "MovingLoad")


def test_no_write_into_freed_memory_at_exit(every_fmu, tmp_path):
    fmus = [p for p in every_fmu if Path(p).stem in LIGHT]
    _assert_clean(_host(tmp_path, fmus, tunables=EVERY_ALLOCATION_MAPPED), len(LIGHT))


def test_fmpy_free_and_unload_then_exit_is_clean(every_fmu, tmp_path):
    fmus = [p for p in every_fmu if Path(p).stem in LIGHT]
    _assert_clean(_host(tmp_path, fmus, "free", EVERY_ALLOCATION_MAPPED), len(LIGHT))
