"""The analysis of a study: from its case records to its tables and derived numbers.

``analyse(out_dir, records)`` writes under ``out_dir/tables``: every case and span
(``cases.csv``/``.parquet``), means and confidence intervals over seeds (``summary``), the
equivalent of the paper's table 5 (μ_t by year and α, years outside the case function's validity
marked and left out of the fit), the μ_t fit (``fit.json``) and the code values
(``codes.csv``); it returns them as an ``Analysis``, which ``orchestrator.studies.report``
draws. The arithmetic is ``orchestrator.studies.impact``'s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from orchestrator.errors import VbiError
from orchestrator.studies import impact
from orchestrator.studies.catalogue import FIVE_SPANS, bridge_first_vertical_frequency
from orchestrator.studies.grid import COMPONENT, STREAM_AXES, CaseSpec
from orchestrator.sweep import write_json_atomic

if TYPE_CHECKING:  # pandas is imported when the tables are made
    import pandas as pd


@dataclass
class Analysis:
    """The study's tables and derived numbers (what the report shows)."""

    table: pd.DataFrame  # one row per case and location
    summary: pd.DataFrame  # mean and CI over seeds
    table5: pd.DataFrame | None  # μ_t by year and α
    fit: impact.MuFit | None
    fit_note: str
    f1_hz: float
    f1_source: str
    im0: float
    codes: list[dict[str, Any]]
    spans_m: tuple[float, ...]
    governing: str
    rho_ref: float | None
    path_ref: str | None
    histories: dict[str, dict] = field(default_factory=dict)
    case_notes: list[str] = field(default_factory=list)


def invalid_years(table: pd.DataFrame, rho: float, path: str) -> dict[int, str]:
    """Years with a case outside the case function's validity, at ``rho`` and ``path``.

    Returns ``{year: the first case's invalid_reason}``, ascending (empty when every case of
    that ρ and path is valid).
    """
    if "invalid_reason" not in table:
        return {}
    rows = table[(table["location"] == "governing") & (table["path"] == path)]
    rows = rows[np.isclose(rows["rho"].astype(float), float(rho))]
    out: dict[int, str] = {}
    for year, why in zip(rows["year"], rows["invalid_reason"], strict=True):
        if isinstance(why, str) and why and int(year) not in out:
            out[int(year)] = why
    return dict(sorted(out.items()))


def table5_file(
    table5: pd.DataFrame,
    summary: pd.DataFrame,
    table: pd.DataFrame,
    im0: float,
    fit: impact.MuFit | None,
) -> pd.DataFrame:
    """Table 5 as written to ``tables/table5.csv``: per year, our μ_t for each α (columns
    ``alpha=a``) and their mean, the paper's beside them, the 95 % CI of each μ_t over the
    seeds (``alpha=a ci_low``/``ci_high``: the IM's CI divided by IM0) with the number of
    seeds, the road class of the year for each α and whether its roughness is capped at the
    top of class E (the road model's cap), our fit and its residual, and ``valid``."""
    t5 = table5.copy()
    paper = impact.PAPER_TABLE5
    for key in (0.0, 0.03, 0.05, "mean"):
        label = f"paper alpha={key:g}" if key != "mean" else "paper mean"
        t5[label] = [paper[key][y - 1] if 1 <= y <= 20 else math.nan for y in t5.index]
    rho, path = table5.attrs["rho"], table5.attrs["path"]
    gov = summary[(summary["location"] == "governing") & (summary["path"] == path)]
    gov = gov[np.isclose(gov["rho"].astype(float), float(rho))]
    cases = table[(table["location"] == "governing") & (table["path"] == path)]
    cases = cases[np.isclose(cases["rho"].astype(float), float(rho))]
    for alpha in sorted(set(gov["alpha"])):
        col = f"alpha={alpha:g}"
        cell = gov[np.isclose(gov["alpha"], alpha)].set_index("year")
        t5[f"{col} ci_low"] = cell["IM_ci_low"].reindex(t5.index) / im0
        t5[f"{col} ci_high"] = cell["IM_ci_high"].reindex(t5.index) / im0
        t5[f"{col} n_seeds"] = cell["n_seeds"].reindex(t5.index)
        here = cases[np.isclose(cases["alpha"], alpha)].groupby("year")
        if "road.class" in cases:
            t5[f"{col} road class"] = here["road.class"].first().reindex(t5.index)
        if {"road.phi_n0", "road.phi_n0_model"} <= set(cases):
            capped = here.apply(lambda g: bool((g["road.phi_n0_model"] > g["road.phi_n0"]).any()))
            t5[f"{col} road capped"] = capped.reindex(t5.index)
    valid = ~t5.index.isin(list(table5.attrs.get("invalid_years", {})))
    t5["fit"] = fit(t5.index.to_numpy(float)) if fit is not None else math.nan
    t5["residual"] = t5["mean"] - t5["fit"]
    t5["valid"] = valid
    return t5


