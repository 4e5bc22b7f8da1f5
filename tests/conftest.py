"""Shared fixtures: real FMUs built once per content hash into build/test-fmus/."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.build import build_fmu

REPO_ROOT = Path(__file__).resolve().parents[1]
TEST_FMU_DIR = REPO_ROOT / "build" / "test-fmus"


@pytest.fixture(scope="session")
def fmu_builder():
    """``fmu_builder("fmus/road/Road.py", structure={...}) -> Path`` of the built .fmu."""

    def build(source: str | Path, structure: dict | None = None) -> Path:
        return build_fmu(REPO_ROOT / source, TEST_FMU_DIR, structure).path

    return build
