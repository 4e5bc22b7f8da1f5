"""The shipped example systems composed from our FMUs are what their code writes.

ssp/examples/truck_crossing.ssd is written by ``orchestrator.studies.examples.write_examples`` (from
``orchestrator.studies.systems.convoy_system``): writing it again must give the same file, up
to where the FMUs are (sources are written relative to the SSD's folder), and the FMU variants
it names must be registered beside it (ssp/examples/fmu_variants.json).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from orchestrator.studies.examples import EXAMPLES_DIR, write_examples

_SOURCE = re.compile(r'source="[^"]*/([^"/]+\.fmu)"')


def _without_folders(text: str) -> str:
    return _SOURCE.sub(r'source="\1"', text)


def test_shipped_examples_are_what_the_code_writes(tmp_path: Path) -> None:
    written = write_examples(tmp_path)
    assert written, "no example written"
    for path in written:
        shipped = EXAMPLES_DIR / path.name
        again = "python -m orchestrator.studies.examples"
        assert shipped.is_file(), f"{shipped} is not shipped: run {again}"
        assert _without_folders(path.read_text()) == _without_folders(shipped.read_text()), (
            f"{shipped} differs from what orchestrator.studies.examples writes: "
            "python -m orchestrator.studies.examples"
        )
    registry = json.loads((EXAMPLES_DIR / "fmu_variants.json").read_text())
    for name, variant in json.loads((tmp_path / "fmu_variants.json").read_text()).items():
        assert registry.get(name) == variant, f"{name} is not in ssp/examples/fmu_variants.json"
