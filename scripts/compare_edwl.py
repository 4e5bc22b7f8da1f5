"""EDWL against fully coupled traffic on the 5-span bridge, and beside the paper (figure 11).

    python scripts/compare_edwl.py                 # the full comparison (about 30 min, 2 cores)
    python scripts/compare_edwl.py --stop 10       # shorter traffic runs
    python scripts/compare_edwl.py --jitter --database DB --stop 30   # the CA's slowing on/off
    python scripts/compare_edwl.py --grid --database DB --stop 30     # the quick speed grid

1. Builds (or reuses) the EDWL database of the road (orchestrator.studies.edwl_build).
2. Single vehicles (truck, light truck, car) over the 5-span bridge: EDWL against their own
   fully coupled runs (same start, same tyre seed).
3. Smooth, median and busy traffic (rho = 0.07, 0.15, 0.30), the same CA realisation through
   both paths: fully coupled at 1 ms, EDWL at 5 ms (and at 1 ms, to show the step is enough).
   Max vertical and lateral mid-span displacements of every span, Rs, impact factors and the
   governing span (orchestrator.studies.impact, as the study computes them), wall times; the
   busy/smooth ratio beside the paper's 2.28.
4. Writes results/edwl_compare/: comparison.json, comparison.md, histories (Parquet, 10 ms),
   figure11.png (vertical and lateral mid-span displacements, as the paper's figure 11).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from fmus.traffic.model import TrafficConfig, TrafficModel
from orchestrator.compose import SystemBuilder
from orchestrator.paths import results_dir
from orchestrator.simulate import Run, simulate
from orchestrator.studies import impact
from orchestrator.studies.catalogue import FIVE_SPANS, SCENARIOS
from orchestrator.studies.edwl import GRIDS, QUICK, Database, subset
from orchestrator.studies.edwl_build import build_database
from orchestrator.studies.systems import (
    convoy_traffic_system,
    traffic_parameters,
    traffic_record_patterns,
    traffic_slots,
    traffic_system,
)

OUT = results_dir() / "edwl_compare"
PAPER = {"smooth": 0.0486, "busy": 0.1106, "ratio": 2.28}  # m, max vertical mid-span (fig. 11)
MAIN_SPAN = 3  # the 90 m span


def run(builder: SystemBuilder, step: float) -> Run:
    return simulate(builder, traffic_record_patterns(), step=step)


def maxima(result: Run, t_from: float = 0.0) -> dict:
    """Per span, over t >= t_from: Rd = max |w_mid|, Rs = max |w_mid_static|, IM and the
    governing span as the study has them (orchestrator.studies.impact), and max |v_mid|."""
    sel = result.times >= t_from - 1e-12
    w = result.stack("bridge.span[{}].w_mid")[:, sel]
    ws = result.stack("bridge_static.span[{}].w_mid_static")[:, sel]
    v = result.stack("bridge.span[{}].v_mid")[:, sel]
    spans, gov = impact.span_impacts(impact.response_summary(w, ws))
    out = {
        f"span[{s.span}]": {"w_mid_max_abs": s.rd, "v_mid_max_abs": impact.peak_abs(v[s.span - 1]),
                            "w_mid_static_max_abs": s.rs, "IM": s.im}
        for s in spans
    }  # fmt: skip
    out["governing"] = {"span": f"span[{gov}]", **out[f"span[{gov}]"]}
    out["max_over_spans"] = {
        key: max(out[f"span[{s.span}]"][key] for s in spans)
        for key in ("w_mid_max_abs", "v_mid_max_abs")
    }
    return out


def rel(a: float, b: float) -> float:
    """a / b - 1, NaN where b is 0 (nothing on that span yet)."""
    return a / b - 1.0 if b else float("nan")


def save_history(path: Path, result: Run, every: float = 0.01) -> None:
    import pandas as pd

    times = result.times
    k = max(1, int(round(every / (times[1] - times[0]))))
    frame = pd.DataFrame({"time": times[::k], **{n: v[::k] for n, v in result.data.items()}})
    frame.to_parquet(path)


def single_vehicles(database: Database, road: dict, out: dict) -> None:
    """Each type alone at 37.5 m/s: EDWL against its own coupled run."""
    rows = {}
    for vtype, lane in ((1, 1), (2, 1), (3, 2)):
        approach = database.meta["approach_m"][f"t{vtype}-l{lane}-v37.5-e0"]
        stop = (approach + sum(FIVE_SPANS) + 6.0) / 37.5
        res = {}
        for path, step in (("coupled", 1e-3), ("edwl", 1e-3)):
            builder = convoy_traffic_system(
                f"single_{vtype}_{path}", [(vtype, lane, 37.5, -approach)], path=path,
                road=road, database=database, stop=stop, step=step,
                zone=(-approach - 1.0, 360.0),
            )  # fmt: skip
            result = run(builder, step)
            res[path] = (maxima(result), result.wall_time_s)
        c, e = res["coupled"][0], res["edwl"][0]
        rows[str(vtype)] = {
            "lane": lane,
            "speed": 37.5,
            "w_mid_max_abs_coupled": {s: c[s]["w_mid_max_abs"] for s in c if s.startswith("span")},
            "w_mid_max_abs_edwl": {s: e[s]["w_mid_max_abs"] for s in e if s.startswith("span")},
            "max_error": max(
                abs(e[s]["w_mid_max_abs"] / c[s]["w_mid_max_abs"] - 1)
                for s in c
                if s.startswith("span")
            ),  # fmt: skip
            "wall_s": {"coupled": res["coupled"][1], "edwl": res["edwl"][1]},
        }
        error = rows[str(vtype)]["max_error"]
        print(f"single vehicle type {vtype}: error of max |w_mid| {error:.2e}", flush=True)
    out["single_vehicle"] = rows


def platoon(database: Database, road: dict, out: dict) -> None:
    """Twelve vehicles at a constant 30 m/s in both lanes: EDWL differs only by interaction.

    At a grid speed, without speed or lane changes, each vehicle's EDWL loads are its own run's;
    what is left between the paths is the vehicles' coupling through the deck (assumption 2).
    """
    convoy = []
    for k in range(4):
        convoy += [(1, 1 + k % 2, 30.0, -150.0 - 45.0 * k), (2, 2 - k % 2, 30.0, -170.0 - 45.0 * k),
                   (3, 1 + k % 2, 30.0, -185.0 - 45.0 * k)]  # fmt: skip
    stop = (150.0 + 45.0 * 3 + 40.0 + 360.0) / 30.0
    res = {}
    for path in ("coupled", "edwl"):
        builder = convoy_traffic_system(f"platoon_{path}", convoy, path=path, road=road,
                                        database=database, stop=stop, step=1e-3,
                                        zone=(-150.0, 360.0))  # fmt: skip
        res[path] = maxima(run(builder, 1e-3))
    c, e = res["coupled"], res["edwl"]
    spans = [s for s in c if s.startswith("span[")]
    out["platoon"] = {
        "vehicles": len(convoy),
        "speed": 30.0,
        "w_mid_error": {s: rel(e[s]["w_mid_max_abs"], c[s]["w_mid_max_abs"]) for s in spans},
        "IM_difference": {s: e[s]["IM"] - c[s]["IM"] for s in spans},
        "w_mid_max_abs_coupled": {s: c[s]["w_mid_max_abs"] for s in spans},
    }
    worst = max(abs(v) for v in out["platoon"]["w_mid_error"].values())
    print(f"platoon: worst error of max |w_mid| {worst:.2e}", flush=True)


def traffic_runs(
    database: Database, quick: Database, road: dict, args: argparse.Namespace, out: dict
) -> dict:
    histories = {}
    out["traffic"] = {}
    for name, rho in SCENARIOS.items():
        if rho not in args.rhos:
            continue
        slots = traffic_slots(traffic_parameters(rho, args.seed), args.stop)
        common = dict(rho=rho, seed=args.seed, road=road, database=database, stop=args.stop,
                      n_slots=slots)  # fmt: skip
        row: dict = {"rho": rho, "slots": slots}
        runs = [
            ("coupled", "coupled", 1e-3, database),
            ("edwl", "edwl", 5e-3, database),
            ("edwl_1ms", "edwl", 1e-3, database),
            ("edwl_10ms", "edwl", 1e-2, database),
            ("edwl_quick", "edwl", 5e-3, quick),
        ]
        for key, path, step, db in runs:  # fmt: skip
            common["database"] = db
            builder = traffic_system(f"{name}_{key}", path=path, step=step, **common)
            n_fmus = len(builder.components)
            result = run(builder, step)
            wall = result.wall_time_s
            row[key] = {
                "step": step,
                "wall_s": wall,
                "wall_per_simulated_s": wall / args.stop,
                "fmus": n_fmus,
                "maxima": maxima(result),
                "maxima_after_10s": maxima(result, 10.0) if args.stop > 20 else None,
            }
            save_history(OUT / f"history_{name}_{key}.parquet", result)
            histories[(name, key)] = result
            print(f"{name} {key}: {wall:.1f} s wall, max |w_mid| "
                  f"{row[key]['maxima']['max_over_spans']['w_mid_max_abs'] * 1e3:.2f} mm",
                  flush=True)  # fmt: skip
        c, e, e1 = (row[k]["maxima"] for k in ("coupled", "edwl", "edwl_1ms"))
        spans = [s for s in c if s.startswith("span[")]
        row["edwl_error"] = {
            s: {"w_mid": rel(e[s]["w_mid_max_abs"], c[s]["w_mid_max_abs"]),
                "v_mid": rel(e[s]["v_mid_max_abs"], c[s]["v_mid_max_abs"]),
                "IM_difference": e[s]["IM"] - c[s]["IM"]}
            for s in spans
        }  # fmt: skip
        row["edwl_step_effect"] = {
            s: rel(e[s]["w_mid_max_abs"], e1[s]["w_mid_max_abs"]) for s in spans
        }
        e10 = row["edwl_10ms"]["maxima"]
        row["edwl_10ms_step_effect"] = {
            s: rel(e10[s]["w_mid_max_abs"], e1[s]["w_mid_max_abs"]) for s in spans
        }
        row["speed_up_10ms"] = row["coupled"]["wall_s"] / row["edwl_10ms"]["wall_s"]
        q = row["edwl_quick"]["maxima"]
        row["edwl_quick_error"] = {
            s: {"w_mid": rel(q[s]["w_mid_max_abs"], c[s]["w_mid_max_abs"]),
                "IM_difference": q[s]["IM"] - c[s]["IM"]}
            for s in spans
        }  # fmt: skip
        row["speed_up"] = row["coupled"]["wall_s"] / row["edwl"]["wall_s"]
        out["traffic"][name] = row
    return histories


def speed_jitter(database: Database, road: dict, args: argparse.Namespace) -> dict:
    """EDWL error with and without the CA's random slowing, on the same traffic seed.

    With p_slow = 0 free traffic keeps its speed (the grid's top speed) and its lane, so each
    vehicle's EDWL loads are its own run's; with the default p_slow = 0.25 speeds change every
    second and the trucks' slow body modes carry the speed history that EDWL cannot know.
    The difference between the two errors is the share of EDWL's error due to speed changes.
    """
    out: dict = {"database": str(database.path), "road": road, "seed": args.seed,
                 "stop": args.stop, "t_from": 10.0, "runs": {}}  # fmt: skip
    for name, rho in SCENARIOS.items():
        if rho not in args.rhos:
            continue
        for p_slow in (0.0, 0.25):
            overrides = {"p_slow": p_slow}
            slots = traffic_slots({**traffic_parameters(rho, args.seed), **overrides}, args.stop)
            row = {}
            for path, step in (("coupled", 1e-3), ("edwl", 5e-3)):
                builder = traffic_system(f"{name}_p{p_slow:g}_{path}", rho=rho, seed=args.seed,
                                         path=path, road=road, database=database,
                                         stop=args.stop, step=step, n_slots=slots,
                                         traffic_overrides=overrides)  # fmt: skip
                result = run(builder, step)
                row[path] = {"wall_s": result.wall_time_s, "maxima": maxima(result, out["t_from"])}
            c, e = row["coupled"]["maxima"], row["edwl"]["maxima"]
            spans = [k for k in c if k.startswith("span[")]
            row["w_mid_error"] = {
                k: rel(e[k]["w_mid_max_abs"], c[k]["w_mid_max_abs"]) for k in spans
            }
            row["IM_difference"] = {k: e[k]["IM"] - c[k]["IM"] for k in spans}
            out["runs"][f"{name} p_slow={p_slow:g}"] = row
            worst = max(abs(v) for v in row["w_mid_error"].values())
            print(f"{name} p_slow={p_slow:g}: worst EDWL error of max |w_mid| {worst:.2%}",
                  flush=True)  # fmt: skip
    return out


def jitter_markdown(out: dict) -> str:
    lines = ["# EDWL error and the CA's random slowing (scripts/compare_edwl.py --jitter)", "",
             f"Database {out['database']}; traffic seed {out['seed']}; {out['stop']:g} s per "
             f"run, maxima over t >= {out['t_from']:g} s; coupled at 1 ms, EDWL at 5 ms.", "",
             "| traffic | EDWL error of max w_mid, spans 1-5 | IM difference, spans 1-5 |",
             "|---|---|---|"]  # fmt: skip
    for name, row in out["runs"].items():
        err = ", ".join(f"{v:+.2%}" for v in row["w_mid_error"].values())
        dim = ", ".join(f"{v:+.3f}" for v in row["IM_difference"].values())
        lines.append(f"| {name} | {err} | {dim} |")
    return "\n".join(lines) + "\n"


def deck_speed_shares(rho: float, seed: int, stop: float, edges: list[float]) -> list[float]:
    """Share of the vehicle-samples on the deck (every 0.01 s) in each speed band of ``edges``.

    From the Traffic FMU's own model (fmus.traffic.model), the traffic the runs see.
    """
    cfg = TrafficConfig.from_parameters(traffic_parameters(rho, seed))
    model = TrafficModel(cfg, (0, 0, 0), assign=False)
    speeds = []
    for k in range(1, int(stop / 0.01) + 1):
        veh = model.goto(k * 0.01)
        on = (veh["x"] >= 0.0) & (veh["x"] <= sum(FIVE_SPANS))
        speeds.append(veh["v"][on])
    counts, _ = np.histogram(np.concatenate(speeds), edges)
    return (counts / max(counts.sum(), 1)).tolist()


def quick_subset(database: Database, suffix: str) -> Database:
    """The database's part on the quick grid (edwl.QUICK), saved beside it."""
    table = subset(database.table, QUICK.speeds, len(QUICK.tyre_seeds))
    path = database.path.with_name(database.path.stem + suffix)
    return Database(table.save(path), table)


def grid_effect(database: Database, road: dict, args: argparse.Namespace) -> dict:
    """EDWL on a database against EDWL on its subset at the quick grid (edwl.QUICK).

    What the quick study's coarser speed grid costs in the maxima, per occupancy, with the
    share of deck samples slower than the grid's lowest speed (they get that speed's loads
    scaled down linearly to zero at rest).
    """
    quick = quick_subset(database, "-subset-quick.npz")
    speeds = QUICK.speeds
    table_speeds = [float(v) for v in database.table.speeds]
    out: dict = {"database": str(database.path), "grid": list(speeds),
                 "database_speeds": table_speeds, "seed": args.seed, "stop": args.stop,
                 "t_from": 10.0, "runs": {}}  # fmt: skip
    for name, rho in SCENARIOS.items():
        if rho not in args.rhos:
            continue
        slots = traffic_slots(traffic_parameters(rho, args.seed), args.stop)
        row: dict = {"rho": rho}
        for key, db in (("database", database), ("grid", quick)):
            builder = traffic_system(f"{name}_grid_{key}", rho=rho, seed=args.seed, path="edwl",
                                     road=road, database=db, stop=args.stop, step=5e-3,
                                     n_slots=slots)  # fmt: skip
            result = run(builder, 5e-3)
            row[key] = {"wall_s": result.wall_time_s, "maxima": maxima(result, out["t_from"])}
        a, b = row["database"]["maxima"], row["grid"]["maxima"]
        spans = [k for k in a if k.startswith("span[")]
        row["w_mid_error"] = {k: rel(b[k]["w_mid_max_abs"], a[k]["w_mid_max_abs"]) for k in spans}
        row["IM_difference"] = {k: b[k]["IM"] - a[k]["IM"] for k in spans}
        row["share_below_grid"] = deck_speed_shares(rho, args.seed, args.stop,
                                                    [0.0, speeds[0] - 1e-9, 99.0])[0]  # fmt: skip
        out["runs"][name] = row
        print(f"{name}: grid error of max |w_mid| "
              f"{max(abs(v) for v in row['w_mid_error'].values()):.2%}, "
              f"{row['share_below_grid']:.1%} of deck samples below {speeds[0]:g} m/s",
              flush=True)  # fmt: skip
    return out


def grid_markdown(out: dict) -> str:
    lines = ["# The quick database grid against its database (scripts/compare_edwl.py --grid)",
             "", f"Database {out['database']} (speeds {out['database_speeds']} m/s) against its "
             f"subset at {out['grid']} m/s; traffic seed {out['seed']}; EDWL at 5 ms, "
             f"{out['stop']:g} s per run, maxima over t >= {out['t_from']:g} s.", "",
             "| traffic | deck samples below the grid | error of max w_mid, spans 1-5 | "
             "IM difference, spans 1-5 |", "|---|---|---|---|"]  # fmt: skip
    for name, row in out["runs"].items():
        err = ", ".join(f"{v:+.2%}" for v in row["w_mid_error"].values())
        dim = ", ".join(f"{v:+.4f}" for v in row["IM_difference"].values())
        lines.append(f"| {name} (rho {row['rho']:g}) | {row['share_below_grid']:.1%} | {err} | "
                     f"{dim} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def paper_side_by_side(out: dict) -> None:
    t = out["traffic"]
    if "smooth" not in t or "busy" not in t:
        return
    side = {}
    for key in ("coupled", "edwl"):
        smooth = t["smooth"][key]["maxima"]["max_over_spans"]["w_mid_max_abs"]
        busy = t["busy"][key]["maxima"]["max_over_spans"]["w_mid_max_abs"]
        main_s = t["smooth"][key]["maxima"][f"span[{MAIN_SPAN}]"]["w_mid_max_abs"]
        main_b = t["busy"][key]["maxima"][f"span[{MAIN_SPAN}]"]["w_mid_max_abs"]
        side[key] = {"smooth_m": smooth, "busy_m": busy, "ratio": busy / smooth,
                     "main_span_ratio": main_b / main_s}  # fmt: skip
    side["paper"] = {"smooth_m": PAPER["smooth"], "busy_m": PAPER["busy"],
                     "ratio": PAPER["ratio"]}  # fmt: skip
    out["paper"] = side


def figure(histories: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in SCENARIOS if (n, "coupled") in histories]
    fig, axes = plt.subplots(2, len(FIVE_SPANS), figsize=(18, 6.5), sharex=True)
    colours = {"smooth": "tab:green", "median": "tab:blue", "busy": "tab:red"}
    for j in range(1, len(FIVE_SPANS) + 1):
        for name in names:
            for key, style in (("coupled", "-"), ("edwl", "--")):
                result = histories[(name, key)]
                label = f"{name} {key}" if j == 1 else None
                axes[0, j - 1].plot(result.times, result[f"bridge.span[{j}].w_mid"] * 100, style,
                                    color=colours[name], lw=0.8, label=label)  # fmt: skip
                axes[1, j - 1].plot(result.times, result[f"bridge.span[{j}].v_mid"] * 100, style,
                                    color=colours[name], lw=0.8)  # fmt: skip
        length = FIVE_SPANS[j - 1]
        axes[0, j - 1].set_title(f"span {j} ({length:g} m)")
        axes[1, j - 1].set_xlabel("t (s)")
    axes[0, 0].set_ylabel("vertical mid-span w (cm)")
    axes[1, 0].set_ylabel("lateral mid-span v (cm)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Mid-span displacements under smooth, median and busy traffic "
                 "(solid: fully coupled, dashed: EDWL) - cf. the paper's figure 11")  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def markdown(out: dict) -> str:
    lines = ["# EDWL against fully coupled traffic (scripts/compare_edwl.py)", ""]
    lines.append(f"Road {out['road']}, traffic seed {out['seed']}, {out['stop']} s per run.")
    lines.append("")
    if "single_vehicle" in out:
        lines += ["## Single vehicles at 37.5 m/s (EDWL vs own coupled run)", "",
                  "| type | max error of max w_mid over spans |", "|---|---|"]  # fmt: skip
        for t, r in out["single_vehicle"].items():
            lines.append(f"| {t} | {r['max_error']:.2e} |")
        lines.append("")
    if "platoon" in out:
        pl = out["platoon"]
        title = f"## Platoon: {pl['vehicles']} vehicles at {pl['speed']:g} m/s, both lanes"
        lines += [title, "", "| span | EDWL error of max w_mid | IM difference |", "|---|---|---|"]
        for s, err in pl["w_mid_error"].items():
            lines.append(f"| {s} | {err:+.3%} | {pl['IM_difference'][s]:+.5f} |")
        lines.append("")
    lines += [
        "## Traffic",
        "",
        "| traffic | path | FMUs | wall s | wall s per sim s | max w_mid mm (span) "
        "| max v_mid mm | IM gov. span |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, r in out["traffic"].items():
        for key in ("coupled", "edwl", "edwl_1ms", "edwl_10ms", "edwl_quick"):
            m = r[key]["maxima"]
            w = max(m[s]["w_mid_max_abs"] for s in m if s.startswith("span["))
            span = max((s for s in m if s.startswith("span[")), key=lambda s: m[s]["w_mid_max_abs"])
            lines.append(
                f"| {name} | {key} | {r[key]['fmus']} | {r[key]['wall_s']:.1f} | "
                f"{r[key]['wall_per_simulated_s']:.3f} | {w * 1e3:.3f} ({span}) | "
                f"{m['max_over_spans']['v_mid_max_abs'] * 1e3:.4f} | "
                f"{m['governing']['IM']:.4f} ({m['governing']['span']}) |"
            )
    lines += ["", "| traffic | span | EDWL error max w_mid | max v_mid | IM difference | "
              "5 (10) ms vs 1 ms | quick grid: w_mid, IM diff. | speed-up 5 (10) ms |",
              "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, r in out["traffic"].items():
        for s, e in r["edwl_error"].items():
            q = r["edwl_quick_error"][s]
            lines.append(f"| {name} | {s} | {e['w_mid']:+.2%} | {e['v_mid']:+.1%} | "
                         f"{e['IM_difference']:+.4f} | {r['edwl_step_effect'][s]:+.2%} "
                         f"({r['edwl_10ms_step_effect'][s]:+.2%}) | "
                         f"{q['w_mid']:+.2%}, {q['IM_difference']:+.4f} | "
                         f"{r['speed_up']:.1f} ({r['speed_up_10ms']:.1f}) |")  # fmt: skip
    if "paper" in out:
        p = out["paper"]
        lines += ["", "## Beside the paper (max vertical mid-span displacement over all spans)", "",
                  "| | smooth (cm) | busy (cm) | busy/smooth |", "|---|---|---|---|"]  # fmt: skip
        for key in ("coupled", "edwl", "paper"):
            lines.append(f"| {key} | {p[key]['smooth_m'] * 100:.3f} | {p[key]['busy_m'] * 100:.3f} "
                         f"| {p[key]['ratio']:.2f} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop", type=float, default=60.0, help="simulated s per traffic run")
    parser.add_argument("--seed", type=int, default=1, help="traffic seed")
    parser.add_argument("--road-seed", type=int, default=1)
    parser.add_argument("--phi", type=float, default=5e-6, help="phi(n0), class A (figure 8a)")
    parser.add_argument("--rhos", default="0.07,0.15,0.30")
    parser.add_argument("--database", type=Path, default=None)
    parser.add_argument("--skip-single", action="store_true")
    parser.add_argument("--platoon-only", action="store_true", help="add the platoon runs only")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--jitter", action="store_true", help="only the EDWL error with and without CA slowing"
    )
    parser.add_argument(
        "--grid", action="store_true", help="only the effect of the quick grid (edwl.QUICK)"
    )
    args = parser.parse_args()
    args.rhos = [float(r) for r in args.rhos.split(",")]
    OUT.mkdir(parents=True, exist_ok=True)
    road = {"seed": args.road_seed, "roughness_mode": 2, "phi_n0_given": args.phi}
    path = args.database or results_dir() / "edwl" / f"road-s{args.road_seed}-A.npz"
    started = time.perf_counter()
    if args.database is not None and args.database.is_file():
        database = Database.load(path)  # a given database, used as it is
        road = database.road
    else:
        database = build_database(path, road, GRIDS["full"], n_workers=args.workers,
                                  keep_cases=True)  # fmt: skip
    # the single measurements: results/edwl_compare/<name>.json and .md, nothing else
    for name, measure, write_markdown in (("grid", grid_effect, grid_markdown),
                                          ("jitter", speed_jitter, jitter_markdown)):  # fmt: skip
        if getattr(args, name):
            result = measure(database, road, args)
            (OUT / f"{name}.json").write_text(json.dumps(result, indent=2, default=float))
            (OUT / f"{name}.md").write_text(write_markdown(result))
            print(write_markdown(result))
            return
    out: dict = {"road": road, "seed": args.seed, "stop": args.stop,
                 "database": str(database.path),
                 "database_build_s": database.meta.get("build", {}).get("wall_time_s")}  # fmt: skip
    if args.platoon_only:
        old = json.loads((OUT / "comparison.json").read_text())
        platoon(database, road, old)
        (OUT / "comparison.json").write_text(json.dumps(old, indent=2, default=float))
        (OUT / "comparison.md").write_text(markdown(old))
        return
    if not args.skip_single:
        single_vehicles(database, road, out)
        platoon(database, road, out)
    quick = quick_subset(database, "-quick.npz")
    histories = traffic_runs(database, quick, road, args, out)
    paper_side_by_side(out)
    figure(histories, OUT / "figure11.png")
    out["wall_time_s"] = time.perf_counter() - started
    (OUT / "comparison.json").write_text(json.dumps(out, indent=2, default=float))
    (OUT / "comparison.md").write_text(markdown(out))
    print(markdown(out))


if __name__ == "__main__":
    main()
