"""Building an FMU twice in one process, across file systems, and an FMU that will not unpack.

- A second build of an adapter in one process describes the sources as they are then, not the
  modules the first build imported (pythonfmu imports the adapter to read its variables).
- A rebuild puts the new FMU at its path in one rename, also when the staging folder is on
  another file system (there ``shutil.move`` copies into the old file in place, under the
  feet of anyone reading it).
- An FMU whose archive is damaged is one line naming the system, the component and the FMU,
  and leaves nothing unpacked behind.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest

from orchestrator.build import build_fmu
from orchestrator.paths import PACKAGE_ROOT as REPO_ROOT

PROBE = '''
from fmus.common.slave import VbiSlave
from fmus.probe.table import NAMES


class Probe(VbiSlave):
    """A parameter per name of table.NAMES."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in NAMES:
            self.add_parameter(name, 1.0, "a parameter", "m")
        self.add_scalar("y", "output", 0.0, "an output", "m")

    def advance(self, current_time, step_size):
        pass
'''

BUILD_TWICE = """
import json, sys, zipfile
from pathlib import Path
from fmpy import read_model_description
from orchestrator.build import build_fmu
from orchestrator.paths import FMUS_DIR

source, out = FMUS_DIR / "probe" / "Probe.py", Path(sys.argv[1])
names = []
for table in ('NAMES = ["a"]', 'NAMES = ["a", "b"]'):
    (FMUS_DIR / "probe" / "table.py").write_text(table + "\\n")
    built = build_fmu(source, out)
    assert built.rebuilt
    names.append([v.name for v in read_model_description(str(built.path)).modelVariables])
print(json.dumps(names))
"""


def test_a_second_build_in_one_process_reads_the_sources_as_they_are_now(tmp_path):
    # a copy of the package with an FMU of its own, whose variables come from another module
    package = tmp_path / "package"
    ignore = shutil.ignore_patterns("__pycache__", "*.so")
    shutil.copytree(REPO_ROOT / "orchestrator", package / "orchestrator", ignore=ignore)
    shutil.copytree(REPO_ROOT / "fmus" / "common", package / "fmus" / "common", ignore=ignore)
    (package / "fmus" / "probe").mkdir()
    (package / "fmus" / "probe" / "Probe.py").write_text(PROBE)
    env = {**os.environ, "PYTHONPATH": str(package), "VBI_CACHE": str(tmp_path / "cache")}
    done = subprocess.run([sys.executable, "-c", BUILD_TWICE, str(tmp_path / "fmus")], env=env,
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr
    first, second = json.loads(done.stdout.strip().splitlines()[-1])
    assert first == ["a", "y"]
    assert second == ["a", "b", "y"]  # not the NAMES the first build imported


def test_a_rebuild_replaces_the_fmu_in_one_rename_from_another_file_system(tmp_path):
    other = Path("/dev/shm")
    if not other.is_dir() or os.stat(other).st_dev == os.stat(tmp_path).st_dev:
        pytest.skip("needs a staging folder on another file system (/dev/shm)")
    staging = Path(tempfile.mkdtemp(prefix="vbi-test-", dir=other))
    try:
        out = tmp_path / "fmus"
        first = build_fmu(REPO_ROOT / "fmus" / "examples" / "Oscillator.py", out).path
        reader = tmp_path / "held.fmu"  # what a process reading the old FMU still holds
        os.link(first, reader)
        before = reader.read_bytes()
        code = ("import sys; from orchestrator.build import build_fmu; "
                "build_fmu(sys.argv[1], sys.argv[2], force=True)")  # fmt: skip
        env = {**os.environ, "TMPDIR": str(staging)}
        done = subprocess.run(
            [sys.executable, "-c", code, str(REPO_ROOT / "fmus/examples/Oscillator.py"), str(out)],
            env=env, capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        assert not first.samefile(reader), "the new FMU was written into the old file"
        assert reader.read_bytes() == before
        assert zipfile.ZipFile(first).testzip() is None
        assert sorted(p.name for p in out.iterdir()) == ["Oscillator.fmu"]  # no partial copy
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def test_an_fmu_that_will_not_unpack_is_one_line(tmp_path, fmu_builder):
    good = fmu_builder("fmus/examples/Oscillator.py")
    damaged = tmp_path / "damaged.fmu"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(damaged, "w") as dst:
        for info in src.infolist():
            dst.writestr(info.filename, src.read(info), compress_type=zipfile.ZIP_STORED)
    with zipfile.ZipFile(damaged) as zf:
        binary = zf.getinfo("binaries/linux64/Oscillator.so")
    data = bytearray(damaged.read_bytes())
    start = binary.header_offset + 30 + len(binary.filename) + 1000  # into its stored bytes
    data[start : start + 8] = b"damaged!"
    damaged.write_bytes(bytes(data))  # modelDescription.xml still reads: only the binary is bad
    ssd = tmp_path / "s.ssd"
    two_mass = (REPO_ROOT / "ssp" / "examples" / "two_mass.ssd").read_text()
    ssd.write_text(two_mass.replace("../../build/fmus/Oscillator.fmu", damaged.as_uri()))
    unpacked = tmp_path / "tmp"
    unpacked.mkdir()
    cmd = [sys.executable, "-m", "orchestrator.cli", "run", str(ssd), "--stop", "0.01",
           "--no-progress", "--out", str(tmp_path / "run")]  # fmt: skip
    done = subprocess.run(cmd, env={**os.environ, "TMPDIR": str(unpacked)}, capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    binary = "binaries/linux64/Oscillator.so"
    expected = ("vbi: error: ", str(ssd), "component 'mass", str(damaged),
                "cannot unpack the FMU", "Bad CRC-32", binary)  # fmt: skip
    for fragment in expected:
        assert fragment in lines[0], lines[0]
    assert list(unpacked.iterdir()) == []  # nothing unpacked is left
