"""Figures and the one-file HTML report of a service-year study.

This file owns what a reader of a study sees: the equivalents of the paper's figures 12–16
(mid-span displacement histories by year for each α, IM against year for each ρ and α, μ_t with
its fit) as PNGs under ``figures/``, and ``report.html``, a single file with the figures
embedded as base64 PNG, our numbers beside the paper's, every assumption, and how to reproduce
each number. Input: an ``orchestrator.studies.analysis.Analysis``; nothing here computes
physics.
"""

from __future__ import annotations

import base64
import datetime as dt
import html
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from orchestrator.studies import impact
from orchestrator.studies.analysis import Analysis, class_changes, table5_file
from orchestrator.sweep import SweepReport

if TYPE_CHECKING:  # pandas comes with the analysis' tables
    import pandas as pd

PAPER = (
    "Yin, Cai et al., Impact factors of bridges in service under stochastic traffic flow and "
    "road surface progressive deterioration"
)


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    _plt().close(fig)
    return path


def _gov(a: Analysis) -> pd.DataFrame:
    s = a.summary
    return s[(s["location"] == "governing") & (s["path"] == (a.path_ref or s["path"].iloc[0]))]


def _close(series: pd.Series, value: float) -> np.ndarray:
    return np.isclose(series.to_numpy(float), value)


