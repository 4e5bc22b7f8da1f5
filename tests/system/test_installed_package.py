"""The package installed (not editable) into a fresh virtual environment, used outside its
checkout: from an empty folder, with the cache folder left at its default under
``$XDG_CACHE_HOME`` (orchestrator/paths.py).

- ``vbi build`` builds every FMU from the installed sources into ``$XDG_CACHE_HOME/vbi-cosim``
  and writes nothing into the current folder;
- ``vbi run`` on a shipped system, by its path inside the package (two_mass: the same numbers
  as this checkout's run of it, bit for bit) and by its name (the Yang & Yau sprung mass: the
  published 2.407 mm);
- ``vbi study --quick --out DIR`` (one year, one α, one seed, 2 s of traffic on the default
  fleet path) writes its tables and report, and gives the case's numbers of this checkout, bit
  for bit (with one BLAS thread per process, as scripts/test.sh runs the suite).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from orchestrator.build import fmu_sources
from orchestrator.compose import ensure_fmus
from orchestrator.simulate import simulate
from orchestrator.ssp import read_system
from orchestrator.studies.cases import run_case
from orchestrator.studies.grid import CaseSpec

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[2]
STUDY = ["--years", "1", "--alphas", "0", "--seeds", "1", "--option", "duration=2.0",
         "--workers", "2", "--no-progress"]  # fmt: skip


def _source_copy(target: Path) -> Path:
    """The checkout's files (tracked, and new ones git does not ignore), nothing built."""
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
        cwd=REPO, capture_output=True, text=True, check=True,
    ).stdout.split()  # fmt: skip
    for name in listed:
        if (REPO / name).is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, target / name)
    return target


def _install(source: Path, venv: Path) -> Path:
    """A fresh venv with the package installed from ``source`` (uv if there is one, as
    scripts/setup.sh installs); its python."""
    python = venv / "bin" / "python"
    has_uv = subprocess.run([sys.executable, "-m", "uv", "--version"], capture_output=True)
    if has_uv.returncode == 0:
        uv = [sys.executable, "-m", "uv"]
        subprocess.run([*uv, "venv", "-q", str(venv)], check=True)
        subprocess.run([*uv, "pip", "install", "-q", "--python", str(python), str(source)],
                       check=True)  # fmt: skip
    else:
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "-q", str(source)], check=True)
    return python


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> dict:
    root = tmp_path_factory.mktemp("installed")
    python = _install(_source_copy(root / "src"), root / "venv")
    (root / "work").mkdir()
    env = {k: v for k, v in os.environ.items()
           if k not in ("VBI_CACHE", "PYTHONPATH")}  # fmt: skip
    env.update(XDG_CACHE_HOME=str(root / "xdg"), OPENBLAS_NUM_THREADS="1")

    def vbi(*args: str) -> subprocess.CompletedProcess:
        done = subprocess.run([str(python.parent / "vbi"), *args], cwd=root / "work", env=env,
                              capture_output=True, text=True, timeout=1200)  # fmt: skip
        assert done.returncode == 0, done.stderr[-3000:]
        return done

    where = subprocess.run([str(python), "-c", "import orchestrator; print(orchestrator.__file__)"],
                           cwd=root / "work", env=env, capture_output=True, text=True)  # fmt: skip
    return {"root": root, "vbi": vbi, "package": Path(where.stdout.strip()).parents[1],
            "cache": root / "xdg" / "vbi-cosim", "work": root / "work"}  # fmt: skip


def test_the_installed_package_is_not_the_checkout(installed):
    assert installed["package"].name == "site-packages"
    data_files = (
        "ssp/params/bridge_5span.ssv",
        "ssp/verification/fmu_variants.json",
        "fmus/wheelloads/fleet_kernel.c",
        "orchestrator/shim/pyshim.c",
    )
    for data in data_files:
        assert (installed["package"] / data).is_file(), data


def test_vbi_build_fills_the_cache_folder_only(installed):
    installed["vbi"]("build")
    built = sorted(p.name for p in (installed["cache"] / "fmus").glob("*.fmu"))
    sources = sorted(p.stem + ".fmu" for p in fmu_sources())
    assert built == sources and "Bridge.fmu" in built
    assert list(installed["work"].iterdir()) == []


def test_vbi_run_a_shipped_system_by_path_and_by_name(installed):
    vbi, work = installed["vbi"], installed["work"]
    vbi("run", "ssp/examples/two_mass.ssd", "--out", "two_mass", "--record", "mass2.x",
        "--no-progress")  # fmt: skip
    theirs = pd.read_parquet(work / "two_mass" / "results.parquet")["mass2.x"].to_numpy()
    system = read_system(REPO / "ssp" / "examples" / "two_mass.ssd")
    ensure_fmus(system)
    ours = simulate(system, ["mass2.x"])["mass2.x"]
    assert np.abs(ours).max() > 0.01 and np.array_equal(theirs, ours)
    vbi("run", "sprung_mass_yang_yau", "--record", "bridge.span[1].w_mid", "--no-progress")
    (summary,) = (work / "results").glob("sprung_mass_yang_yau-*/summary.json")
    w_mid = json.loads(summary.read_text())["variables"]["bridge.span[1].w_mid"]
    assert w_mid["max_abs"] == pytest.approx(2.407e-3, rel=5e-3)  # Yang & Yau (1997)


def test_vbi_study_quick_gives_this_checkouts_numbers(installed, tmp_path):
    installed["vbi"]("study", "--quick", "--out", "quick", *STUDY)
    out = installed["work"] / "quick"
    assert (out / "report.html").is_file() and (out / "tables" / "table5.csv").is_file()
    (record,) = (json.loads(p.read_text()) for p in (out / "cases").glob("*.json"))
    assert record["case"]["path"] == "fleet"
    here = run_case(CaseSpec.from_dict(record["case"]), tmp_path)
    spans = [k for k in record["result"] if k.startswith("span[") and k.endswith(".max_abs")]
    assert len(spans) == 15  # Rd, Rs and the lateral peak of the five spans
    assert {k: here[k] for k in spans} == {k: record["result"][k] for k in spans}
