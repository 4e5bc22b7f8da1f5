"""Checks the exchange tests make of one FMU instance, whichever tool built the FMU.

``assert_initialization_fails`` is the user's view of a bad parameter: the FMU refuses it when
it leaves initialisation mode, and the master's error names the instance and what the FMU said.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.errors import VbiError
from orchestrator.fmu import FmuDescription, FmuInstance


def assert_initialization_fails(fmu: Path, name: str, value: float, match: str) -> None:
    """An instance "car" of ``fmu`` given the start value ``name = value`` must fail
    ``exit_initialization`` with a VbiError matching ``match``; it is freed either way."""
    instance = FmuInstance("car", FmuDescription(fmu))
    try:
        instance.set_start_value(name, value)
        instance.setup(0.0, 1.0)
        with pytest.raises(VbiError, match=match):
            instance.exit_initialization()
    finally:
        instance.terminate_and_free()
