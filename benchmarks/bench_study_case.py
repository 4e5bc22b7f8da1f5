"""One study case's cost before and after a change, and whether its numbers stayed the same.

``orchestrator.studies.cases.run_case`` (the case function of ``vbi study``: set-up, 40 s of
traffic on the fleet path, summary) at year 20, alpha = 5 %, for rho = 0.07, 0.15 and 0.30,
as a study's worker runs it: one process, case after case (a first case warms the process up
and is not counted). "Before" and "after" are measured side by side in one run: the sources
(fmus/, orchestrator/, ssp/) of ``--before`` (a git revision, default where this branch left
``main``) and of the working tree, each copied into a temporary folder and run in alternating
child processes, ``--rounds`` rounds; each child runs ``--repeats`` replicates per rho. Times
are CPU time of the child (``time.process_time``; the machine is shared), the mean over a
child's replicates, the least over the rounds. Each result (every number but the wall time)
is hashed: equal hashes mean the same numbers bit for bit. Prints a table and writes
benchmarks/results/study_case.txt. It asserts nothing.

    .venv/bin/python benchmarks/bench_study_case.py [--before REV] [--rounds 2] [--repeats 2]
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from source_trees import before_after_parser, before_after_trees, merge_best, run_child

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "results" / "study_case.txt"
RHOS = (0.07, 0.15, 0.30)
PACKAGES = ("fmus", "orchestrator", "ssp")


def run_worker(tree: Path, work: Path, round_: int, repeats: int) -> dict[str, Any]:
    out = work / f"{tree.name}-{round_}.json"
    args = ["--worker", str(tree), "--work", str(work), "--json", str(out),
            "--repeats", str(repeats)]  # fmt: skip
    return run_child(__file__, tree, out, args, {"VBI_CACHE": str(work / f"cache-{tree.name}"),
                                                 "OPENBLAS_NUM_THREADS": "1"})  # fmt: skip


def main() -> None:
    parser = before_after_parser(__doc__.splitlines()[0], rounds=2, repeats=2)
    args = parser.parse_args()
    if args.worker:
        worker(args)
        return
    best: dict[str, dict[str, float]] = {"before": {}, "after": {}}
    hashes: dict[str, dict[str, str]] = {}
    with before_after_trees(args.before, PACKAGES, "bench_study_case_") as made:
        work, trees, full, head = made
        for round_ in range(args.rounds):
            for label, tree in trees.items():
                got = run_worker(tree, work, round_, args.repeats)
                hashes[label] = got.pop("hashes")
                merge_best(best[label], got)
    lines = [
        "One study case (run_case: year 20, alpha 5 %, 40 s of traffic, fleet path, on the "
        "default engine of each tree)",
        f"before: {full[:12]}; after: the working tree on {head}",
        f"CPU s per case (time.process_time), mean of {args.repeats} replicates after a warm-up "
        f"case, least of {args.rounds} alternating rounds; {os.cpu_count()} cores, shared",
        "",
        f"{'rho':>5} {'before':>8} {'after':>8} {'after/before':>13}  same numbers",
    ]
    for rho in RHOS:
        key = f"{rho:g}"
        b, a = best["before"][key], best["after"][key]
        same = "yes" if hashes["before"][key] == hashes["after"][key] else "NO"
        lines.append(f"{rho:5g} {b:8.2f} {a:8.2f} {a / b:13.2f}  {same}")
    sys.path.insert(0, str(REPO / "benchmarks"))
    from results_file import publish

    publish(lines, OUT)


def worker(args: Any) -> None:
    """In the tree's folder: the cases, their mean CPU time per rho and their results' hash."""
    sys.path.insert(0, os.getcwd())
    from orchestrator.studies.cases import run_case
    from orchestrator.studies.grid import CaseSpec, StudyGrid

    seed = StudyGrid().study_seed
    with tempfile.TemporaryDirectory() as tmp:
        run_case(CaseSpec(year=19, alpha=0.05, rho=0.15, seed=99, study_seed=seed), Path(tmp))
        out: dict[str, Any] = {"hashes": {}}
        for rho in RHOS:
            digest, spent = hashlib.sha256(), 0.0
            for k in range(args.repeats):
                spec = CaseSpec(year=20, alpha=0.05, rho=rho, seed=k, study_seed=seed)
                started = time.process_time()
                result = run_case(spec, Path(tmp))
                spent += time.process_time() - started
                result = {k: v for k, v in result.items() if "wall" not in k}
                digest.update(json.dumps(result, sort_keys=True, default=str).encode())
            out[f"{rho:g}"] = spent / args.repeats
            out["hashes"][f"{rho:g}"] = digest.hexdigest()
    Path(args.json).write_text(json.dumps(out))


if __name__ == "__main__":
    main()