# ------------------------------------------------------------------------------ figures
def fig_histories(a: Analysis, alpha: float, out: Path) -> Path | None:
    """Figures 12–14: governing mid-span deflection against time for a few years, one α."""
    t = a.table
    rows = t[(t["location"] == "governing") & _close(t["alpha"], alpha)]
    if a.rho_ref is not None:
        rows = rows[_close(rows["rho"], a.rho_ref)]
    rows = rows[rows["case_id"].isin(list(a.histories))]
    if rows.empty:
        return None
    rows = rows[rows["seed"] == rows["seed"].min()].sort_values("year")
    years = sorted(set(rows["year"]))
    pick = sorted({years[0], years[len(years) // 2], years[-1]})
    plt = _plt()
    lateral = any(any(k.endswith(".v_mid") for k in a.histories[c]) for c in rows["case_id"])
    fig, axes = plt.subplots(
        2 if lateral else 1, 1, figsize=(8, 6 if lateral else 3.6), squeeze=False, sharex=True
    )
    for _, r in rows[rows["year"].isin(pick)].iterrows():
        h = a.histories[r["case_id"]]
        time_s = np.asarray(h.get("t", []), dtype=float)
        for ax, field in zip(axes[:, 0], ("w_mid", "v_mid"), strict=False):
            key = f"span[{int(r['span'])}].{field}"
            if key not in h:
                key = next((k for k in h if k.endswith("." + field)), None)
            if key is None or len(h[key]) != len(time_s):
                continue
            ax.plot(
                time_s,
                100 * np.asarray(h[key], dtype=float),
                lw=0.8,
                label=f"year {int(r['year'])} ({key})",
            )
    axes[0, 0].set_ylabel("vertical mid-span w, cm")
    if lateral:
        axes[1, 0].set_ylabel("lateral mid-span v, cm")
    axes[-1, 0].set_xlabel("time, s")
    for ax in axes[:, 0]:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    rho = f", ρ = {a.rho_ref:g}" if a.rho_ref is not None else ""
    axes[0, 0].set_title(
        f"Mid-span displacement by service year, α = {100 * alpha:g} %{rho} "
        f"(seed {int(rows['seed'].min())})"
    )
    return _save(fig, out)


def fig15(a: Analysis, out: Path) -> Path:
    """Figure 15: governing-span IM (mean, 95 % CI over seeds) against year."""
    g = _gov(a)
    rhos = sorted(set(g["rho"]))
    plt = _plt()
    fig, axes = plt.subplots(
        1, len(rhos) + 1, figsize=(4.2 * (len(rhos) + 1), 3.6), squeeze=False, sharey=True
    )
    for ax, rho in zip(axes[0], rhos, strict=False):
        sub = g[_close(g["rho"], rho)]
        for alpha in sorted(set(sub["alpha"])):
            s = sub[_close(sub["alpha"], alpha)].sort_values("year")
            err = np.vstack([s["IM_mean"] - s["IM_ci_low"], s["IM_ci_high"] - s["IM_mean"]])
            ax.errorbar(
                s["year"],
                s["IM_mean"],
                yerr=np.nan_to_num(err),
                marker="o",
                ms=3,
                capsize=2,
                label=f"α = {100 * alpha:g} %",
            )
        if math.isclose(rho, 0.15):
            ax.plot(
                list(impact.PAPER_IM),
                list(impact.PAPER_IM.values()),
                "k*",
                ms=9,
                label="paper (ρ = 0.15)",
            )
        ax.set_title(f"ρ = {rho:g}")
        ax.set_xlabel("service year")
    ax = axes[0, -1]
    sub = g[_close(g["alpha"], 0.0)] if (g["alpha"] == 0).any() else g
    alpha = float(sub["alpha"].iloc[0])
    for rho in rhos:
        s = sub[_close(sub["rho"], rho) & _close(sub["alpha"], alpha)].sort_values("year")
        ax.plot(s["year"], s["IM_mean"], marker="o", ms=3, label=f"ρ = {rho:g}")
    ax.set_title(f"all ρ, α = {100 * alpha:g} %")
    ax.set_xlabel("service year")
    axes[0, 0].set_ylabel("impact factor IM (governing span)")
    for ax in axes[0]:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, out)


def fig16(a: Analysis, out: Path) -> Path | None:
    """Figure 16: μ_t by year for each α, and the yearly mean with our fit and the paper's."""
    if a.table5 is None:
        return None
    t5 = a.table5
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    years = t5.index.to_numpy(float)
    full = table5_file(t5, a.summary, a.table, a.im0, a.fit)
    for col in t5.columns:
        if col.startswith("alpha="):
            low, high = full[f"{col} ci_low"], full[f"{col} ci_high"]
            err = np.vstack([t5[col] - low, high - t5[col]])
            ax1.errorbar(years, t5[col], yerr=None if np.isnan(err).all() else err,
                         marker="o", ms=3, capsize=2, label=f"ours, {col} (95 % CI)")  # fmt: skip
    paper_years = np.arange(1, 21)
    for key in (0.0, 0.03, 0.05):
        ax1.plot(paper_years, impact.PAPER_TABLE5[key], ls=":", lw=1, label=f"paper, alpha={key:g}")
    ax1.set_title(f"μ_t = IM_t / IM0 (ρ = {a.rho_ref:g}, IM0 = {a.im0:.4f})")
    invalid = np.isin(years, list(t5.attrs.get("invalid_years", {})))
    ax2.plot(years[~invalid], t5["mean"][~invalid], "o", label="ours, mean over α")
    if invalid.any():
        ax2.plot(years[invalid], t5["mean"][invalid], "x", color="red",
                 label="ours, outside validity (not fitted)")  # fmt: skip
    ax2.plot(
        paper_years,
        impact.PAPER_TABLE5["mean"],
        "s",
        mfc="none",
        color="grey",
        label="paper table 5, mean",
    )
    tt = np.linspace(min(1.0, years.min()), max(20.0, years.max()), 200)
    if a.fit is not None:
        f = a.fit
        # over the fitted years only: an exponential extrapolated beyond them says nothing
        fitted = years[~invalid]
        t_fit = np.linspace(fitted.min(), fitted.max(), 200)
        ax2.plot(t_fit, f(t_fit), "-", label=f"ours: {f.a:.3g} e^({f.b:.3g} t) + {f.c:.3g}")
    pa, pb, pc = impact.PAPER_MU_FIT
    ax2.plot(
        tt,
        impact.mu_model(tt, pa, pb, pc),
        "k--",
        lw=1,
        label=f"paper eq. 28: {pa} e^({pb} t) + {pc}",
    )
    ax2.set_title("μ_t and the fit μ_t = a e^{bt} + c")
    for ax in (ax1, ax2):
        ax.set_xlabel("service year")
        ax.set_ylabel("μ_t")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return _save(fig, out)


def fig_spans(a: Analysis, out: Path) -> Path:
    """IM of every span's mid-point against year (mean over α, ρ and seeds)."""
    t = a.table[a.table["location"] != "governing"]
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for loc, sub in t.groupby("location", sort=True):
        m = sub.groupby("year")["IM"].mean()
        ax.plot(m.index, m.values, marker="o", ms=3, label=loc)
    ax.set_xlabel("service year")
    ax.set_ylabel("IM (mean over α, ρ, seeds)")
    ax.set_title("IM at the mid-point of each span")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, out)


def make_figures(a: Analysis, out_dir: Path) -> dict[str, Path]:
    """Every figure of the report under ``out_dir/figures``; {title: path}."""
    figs = Path(out_dir) / "figures"
    made: dict[str, Path] = {}
    for n, alpha in ((12, 0.0), (13, 0.03), (14, 0.05)):
        if (_close(a.table["alpha"], alpha)).any():
            p = fig_histories(a, alpha, figs / f"fig{n}_histories_alpha{100 * alpha:g}.png")
            if p:
                made[f"Figure {n} equivalent: displacement histories, α = {100 * alpha:g} %"] = p
    made["Figure 15 equivalent: IM against service year"] = fig15(a, figs / "fig15_im.png")
    p = fig16(a, figs / "fig16_mu.png")
    if p:
        made["Figure 16 equivalent: correction coefficient μ_t and its fit"] = p
    made["IM of each span"] = fig_spans(a, figs / "im_by_span.png")
    return made


# ------------------------------------------------------------------------------ HTML
def _e(x: Any) -> str:
    return html.escape(str(x))


def _num(x: Any, digits: int = 4) -> str:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return _e(x)
    return "–" if not math.isfinite(x) else f"{x:.{digits}g}"


def _table(header: list[str], rows: list[list[Any]], cls: str = "") -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{c if isinstance(c, _Raw) else _num(c)}</td>" for c in r) + "</tr>"
        for r in rows
    )
    return f'<table class="{cls}"><tr>{head}</tr>{body}</table>'


