"""The quarter cars' database runs over a rigid deck against their runs over the bridge.

    vbi study --quick                                                   # rigid deck (default)
    vbi study --quick --option edwl_grid=quick_coupled --name quick-coupled
    python scripts/compare_rigid_deck.py results/quick results/quick-coupled

The EDWL database runs the quarter cars (light truck, car) without the Bridge FMU
(``edwl.COUPLED_TYPES``, docs/traffic_on_bridge.md section 3). This script measures what that
choice costs, from two finished studies of the same grid, one per database:

1. loads: each quarter-car run of the two databases (every lane and speed), the rms and the
   largest difference of the dynamic load Fz over the deck, and the runs' wall times;
2. results: Rd, Rs and IM of every case and span, and μ_t of every year, side by side.

Writes results/edwl_compare/rigid_deck.md (and .json) and prints the summary.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.paths import results_dir
from orchestrator.studies import cases
from orchestrator.studies.catalogue import TYPE_NAMES
from orchestrator.studies.edwl import Database

OUT = results_dir() / "edwl_compare"
KEYS = ["year", "alpha", "rho", "seed", "location"]


def database_of(study: Path) -> Path:
    """The EDWL database the study's cases used (the first case's record names it)."""
    first = sorted((study / "cases").glob("*.json"))[0]
    name = json.loads(first.read_text())["result"]["edwl.database"]
    return cases.CACHE / name


def load_differences(rigid: Path, coupled: Path) -> list[dict]:
    """Per quarter-car run: rms and max of the Fz difference over the deck, and wall times."""
    db_a, db_b = Database.load(rigid), Database.load(coupled)
    a, b = db_a.table, db_b.table
    deck = (a.x > 0.0) & (a.x < float(sum(a.meta["spans"])))
    walls = (a.meta["build"]["case_wall_time_s"], b.meta["build"]["case_wall_time_s"])
    lanes, speeds = list(a.meta["lanes"]), list(a.speeds)
    rows = []
    for c in (c for c in db_a.grid.cases(db_a.road) if c.rigid_deck):
        at = (lanes.index(c.lane), c.entry, speeds.index(c.speed))
        ra, rb = a.dfz[c.vtype][at][:, deck], b.dfz[c.vtype][at][:, deck]
        rows.append({
            "type": TYPE_NAMES[c.vtype], "lane": c.lane, "speed_m_s": c.speed,
            "rms_dynamic_N": float(np.sqrt(np.mean(rb**2))),
            "rms_change": float(np.sqrt(np.mean((ra - rb) ** 2) / np.mean(rb**2))),
            "max_change": float(np.abs(ra - rb).max() / np.abs(rb).max()),
            "wall_rigid_s": walls[0][c.case_id], "wall_coupled_s": walls[1][c.case_id],
        })  # fmt: skip
    return rows


def result_differences(rigid: Path, coupled: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per case and span: Rd, Rs, IM of both; per year: μ_t of both."""
    a = pd.read_csv(rigid / "tables" / "cases.csv")
    b = pd.read_csv(coupled / "tables" / "cases.csv")
    m = a.merge(b, on=KEYS, suffixes=("_rigid", "_coupled"))
    if len(m) != len(a) or len(m) != len(b):
        sys.exit(f"compare_rigid_deck: {rigid} and {coupled} are not the same grid")
    m["Rd_change"] = m.Rd_rigid / m.Rd_coupled - 1
    m["Rs_change"] = m.Rs_rigid / m.Rs_coupled - 1
    m["IM_change"] = m.IM_rigid - m.IM_coupled
    ta = pd.read_csv(rigid / "tables" / "table5.csv")[["year", "mean"]]
    tb = pd.read_csv(coupled / "tables" / "table5.csv")[["year", "mean"]]
    mu = ta.merge(tb, on="year", suffixes=("_rigid", "_coupled"))
    return m, mu


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("rigid", type=Path, help="study folder on the default database")
    p.add_argument("coupled", type=Path, help="the same study on edwl_grid=quick_coupled")
    args = p.parse_args(argv)
    loads = load_differences(database_of(args.rigid), database_of(args.coupled))
    m, mu = result_differences(args.rigid, args.coupled)
    summary = {
        "loads_rms_change_max": max(r["rms_change"] for r in loads),
        "loads_max_change_max": max(r["max_change"] for r in loads),
        "wall_rigid_s": sum(r["wall_rigid_s"] for r in loads),
        "wall_coupled_s": sum(r["wall_coupled_s"] for r in loads),
        "Rd_change_max_abs": float(m.Rd_change.abs().max()),
        "Rs_change_max_abs": float(m.Rs_change.abs().max()),
        "IM_change_max_abs": float(m.IM_change.abs().max()),
        "mu_t": mu.to_dict(orient="records"),
    }
    lines = [
        "# Quarter cars over a rigid deck against over the bridge (EDWL database)", "",
        f"Studies: `{args.rigid}` (rigid deck) and `{args.coupled}` (coupled).", "",
        "| type | lane | speed m/s | rms dynamic Fz, N | rms change | max change | wall rigid / "
        "coupled, s |", "|---|---|---|---|---|---|---|",
        *(f"| {r['type']} | {r['lane']} | {r['speed_m_s']:g} | {r['rms_dynamic_N']:.0f} | "
          f"{r['rms_change']:.2%} | {r['max_change']:.2%} | {r['wall_rigid_s']:.1f} / "
          f"{r['wall_coupled_s']:.1f} |" for r in loads),
        "", f"Every case and span ({len(m)} rows): Rd changes by at most "
        f"{summary['Rd_change_max_abs']:.3%}, Rs by {summary['Rs_change_max_abs']:.3%}, IM by "
        f"{summary['IM_change_max_abs']:.5f}.", "",
        "| year | μ_t rigid | μ_t coupled |", "|---|---|---|",
        *(f"| {r['year']} | {r['mean_rigid']:.4f} | {r['mean_coupled']:.4f} |"
          for r in summary["mu_t"]),
    ]  # fmt: skip
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "rigid_deck.md").write_text("\n".join(lines) + "\n")
    (OUT / "rigid_deck.json").write_text(json.dumps({"loads": loads, **summary}, indent=1))
    print("\n".join(lines))
    print(f"-> {OUT / 'rigid_deck.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