def class_changes(table5_csv: pd.DataFrame) -> dict[str, list[tuple[int, int]]]:
    """For each α of a ``table5_file`` frame: [(year, road class)] where the class changes
    (its first year included)."""
    out: dict[str, list[tuple[int, int]]] = {}
    for col in table5_csv.columns:
        if not col.endswith(" road class"):
            continue
        changes, last = [], None
        for year, value in table5_csv[col].items():
            if isinstance(value, int | float) and math.isfinite(value) and value != last:
                changes.append((int(year), int(value)))
                last = value
        out[col.removesuffix(" road class")] = changes
    return out


def _resolve_f1(records: list[dict], f1_hz: float | None) -> tuple[float, str]:
    if f1_hz is not None:
        if not (math.isfinite(f1_hz) and f1_hz > 0):
            raise VbiError(f"{COMPONENT}: f1 = {f1_hz!r} Hz must be > 0")
        return float(f1_hz), "given on the command line"
    values = [r["result"].get("bridge.f1_vertical_hz") for r in records]
    values = [float(v) for v in values if isinstance(v, int | float)]
    if values:
        return float(np.median(values)), "reported by the case function (bridge.f1_vertical_hz)"
    return (
        bridge_first_vertical_frequency(),
        "fmus.bridge.model default bridge, first vertical mode",
    )


def _reported_spans(records: list[dict]) -> tuple[float, ...] | None:
    """``bridge.spans_m`` (list of span lengths, m) as reported by the case function."""
    spans = records[0]["result"].get("bridge.spans_m")
    if isinstance(spans, list) and spans and all(isinstance(x, int | float) for x in spans):
        return tuple(float(x) for x in spans)
    return None


def analyse(
    out_dir: Path,
    records: list[dict],
    f1_hz: float | None = None,
    spans_m: Sequence[float] | None = None,
    governing: str = "static",
) -> Analysis:
    """Tables of a study from its case records, written under ``out_dir/tables``."""
    if not records:
        raise VbiError(f"{COMPONENT}: {out_dir}: no finished case to analyse")
    tables = Path(out_dir) / "tables"
    tables.mkdir(parents=True, exist_ok=True)
    try:
        table = impact.tidy_table(records, governing)
    except ValueError as exc:
        raise VbiError(str(exc)) from exc
    seeds = {r["case_id"]: CaseSpec.from_dict(r["case"]).seeds() for r in records}
    for stream in STREAM_AXES:
        table[f"seed.{stream}"] = [seeds[c][stream] for c in table["case_id"]]
    summary = impact.summarize(table)
    f1, f1_source = _resolve_f1(records, f1_hz)
    im0 = float(impact.jtg_d60_im(f1))
    spans = tuple(spans_m) if spans_m else _reported_spans(records) or FIVE_SPANS
    codes = impact.code_comparison(f1, spans)
    table5, fit, fit_note, rho_ref, path_ref = None, None, "", None, None
    try:
        table5 = impact.mu_table(summary, im0)
        rho_ref, path_ref = table5.attrs["rho"], table5.attrs["path"]
        invalid = invalid_years(table, rho_ref, path_ref)
        table5.attrs["invalid_years"] = invalid
        valid = ~table5.index.isin(list(invalid))
        fit_note = (
            f"fit to the mean over α of μ_t per year at ρ = {rho_ref:g} "
            f"({path_ref}), unweighted as in the paper"
        )
        if invalid:
            fit_note += (
                f"; years {', '.join(map(str, invalid))} left out (cases outside the case "
                "function's validity, see below)"
            )
        fit = impact.fit_mu(
            table5.index.to_numpy(float)[valid], table5["mean"].to_numpy(float)[valid]
        )
    except (ValueError, RuntimeError) as exc:
        fit_note = f"no fit: {exc}"
    table.to_csv(tables / "cases.csv", index=False)
    table.to_parquet(tables / "cases.parquet", index=False)
    summary.to_csv(tables / "summary.csv", index=False)
    summary.to_parquet(tables / "summary.parquet", index=False)
    if table5 is not None:
        table5_file(table5, summary, table, im0, fit).to_csv(tables / "table5.csv")
    import pandas as pd

    pd.DataFrame(codes).to_csv(tables / "codes.csv", index=False)
    fitted = [] if table5 is None else [
        int(y) for y in table5.index if y not in table5.attrs.get("invalid_years", {})
    ]  # fmt: skip
    write_json_atomic(
        tables / "fit.json",
        {
            "fit": fit.as_dict() if fit else None,
            "fitted_years": fitted if fit else [],
            "residuals": {str(y): float(table5.loc[y, "mean"] - fit(y)) for y in fitted}
            if fit
            else {},  # fmt: skip
            "note": fit_note,
            "f1_hz": f1,
            "f1_source": f1_source,
            "IM0": im0,
            "paper_fit": dict(zip("abc", impact.PAPER_MU_FIT, strict=True)),
        },
    )
    histories = {
        r["case_id"]: r["result"]["histories"]
        for r in records
        if isinstance(r["result"].get("histories"), dict)
    }
    notes = sorted(
        {
            str(n)
            for r in records
            for n in r["result"].get("assumptions", [])
            if isinstance(r["result"].get("assumptions"), list)
        }
    )
    return Analysis(
        table,
        summary,
        table5,
        fit,
        fit_note,
        f1,
        f1_source,
        im0,
        codes,
        spans,
        governing,
        rho_ref,
        path_ref,
        histories,
        notes,
    )