class _Raw(str):
    """Already-escaped HTML for a table cell."""


def _img(path: Path) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode()
    return f'<img alt="{_e(path.name)}" src="data:image/png;base64,{data}">'


def _paper_rows(a: Analysis) -> list[list[Any]]:
    """Our numbers beside the paper's headline numbers."""
    g = _gov(a)
    rows: list[list[Any]] = []
    med = g[_close(g["rho"], 0.15)] if (_close(g["rho"], 0.15)).any() else None
    for year, paper in impact.PAPER_IM.items():
        if med is None:
            continue
        for alpha in sorted(set(med["alpha"])):
            s = med[(med["year"] == year) & _close(med["alpha"], alpha)]
            if not s.empty:
                r = s.iloc[0]
                rows.append(
                    [
                        _Raw(f"IM, year {year}, ρ = 0.15, α = {100 * alpha:g} %"),
                        paper,
                        r["IM_mean"],
                        _Raw(
                            f"[{_num(r['IM_ci_low'])}, {_num(r['IM_ci_high'])}], n = {r['n_seeds']}"
                        ),
                        _Raw("summary.csv: location=governing"),
                    ]
                )
    for alpha, (y1, y20) in ((0.0, (5.62, 9.34)), (0.03, (5.62, 13.06))):
        if med is None:
            continue
        s = med[_close(med["alpha"], alpha)].set_index("year")["Rd_mean"]
        if len(s) >= 2:
            rows.append(
                [
                    _Raw(
                        f"max vertical mid-span w, ρ = 0.15, α = {100 * alpha:g} %: "
                        f"year {s.index.min()} → {s.index.max()}, cm"
                    ),
                    _Raw(f"{y1} → {y20} (years 1 → 20; ratio {y20 / y1:.2f})"),
                    _Raw(
                        f"{100 * s.iloc[0]:.3g} → {100 * s.iloc[-1]:.3g} "
                        f"(ratio {s.iloc[-1] / s.iloc[0]:.2f})"
                    ),
                    _Raw("mean over seeds of the governing span's Rd"),
                    _Raw("summary.csv: Rd_mean"),
                ]
            )
    if a.fit is not None:
        f, p = a.fit, impact.PAPER_MU_FIT
        for name, ours, se, paper in zip("abc", f.params, f.stderr, p, strict=True):
            rows.append(
                [
                    _Raw(f"fit parameter {name} of μ_t = a e^(bt) + c"),
                    paper,
                    ours,
                    _Raw(f"± {_num(se, 2)} (1σ)"),
                    _Raw("tables/fit.json"),
                ]
            )
    return rows


