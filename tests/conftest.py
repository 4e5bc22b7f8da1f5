"""Shared fixtures: real FMUs built once per content hash into build/test-fmus/, and the
cheapest EDWL database of the 5-span bridge (built once per test session)."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.build import build_fmu
from orchestrator.studies import cases
from orchestrator.studies.edwl import Database
from orchestrator.studies.grid import CaseSpec, StudyGrid

REPO_ROOT = Path(__file__).resolve().parents[1]
TEST_FMU_DIR = REPO_ROOT / "build" / "test-fmus"


@pytest.fixture(scope="session")
def fmu_builder():
    """``fmu_builder("fmus/road/Road.py", structure={...}) -> Path`` of the built .fmu."""

    def build(source: str | Path, structure: dict | None = None) -> Path:
        return build_fmu(REPO_ROOT / source, TEST_FMU_DIR, structure).path

    return build


@pytest.fixture(scope="session")
def one_speed_database(tmp_path_factory: pytest.TempPathFactory) -> tuple[Database, dict]:
    """(database, road) of the study road's ``one_speed`` EDWL database on the 5-span bridge.

    Eight single-vehicle coupled runs at 37.5 m/s on 2 Dask workers, into a session folder
    laid out as the study's cache (``VBI_EDWL_CACHE``), so ``vbi study --option
    edwl_grid="one_speed" --option one_road=true`` run with that cache finds it built.
    """
    cache = tmp_path_factory.mktemp("edwl-cache")
    study_seed = StudyGrid().study_seed  # vbi study's default
    seed = cases.road_seed(CaseSpec(1, 0.0, 0.07, 0, options={"one_road": True},
                                    study_seed=study_seed))  # fmt: skip
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cases, "CACHE", cache)
        database = cases.ensure_database(seed, "one_speed", serial=False, n_workers=2)
    return database, cases.database_road(seed)
