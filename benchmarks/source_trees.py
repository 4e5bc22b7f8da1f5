"""The two source trees a before/after benchmark compares, and the parent's part of running it.

A before/after benchmark (bench_traffic_setup.py, bench_road_traffic_step.py) runs the same
measurement in child processes on two copies of the sources, side by side in one run: the
working tree's packages copied as they are (``copy_tree``, uncommitted changes included), and
those of a git revision (``export_revision``; by default where this branch left main,
``default_before``). ``describe_head`` names what the "after" tree is; ``before_after_trees``
makes both. The parent's command line (``before_after_parser``), its child processes
(``run_child``) and the best time over the rounds (``merge_best``) are the same in each.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]


def copy_tree(source: Path, target: Path, packages: Sequence[str]) -> None:
    """The ``packages`` of the checkout ``source`` into ``target`` (no caches, no libraries)."""
    ignore = shutil.ignore_patterns("__pycache__", "*.so", "*.pyc")
    for package in packages:
        shutil.copytree(source / package, target / package, ignore=ignore)


def export_revision(rev: str, target: Path, packages: Sequence[str]) -> str:
    """The ``packages`` of git revision ``rev`` into ``target``; returns its full hash."""
    full = subprocess.run(["git", "-C", str(REPO), "rev-parse", rev], check=True,
                          capture_output=True, text=True).stdout.strip()  # fmt: skip
    target.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(REPO), "archive", full, *packages],
                             check=True, capture_output=True).stdout  # fmt: skip
    subprocess.run(["tar", "-x", "-C", str(target)], input=archive, check=True)
    return full


def default_before() -> str:
    """Where HEAD left main (the merge base), or HEAD itself outside a branch of main."""
    done = subprocess.run(["git", "-C", str(REPO), "merge-base", "HEAD", "main"],
                          capture_output=True, text=True)  # fmt: skip
    return done.stdout.strip() if done.returncode == 0 else "HEAD"


def describe_head(packages: Sequence[str]) -> str:
    """HEAD's short hash, and whether ``packages`` have uncommitted changes."""
    head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                          capture_output=True, text=True).stdout.strip()  # fmt: skip
    dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", *packages],
                           capture_output=True, text=True).stdout.strip()  # fmt: skip
    return head + (f" with uncommitted changes in {', '.join(packages)}" if dirty else "")


@contextmanager
def before_after_trees(
    before: str | None, packages: Sequence[str], prefix: str
) -> Iterator[tuple[Path, dict[str, Path], str, str]]:
    """A temporary folder (removed afterwards) holding the "before" tree (``packages`` of
    revision ``before``, default ``default_before()``) and the "after" tree (the working
    tree's): (the folder, {"before": its tree, "after": its tree}, the revision's full hash,
    ``describe_head``)."""
    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        work = Path(tmp)
        trees = {"before": work / "before", "after": work / "after"}
        full = export_revision(before or default_before(), trees["before"], packages)
        copy_tree(REPO, trees["after"], packages)
        yield work, trees, full, describe_head(packages)


def before_after_parser(description: str, rounds: int, repeats: int) -> argparse.ArgumentParser:
    """The options of a before/after benchmark: ``--before``, ``--rounds``, ``--repeats``, and
    the ``--worker``, ``--work`` and ``--json`` its parent gives its child processes."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--before", default=None, help="git revision (default: merge-base main)")
    parser.add_argument("--rounds", type=int, default=rounds)
    parser.add_argument("--repeats", type=int, default=repeats)
    parser.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--work", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--json", default=None, help=argparse.SUPPRESS)
    return parser


def run_child(
    script: str, tree: Path, out: Path, args: Sequence[str], env: dict[str, str] | None = None
) -> dict[str, Any]:
    """Run ``script`` with ``args`` in a child process whose working folder is ``tree`` (so
    that it imports that tree's packages; no bytecode written into it, ``env`` added to the
    environment) and return the JSON it wrote to ``out``."""
    cmd = [sys.executable, script, *args]
    environment = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1", **(env or {})}
    subprocess.run(cmd, check=True, env=environment, cwd=str(tree))
    return json.loads(out.read_text())


def merge_best(best: dict[str, float], new: dict[str, float]) -> None:
    """Keep in ``best`` the smaller of its value and ``new``'s of every key of ``new``: the
    best over the rounds."""
    for key, value in new.items():
        best[key] = min(best.get(key, math.inf), value)