def _table5_html(a: Analysis) -> str:
    if a.table5 is None:
        return "<p>No table 5: " + _e(a.fit_note) + "</p>"
    t5 = table5_file(a.table5, a.summary, a.table, a.im0, a.fit)
    alphas = [c for c in a.table5.columns if c.startswith("alpha=")]
    header = (
        ["year"]
        + [f"ours {c} [95 % CI], road class" for c in alphas]
        + ["ours mean", "our fit", "residual"]
        + ["paper α=0", "paper α=3%", "paper α=5%", "paper mean"]
    )
    rows = []
    invalid = a.table5.attrs.get("invalid_years", {})
    for y, r in t5.iterrows():
        cells: list[Any] = [_Raw(_e(f"{y} (outside validity, not fitted)" if y in invalid
                                   else str(y)))]  # fmt: skip
        for c in alphas:
            road = r.get(f"{c} road class", math.nan)
            road_text = f", {_ROAD_CLASS.get(int(road), '?')}" if _finite(road) else ""
            ci = (f" [{_num(r[f'{c} ci_low'], 3)}, {_num(r[f'{c} ci_high'], 3)}]"
                  if _finite(r.get(f"{c} ci_low", math.nan)) else "")  # fmt: skip
            cells.append(_Raw(f"{_num(r[c], 3)}{ci}{road_text}"))
        cells += [r["mean"], r["fit"], r["residual"]]
        cells += [r[f"paper alpha={k:g}"] for k in (0.0, 0.03, 0.05)] + [r["paper mean"]]
        rows.append(cells)
    n = int(t5[[f"{c} n_seeds" for c in alphas]].min().min()) if alphas else 0
    note = (
        f"<p>μ_t = IM_t / IM0 with IM_t the mean over {n} or more seeds of the governing "
        "span's IM; the interval is the 95 % Student-t interval over the seeds divided by IM0 "
        "(none with one seed); road class as the paper's table 2 names it (A very good … E "
        "very poor) for the road of that year and α. Fit and residual: the mean column "
        "against our fit over the fitted years (tables/fit.json).</p>"
    )
    return _table(header, rows) + note + _class_html(t5) + _invalid_html(invalid)


#: the paper's table 2 names of the road classes
_ROAD_CLASS = {1: "A", 2: "B", 3: "C", 4: "D", 5: "E"}


def _finite(x: Any) -> bool:
    return isinstance(x, int | float) and math.isfinite(x)


def _class_html(t5: pd.DataFrame) -> str:
    """The years in which the road changes class, per α."""
    items = []
    for col, changes in class_changes(t5).items():
        steps = ", ".join(f"{_ROAD_CLASS.get(c, c)} from year {y}" for y, c in changes)
        capped = t5.get(f"{col} road capped")
        if capped is not None and capped.fillna(False).astype(bool).any():
            first = int(capped[capped.fillna(False).astype(bool)].index.min())
            steps += (f"; from year {first} eq. 24 exceeds the top of class E and the road is "
                      "capped there (the same road every later year)")  # fmt: skip
        items.append(f"<li>{_e(col.replace('alpha=', 'α = '))}: {_e(steps)}</li>")
    return f"<p>Road class by year:</p><ul>{''.join(items)}</ul>" if items else ""


