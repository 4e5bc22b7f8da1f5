"""Fuzz the vbi command line and the SSD/SSV files: N new examples, a tally of the outcomes.

    .venv/bin/python scripts/fuzz_cli.py --examples 300 [--seed 1] [--quick] [--keep DIR]

The examples and the property are those of tests/robustness/fuzzing.py (the test suite runs a
fixed few of them); here they are new each seed, and an example that breaks the property does
not stop the run: it is listed at the end, with its command line, and its folder (the mutated
system, the run folder) is kept under ``--keep`` (default results/fuzz/) to reproduce it.
Prints the count of examples, the outcomes by command and exit code, and the most frequent
error lines (numbers and paths left out). Exit code 1 if any example broke the property.
"""

from __future__ import annotations

import argparse
import collections
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests" / "robustness")]

import fuzzing  # noqa: E402
from hypothesis import HealthCheck, given, seed, settings  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--examples", type=int, default=200, help="how many examples (default 200)")
    p.add_argument("--seed", type=int, default=None, help="hypothesis seed (default: random)")
    p.add_argument("--quick", action="store_true", help="leave out the slow commands")
    p.add_argument("--subprocess", type=float, default=0.05, help="share run as subprocesses")
    p.add_argument("--keep", type=Path, default=ROOT / "results" / "fuzz",
                   help="where the folders of failing examples are kept")  # fmt: skip
    args = p.parse_args()

    tally: collections.Counter[str] = collections.Counter()
    kinds: collections.Counter[str] = collections.Counter()
    systems: collections.Counter[str] = collections.Counter()
    failures: list[tuple[fuzzing.Example, fuzzing.Outcome, Path]] = []
    seconds: list[float] = []
    started = time.perf_counter()
    base = Path(tempfile.mkdtemp(prefix="vbi-fuzz-"))

    with fuzzing.read_only_folder(base) as read_only:

        @settings(max_examples=args.examples, deadline=None, database=None,
                  suppress_health_check=list(HealthCheck))  # fmt: skip
        @given(example=fuzzing.examples(quick=args.quick))
        def one(example: fuzzing.Example) -> None:
            if example.subprocess and args.subprocess <= 0:
                example = fuzzing.Example(**{**example.__dict__, "subprocess": False})
            workdir = Path(tempfile.mkdtemp(dir=base, prefix="example-"))
            outcome = fuzzing.run_example(example, workdir, read_only)
            seconds.append(outcome.seconds)
            where = "subprocess" if example.subprocess else "in-process"
            tally[f"{example.command} ({where}): {outcome.kind.split(':')[0]}"] += 1
            systems[example.system] += 1
            kinds[outcome.kind] += 1
            if outcome.violations:
                kept = args.keep / f"{len(failures) + 1:03d}"
                shutil.rmtree(kept, ignore_errors=True)
                shutil.copytree(workdir, kept, symlinks=True)
                failures.append((example, outcome, kept))
            shutil.rmtree(workdir, ignore_errors=True)
            n = len(seconds)
            if n % 25 == 0:
                took = time.perf_counter() - started
                print(f"  {n} examples, {len(failures)} breaking the property, {took:.0f} s",
                      file=sys.stderr, flush=True)  # fmt: skip

        if args.seed is not None:
            one = seed(args.seed)(one)
        one()
    shutil.rmtree(base, ignore_errors=True)

    total = time.perf_counter() - started
    print(f"{len(seconds)} examples in {total:.0f} s (slowest {max(seconds):.1f} s)")
    print("systems: " + ", ".join(f"{name} {n}" for name, n in systems.most_common()))
    print("outcomes by command:")
    for key, n in sorted(tally.items()):
        print(f"  {n:5d}  {key}")
    print("most frequent outcomes:")
    for key, n in kinds.most_common(25):
        print(f"  {n:5d}  {key}")
    print(f"{len(failures)} examples broke the property")
    for example, outcome, kept in failures:
        print(f"- {example}\n    exit {outcome.code}: {'; '.join(outcome.violations)}")
        tail = [line for line in outcome.stderr.splitlines() if line.strip()][-3:]
        for line in tail:
            print(f"    | {line[:300]}")
        print(f"    kept in {kept}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
