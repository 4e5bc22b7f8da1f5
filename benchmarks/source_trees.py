"""The two source trees a before/after benchmark compares: a git revision and the working tree.

A before/after benchmark (bench_traffic_setup.py, bench_road_traffic_step.py) runs the same
measurement in child processes on two copies of the sources, side by side in one run: the
working tree's packages copied as they are (``copy_tree``, uncommitted changes included), and
those of a git revision (``export_revision``; by default where this branch left main,
``default_before``). ``describe_head`` names what the "after" tree is.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path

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