def _invalid_html(invalid: dict[int, str]) -> str:
    """Why some years are outside the case function's validity (one line per distinct reason)."""
    if not invalid:
        return ""
    by_reason: dict[str, list[int]] = {}
    for year, why in invalid.items():
        by_reason.setdefault(why.split(":")[0], []).append(year)
    first = next(iter(invalid.values()))
    items = "".join(
        f"<li class='warn'>years {_e(', '.join(map(str, years)))}: {_e(reason)}</li>"
        for reason, years in by_reason.items()
    )
    return (
        f"<p>Years left out of the fit, their μ_t shown for completeness only:</p><ul>{items}"
        f"</ul><p>First case's reason in full: {_e(first)}.</p>"
    )


def _codes_html(a: Analysis) -> str:
    rows = [[_Raw(_e(r["code"])), _Raw(_e(r["basis"])), r["value"]] for r in a.codes]
    g = _gov(a)
    if not g.empty:
        rows.append(
            [
                _Raw("<b>this study</b>, simulated"),
                _Raw("governing span, max over the grid's year means"),
                float(g["IM_mean"].max()),
            ]
        )
    for years in (1, 10, 20):
        rows.append(
            [
                _Raw("eq. 29 with the paper's μ_t (eq. 28)"),
                _Raw(f"year {years}"),
                float(impact.proposed_im(years, a.f1_hz)),
            ]
        )
        if a.fit is not None:
            lo, hi = _fitted_range(a)
            outside = not (lo <= years <= hi)
            basis = f"year {years}" + (
                f" — EXTRAPOLATED: outside the fitted years {lo}–{hi}" if outside else ""
            )
            rows.append(
                [
                    _Raw("eq. 29 with our μ_t fit"),
                    _Raw(f"<span class='warn'>{_e(basis)}</span>" if outside else _e(basis)),
                    float(impact.proposed_im(years, a.f1_hz, a.fit.params)),
                ]
            )
    return _table(["code / formula", "basis", "IM"], rows)


def _fitted_range(a: Analysis) -> tuple[int, int]:
    """First and last year the μ_t fit was made over."""
    invalid = a.table5.attrs.get("invalid_years", {}) if a.table5 is not None else {}
    years = [int(y) for y in a.table5.index if y not in invalid] if a.table5 is not None else []
    return (min(years), max(years)) if years else (0, -1)


_GOV_WORD = {"static": "Rs", "dynamic": "Rd"}


def _assumptions(a: Analysis, info: dict) -> list[str]:
    notes = [
        "IM = (Rd − Rs)/Rs (eq. 25) with Rd = max |span[j].w_mid| over the whole recorded run and "
        "Rs = max |span[j].w_mid_static| over the same run, the static deflection under the same "
        "instantaneous loads as computed by the bridge FMU; the two maxima may occur at "
        "different times, as in the paper's definition.",
        f"Governing span of a case: the one with the largest {_GOV_WORD[a.governing]} "
        "(the span whose static effect the code's IM multiplies); chosen per case, so it may "
        "differ between seeds.",
        f"First vertical frequency f1 = {a.f1_hz:.4g} Hz ({a.f1_source}); IM0 = "
        f"{a.im0:.4f} by JTG D60 (eq. 26), whose pieces do not join exactly (0.05 below "
        "1.5 Hz but 0.056 at 1.5 Hz; 0.451 at 14 Hz but 0.45 above).",
        "μ_t = IM_t/IM0 (eq. 27) with IM_t the mean over seeds of the governing-span IM; table 5 "
        f"is at ρ = {a.rho_ref} ({a.path_ref}) and its 'mean' column is the mean over the α "
        "present, as in the paper.",
        f"Fit: {a.fit_note}; scipy.optimize.curve_fit from a start found by scanning b (for "
        "fixed b the model is linear in a and c); standard errors from the covariance scaled by "
        "the residual variance.",
        "Confidence intervals: Student-t, 95 %, over the Monte-Carlo replicates of each cell; "
        "with one replicate there is no interval.",
        "Common random numbers (unless the option common_random_numbers=false): replicate s "
        "uses the same road phases in every year and α and the same traffic in every year and "
        "α at one ρ, so the trends over years are not blurred by resampling; replicates are "
        "independent of each other. Seeds: 31-bit, SHA-256 of (study seed, stream, key).",
        "AASHTO LRFD's IM applies to the design truck only (not the lane load); AASHTO "
        "Standard's L is taken as the span's own length (positive moment at mid-span); JRA is "
        "the RC formula 7/(20+L). These code values are for design live-load effects, not for "
        "a mid-span deflection under one traffic realisation: compare orders of magnitude.",
        "The paper's table 2 ends at year 15 while its study runs to year 20: years beyond "
        "follow the road model of the case function (eq. 24 continued).",
        "The paper's own numbers are not all from one state (IM 0.123 at year 10 with "
        "μ_10 ≈ 0.975 implies IM0 ≈ 0.126, but then year 1 needs μ_1 ≈ 0.027, not 0.078); we "
        "show them side by side and do not tune anything to them.",
    ]
    return notes + [f"Case function: {n}" for n in a.case_notes]


