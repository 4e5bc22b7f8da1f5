"""The fuzz of tests/robustness/fuzzing.py, a fixed and bounded set of examples.

The same examples every run (a fixed seed), most of them in this process (``main``), a few as
subprocesses with a timeout; scripts/fuzz_cli.py runs as many new ones as asked.
"""

from __future__ import annotations

import shutil
import tempfile

import fuzzing
import pytest
from hypothesis import HealthCheck, given, seed, settings

SETTINGS = dict(deadline=None, database=None, suppress_health_check=list(HealthCheck))


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    with fuzzing.read_only_folder(folder) as read_only:
        yield folder, read_only


def check(example: fuzzing.Example, workspace) -> None:
    folder, read_only = workspace
    workdir = tempfile.mkdtemp(dir=folder, prefix="example-")
    try:
        outcome = fuzzing.run_example(example, fuzzing.Path(workdir), read_only)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    assert not outcome.violations, (
        f"{example}\n  exit {outcome.code}; {'; '.join(outcome.violations)}\n"
        f"  stderr: {outcome.stderr[-1500:]}"
    )


@seed(20)
@settings(max_examples=150, **SETTINGS)
@given(example=fuzzing.examples(quick=True, in_subprocess=False))
def test_every_command_line_is_a_whole_result_or_one_error_line(example, workspace):
    check(example, workspace)


@seed(21)
@settings(max_examples=4, **SETTINGS)
@given(example=fuzzing.examples(quick=True, in_subprocess=True))
def test_the_same_in_a_subprocess_with_a_timeout(example, workspace):
    check(example, workspace)