def _reproduce(info: dict, sweep: SweepReport, a: Analysis) -> str:
    grid = info["grid"]
    years = ",".join(str(y) for y in grid["years"])
    alphas = ",".join(f"{x:g}" for x in grid["alphas"])
    rhos = ",".join(f"{x:g}" for x in grid["rhos"])
    seeds = ",".join(str(s) for s in grid["seeds"])
    opts = " ".join(f"--option {k}={_e(v)}" for k, v in grid["options"].items())
    cmd = (
        f"vbi study --name {_e(info['name'])} --years {years} --alphas {alphas} "
        f"--rhos {rhos} --seed-indices {seeds} --study-seed {grid['study_seed']} "
        f"--path {grid['path']} --case-function {_e(info['case_function'])} "
        f"--governing {a.governing} {opts}"
    ).strip()
    pkgs = ", ".join(f"{k} {v}" for k, v in info.get("packages", {}).items())
    return (
        "<p>Run (or resume) this study exactly; finished cases are reused, so only missing ones "
        f"are computed:</p><pre>{cmd}</pre>"
        "<p>One case alone (its file's <code>result</code> comes out identical, serially or on "
        "Dask): <code>vbi study --out /tmp/one --years Y --alphas A --rhos R --seed-indices S "
        f"--study-seed {grid['study_seed']} --path {grid['path']} --case-function "
        f"{_e(info['case_function'])} {opts} --serial</code>. The seeds of each case's random "
        "streams are in <code>tables/cases.csv</code> (columns seed.traffic, seed.road, "
        "seed.tyre, seed.case) and follow from (study seed, case) as docs/study.md says.</p>"
        f"<p>Original command: <code>{_e(' '.join(map(str, info.get('command', []))))}</code><br>"
        f"Packages: {_e(pkgs)}</p>"
        "<p>Where each number comes from: <code>tables/cases.csv|parquet</code> (one row per "
        "case and location, with Rd, Rs, IM), <code>tables/summary.csv</code> (means and CIs "
        "over seeds per path, ρ, α, year, location), <code>tables/table5.csv</code> (μ_t, ours "
        "and the paper's), <code>tables/fit.json</code>, <code>tables/codes.csv</code>; each "
        "case's inputs, seeds and results in <code>cases/&lt;case_id&gt;.json</code> "
        "(SHA-256 checksum inside).</p>"
    )


def _case_list(a: Analysis, sweep: SweepReport) -> str:
    t = a.table[a.table["location"] == "governing"]
    seed_cols = [c for c in t.columns if c.startswith("seed.")]
    rows = [
        [_Raw(_e(r["case_id"])), r["year"], r["alpha"], r["rho"], _Raw(str(r["seed"])),
         _Raw(_e(r["path"])), _Raw(str(r["span"])), r["Rd"], r["Rs"], r["IM"]]
        + [_Raw(str(r[c])) for c in seed_cols] + [r["wall_time_s"]]
        for r in t.to_dict("records")
    ]  # fmt: skip
    header = ["case", "year", "α", "ρ", "seed", "path", "gov. span", "Rd m", "Rs m", "IM"]
    return _table(header + seed_cols + ["wall s"], rows, "small")


CSS = """
body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:0.6em 0}td,th{border:1px solid #ccc;padding:3px 7px;
font-size:0.9em;text-align:right}th{background:#f0f0f0}td:first-child{text-align:left}
table.small td{font-size:0.78em}img{max-width:100%}pre{background:#f6f6f6;padding:0.6em;
white-space:pre-wrap}.warn{color:#a00}
"""


def write_report(out_dir: Path, a: Analysis, sweep: SweepReport, info: dict) -> Path:
    """Figures and ``out_dir/report.html``; returns the report's path."""
    out_dir = Path(out_dir)
    figures = make_figures(a, out_dir)
    grid = info["grid"]
    status = (
        f"{len(sweep.planned)} cases planned: {len(sweep.computed)} computed in this run, "
        f"{len(sweep.reused)} reused from earlier runs (same inputs, same code), "
        f"{len(sweep.stale)} stored by other code and recomputed, {len(sweep.failed)} failed, "
        f"{len(sweep.corrupt)} damaged files found and recomputed ({sweep.mode}, "
        f"{sweep.wall_time_s:.1f} s; code version {sweep.version[:12] or 'not tracked'})"
    )
    problems = "".join(
        f"<li class='warn'>damaged: {_e(c)}: {_e(r)}</li>" for c, r in sweep.corrupt.items()
    )
    problems += "".join(
        f"<li class='warn'>failed: {_e(c)}: {_e(m)}</li>" for c, m in sweep.failed.items()
    )
    parts = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>Study {_e(info['name'])}"
        f"</title><style>{CSS}</style></head><body>",
        f"<h1>Impact factors by service year: study “{_e(info['name'])}”</h1>",
        f"<p>Method: {_e(PAPER)} (eqs. 25–29, table 5, figures 12–16). Written "
        f"{dt.datetime.now():%Y-%m-%d %H:%M}.</p>",
        "<h2>What was run</h2><ul>",
        f"<li>years {_e(grid['years'])}; α {_e(grid['alphas'])}; ρ {_e(grid['rhos'])}; "
        f"replicates {_e(grid['seeds'])}; path {_e(grid['path'])}; options "
        f"{_e(grid['options'])}; study seed {grid['study_seed']}</li>",
        f"<li>case function <code>{_e(info['case_function'])}</code></li>",
        f"<li>{_e(status)}</li>{problems}",
        f"<li>bridge f1 = {a.f1_hz:.4g} Hz ({_e(a.f1_source)}), IM0 = {a.im0:.4f} (JTG D60)</li>",
        "</ul>",
        "<h2>Our numbers beside the paper's</h2>",
        "<p>Our bridge, road and traffic parameters are not all the paper's (it does not give "
        "them all): compare trends and ratios, not absolute values.</p>",
        _table(["quantity", "paper", "ours", "spread", "source"], _paper_rows(a)),
        "<h2>Table 5 equivalent: μ_t = IM_t / IM0</h2>",
        _table5_html(a),
        "<h2>Code values for this bridge</h2>",
        _codes_html(a),
        "<h2>Figures</h2>",
    ]
    for title, path in figures.items():
        parts.append(f"<h3>{_e(title)}</h3>{_img(path)}")
    parts += [
        "<h2>Assumptions</h2><ol>",
        *(f"<li>{_e(n)}</li>" for n in _assumptions(a, info)),
        "</ol><h2>How to reproduce every number</h2>",
        _reproduce(info, sweep, a),
        "<details><summary>All cases (governing span)</summary>",
        _case_list(a, sweep),
        "</details></body></html>",
    ]
    path = out_dir / "report.html"
    tmp = path.with_suffix(".html.tmp")
    tmp.write_text("\n".join(parts), encoding="utf-8")
    tmp.replace(path)
    return path
