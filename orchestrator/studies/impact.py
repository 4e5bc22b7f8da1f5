"""Impact factors: IM from responses (eq. 25), code formulas (eq. 26), the correction μ_t.

This file owns the arithmetic of the paper's eqs. 25–29 and the tables built from study cases:

- ``impact_factor``: IM = (Rd − Rs)/Rs, Rd the maximum |dynamic| response, Rs the maximum
  |static| response under the same instantaneous loads (the bridge FMU's ``w_mid_static``);
- ``response_summary`` / ``span_impacts``: from mid-span histories to per-span Rd, Rs, IM, and
  the governing span (the one with the largest Rs: the span whose static effect the code's IM
  multiplies in design; ``governing="dynamic"`` takes the largest Rd instead);
- ``jtg_d60_im`` (the Chinese code, eq. 26), ``aashto_lrfd_im``, ``aashto_standard_im``,
  ``jra_im``: the code values of the comparison table (shared/reference/benchmarks.md);
- ``fit_mu``: μ_t = a e^{bt} + c by scipy's ``curve_fit`` with parameter standard errors;
  ``proposed_im``: eq. 29, IM = μ_t · IM0(f);
- ``tidy_table``, ``summarize``, ``mu_table``: pandas tables of all cases, means with confidence
  intervals over seeds, and the equivalent of the paper's table 5.

Responses are deflections in m (any sign: w < 0 downward, only |w| is used); frequencies in Hz;
span lengths in m; impact factors and μ_t are dimensionless fractions (0.33, not 33 %).
Physics-free: no FMI, no bridge model (the first vertical frequency is passed in as a number).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

COMPONENT = "impact"
FT_PER_M = 1 / 0.3048
#: eq. 28 of the paper: μ_t = 0.107 e^{0.197 t} + 0.1356
PAPER_MU_FIT = (0.107, 0.197, 0.1356)
#: the paper's IM at median traffic (ρ = 0.15): year 1 and year 10 (text of section 5)
PAPER_IM = {1: 0.00345, 10: 0.123}
#: the paper's table 5: μ_t by year 1–20 for α = 0, 3 %, 5 % (median traffic) and their mean
PAPER_TABLE5 = {
    0.0: (0.029, 0.2, 0.1, 0.417, 0.133, 0.342, 0.183, 0.808, 0.567, 0.758,
          0.917, 1.083, 1.833, 1.333, 1.833, 1.417, 2.333, 4.25, 4.583, 5.333),
    0.03: (0.0725, 0.342, 0.283, 0.4, 0.325, 0.275, 0.592, 0.558, 0.917, 0.917,
           1.417, 2.167, 1.417, 1.333, 1.917, 1.5, 3.667, 5.25, 4.083, 5.417),
    0.05: (0.133, 0.233, 0.633, 0.375, 0.142, 0.55, 1.083, 0.717, 1.5, 1.25,
           1.167, 1.75, 2.75, 2.167, 2.583, 2.417, 3, 3.917, 5.33, 6.33),
    "mean": (0.078, 0.258, 0.339, 0.397, 0.1999, 0.389, 0.619, 0.694, 0.995, 0.975,
             1.167, 1.667, 2, 1.611, 2.111, 1.778, 3, 4.472, 4.666, 5.694),
}  # fmt: skip
#: result keys of a case function: per span j (1-based) the run's max |w_mid| and |w_mid_static|
DYN_KEY = "span[{j}].w_mid.max_abs"
STATIC_KEY = "span[{j}].w_mid_static.max_abs"
_DYN_RE = re.compile(r"^span\[(\d+)\]\.w_mid\.max_abs$")
GOVERNING = ("static", "dynamic")


def _finite(x: float, name: str) -> float:
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"{COMPONENT}: {name} = {x!r} is not a finite number")
    return x


# ------------------------------------------------------------------------------ eq. 25
def impact_factor(rd: float, rs: float) -> float:
    """IM = (Rd − Rs)/Rs (eq. 25).

    Parameters
    ----------
    rd : float
        Maximum dynamic response, here max |w_mid| over the run, m (≥ 0).
    rs : float
        Maximum static response under the same instantaneous loads, m (> 0).

    Returns
    -------
    float
        The impact factor, dimensionless (0.1 means the dynamic peak is 10 % above the static).
    """
    rd, rs = _finite(rd, "Rd"), _finite(rs, "Rs")
    if rd < 0:
        raise ValueError(f"{COMPONENT}: Rd = {rd!r} m must be a maximum absolute value (>= 0)")
    if rs <= 0:
        raise ValueError(f"{COMPONENT}: Rs = {rs!r} m must be > 0 (no static response)")
    return (rd - rs) / rs


def peak_abs(history: Sequence[float] | np.ndarray, name: str = "history") -> float:
    """max |h(t)| of a response history; ValueError if empty or not finite."""
    h = np.asarray(history, dtype=float)
    if h.size == 0:
        raise ValueError(f"{COMPONENT}: {name} is empty")
    if not np.all(np.isfinite(h)):
        raise ValueError(f"{COMPONENT}: {name} has non-finite values")
    return float(np.max(np.abs(h)))


def response_summary(
    w_mid: np.ndarray, w_mid_static: np.ndarray, times: np.ndarray | None = None
) -> dict[str, float]:
    """Case-function result keys from mid-span histories of every span.

    Parameters
    ----------
    w_mid, w_mid_static : array (n_spans, n_t)
        Dynamic and static vertical mid-span deflection of spans 1..n_spans, m.
    times : array (n_t,), optional
        Sample times, s; adds ``span[j].w_mid.t_max`` (time of the dynamic peak).

    Returns
    -------
    dict
        ``span[j].w_mid.max_abs`` and ``span[j].w_mid_static.max_abs`` (m) for each span.
    """
    w, ws = np.atleast_2d(w_mid), np.atleast_2d(w_mid_static)
    if w.shape != ws.shape:
        raise ValueError(
            f"{COMPONENT}: w_mid {w.shape} and w_mid_static {ws.shape} differ in shape"
        )
    out: dict[str, float] = {}
    for j in range(w.shape[0]):
        out[DYN_KEY.format(j=j + 1)] = peak_abs(w[j], f"span[{j + 1}].w_mid")
        out[STATIC_KEY.format(j=j + 1)] = peak_abs(ws[j], f"span[{j + 1}].w_mid_static")
        if times is not None:
            out[f"span[{j + 1}].w_mid.t_max"] = float(np.asarray(times)[np.argmax(np.abs(w[j]))])
    return out


@dataclass(frozen=True)
class SpanImpact:
    """Rd, Rs (m) and IM of one span's mid-span deflection."""

    span: int
    rd: float
    rs: float
    im: float


def span_impacts(
    result: Mapping[str, Any], governing: str = "static"
) -> tuple[list[SpanImpact], int]:
    """Per-span IM from a case result, and the governing span (1-based).

    Parameters
    ----------
    result : mapping
        A case function's result with ``span[j].w_mid.max_abs`` and
        ``span[j].w_mid_static.max_abs`` for j = 1..n.
    governing : {"static", "dynamic"}
        The governing span has the largest Rs (default) or the largest Rd.
    """
    if governing not in GOVERNING:
        raise ValueError(f"{COMPONENT}: governing = {governing!r} is not one of {GOVERNING}")
    spans = sorted(int(m.group(1)) for k in result if (m := _DYN_RE.match(k)))
    if not spans:
        raise ValueError(
            f"{COMPONENT}: result has no '{DYN_KEY.format(j='j')}' keys (the case-function "
            "contract of docs/study.md)"
        )
    rows = []
    for j in spans:
        key = STATIC_KEY.format(j=j)
        if key not in result:
            raise ValueError(f"{COMPONENT}: result has {DYN_KEY.format(j=j)} but no {key}")
        rd, rs = float(result[DYN_KEY.format(j=j)]), float(result[key])
        rows.append(SpanImpact(j, rd, rs, impact_factor(rd, rs)))
    pick = (lambda s: s.rs) if governing == "static" else (lambda s: s.rd)
    return rows, max(rows, key=pick).span


def mean_ci(values: Iterable[float], level: float = 0.95) -> dict[str, float]:
    """Mean, sample std and Student-t confidence interval of the mean.

    With one value the interval is undefined (NaN): a single seed gives no spread.
    """
    from scipy import stats

    x = np.asarray(list(values), dtype=float)
    x = x[np.isfinite(x)]
    n = x.size
    if n == 0:
        return {"n": 0, "mean": math.nan, "std": math.nan, "ci_low": math.nan, "ci_high": math.nan}
    mean = float(x.mean())
    if n == 1:
        return {"n": 1, "mean": mean, "std": math.nan, "ci_low": math.nan, "ci_high": math.nan}
    std = float(x.std(ddof=1))
    half = float(stats.t.ppf(0.5 + level / 2, n - 1) * std / math.sqrt(n))
    return {"n": n, "mean": mean, "std": std, "ci_low": mean - half, "ci_high": mean + half}


# ------------------------------------------------------------------------------ code values
def jtg_d60_im(f_hz: float | np.ndarray) -> float | np.ndarray:
    """IM0 of the Chinese code JTG D60 (2004, 2015), eq. 26 of the paper.

    0.05 for f < 1.5 Hz; 0.1767 ln f − 0.0157 for 1.5 ≤ f ≤ 14 Hz; 0.45 for f > 14 Hz.
    The formula is not continuous at its ends: 0.056 at 1.5 Hz and 0.451 at 14 Hz.

    Parameters
    ----------
    f_hz : float or array
        The bridge's fundamental (first vertical bending) frequency, Hz, > 0.
    """
    f = np.asarray(f_hz, dtype=float)
    if np.any(~np.isfinite(f)) or np.any(f <= 0):
        raise ValueError(f"{COMPONENT}: frequency f = {f_hz!r} Hz must be finite and > 0")
    mid = 0.1767 * np.log(np.clip(f, 1.5, 14.0)) - 0.0157
    im = np.where(f < 1.5, 0.05, np.where(f > 14.0, 0.45, mid))
    return float(im) if im.ndim == 0 else im


AASHTO_LRFD = {"strength": 0.33, "deck_joints": 0.75, "fatigue": 0.15}


def aashto_lrfd_im(limit_state: str = "strength") -> float:
    """AASHTO LRFD dynamic load allowance IM (table 3.6.2.1-1), on the design truck/tandem."""
    if limit_state not in AASHTO_LRFD:
        raise ValueError(
            f"{COMPONENT}: AASHTO LRFD limit_state {limit_state!r} is not one of "
            f"{tuple(AASHTO_LRFD)}"
        )
    return AASHTO_LRFD[limit_state]


def aashto_standard_im(span_m: float) -> float:
    """AASHTO Standard Specifications impact I = 50/(L + 125) ≤ 0.30, L the loaded length in ft.

    Parameters
    ----------
    span_m : float
        Loaded length, m (for positive moment at mid-span: the span's own length).
    """
    span = _finite(span_m, "span length")
    if span <= 0:
        raise ValueError(f"{COMPONENT}: span length = {span!r} m must be > 0")
    return min(50.0 / (span * FT_PER_M + 125.0), 0.30)


def jra_im(span_m: float) -> float:
    """Japanese JRA impact coefficient for reinforced-concrete bridges, i = 7/(20 + L), L in m."""
    span = _finite(span_m, "span length")
    if span <= 0:
        raise ValueError(f"{COMPONENT}: span length = {span!r} m must be > 0")
    return 7.0 / (20.0 + span)


def code_comparison(f1_hz: float, spans_m: Sequence[float]) -> list[dict[str, Any]]:
    """Rows (code, basis, value) of every code value for a bridge of frequency f1 and spans."""
    rows: list[dict[str, Any]] = [
        {
            "code": "JTG D60 (China), eq. 26",
            "basis": f"f1 = {f1_hz:.4g} Hz",
            "value": jtg_d60_im(f1_hz),
        },
    ]
    for state, value in AASHTO_LRFD.items():
        rows.append(
            {"code": f"AASHTO LRFD ({state.replace('_', ' ')})", "basis": "fixed", "value": value}
        )
    for j, span in enumerate(spans_m, start=1):
        rows.append(
            {
                "code": "AASHTO Standard",
                "basis": f"span {j}, L = {span:g} m",
                "value": aashto_standard_im(span),
            }
        )
    for j, span in enumerate(spans_m, start=1):
        rows.append(
            {"code": "JRA (Japan, RC)", "basis": f"span {j}, L = {span:g} m", "value": jra_im(span)}
        )
    return rows


# ------------------------------------------------------------------------------ eq. 27–29
def correction_coefficient(im_t: float | np.ndarray, im0: float) -> float | np.ndarray:
    """μ_t = IM_t / IM0 (eq. 27)."""
    im0 = _finite(im0, "IM0")
    if im0 <= 0:
        raise ValueError(f"{COMPONENT}: IM0 = {im0!r} must be > 0")
    return np.asarray(im_t, dtype=float) / im0 if np.ndim(im_t) else float(im_t) / im0


def mu_model(t: float | np.ndarray, a: float, b: float, c: float) -> float | np.ndarray:
    """μ_t = a e^{b t} + c, t in years (the form of eq. 28)."""
    return a * np.exp(b * np.asarray(t, dtype=float)) + c


@dataclass(frozen=True)
class MuFit:
    """Least-squares fit of μ_t = a e^{bt} + c.

    ``stderr`` are the one-sigma standard errors from the covariance ``cov`` (scaled by the
    residual variance unless ``absolute_sigma``); ``rmse`` is the root-mean-square residual.
    """

    a: float
    b: float
    c: float
    cov: tuple[tuple[float, ...], ...]
    stderr: tuple[float, float, float]
    rmse: float
    r2: float
    n: int
    absolute_sigma: bool

    @property
    def params(self) -> tuple[float, float, float]:
        """(a, b, c)."""
        return (self.a, self.b, self.c)

    def __call__(self, t: float | np.ndarray) -> float | np.ndarray:
        return mu_model(t, self.a, self.b, self.c)

    def as_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {
            "model": "mu_t = a*exp(b*t) + c",
            "a": self.a,
            "b": self.b,
            "c": self.c,
            "stderr": {"a": self.stderr[0], "b": self.stderr[1], "c": self.stderr[2]},
            "cov": [list(r) for r in self.cov],
            "rmse": self.rmse,
            "r2": self.r2,
            "n": self.n,
            "absolute_sigma": self.absolute_sigma,
        }


def _start(t: np.ndarray, mu: np.ndarray, w: np.ndarray) -> tuple[float, float, float]:
    """A start for curve_fit: for fixed b the model is linear in (a, c), so scan b."""
    best = None
    span = max(float(np.ptp(t)), 1e-12)
    for b in np.linspace(-5.0, 5.0, 401) / span:
        design = np.column_stack([np.exp(b * t), np.ones_like(t)]) * w[:, None]
        coef, *_ = np.linalg.lstsq(design, mu * w, rcond=None)
        sse = float(np.sum((design @ coef - mu * w) ** 2))
        if best is None or sse < best[0]:
            best = (sse, float(coef[0]), float(b), float(coef[1]))
    return best[1], best[2], best[3]


def fit_mu(
    t: Sequence[float] | np.ndarray,
    mu: Sequence[float] | np.ndarray,
    sigma: Sequence[float] | np.ndarray | None = None,
    absolute_sigma: bool = False,
) -> MuFit:
    """Fit μ_t = a e^{bt} + c to (t, μ) with ``scipy.optimize.curve_fit``.

    Parameters
    ----------
    t : array
        Service years.
    mu : array
        Correction coefficients μ_t (e.g. the mean over α and seeds of each year).
    sigma : array, optional
        One-sigma uncertainty of each μ (weights 1/σ²); None: unweighted, as in the paper.
    absolute_sigma : bool
        Take ``sigma`` as absolute (do not rescale the covariance by the residuals).

    Returns
    -------
    MuFit
    """
    from scipy.optimize import curve_fit

    t = np.asarray(t, dtype=float)
    mu = np.asarray(mu, dtype=float)
    if t.shape != mu.shape or t.ndim != 1:
        raise ValueError(
            f"{COMPONENT}: fit needs t and mu of one shape (got {t.shape}, {mu.shape})"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(mu))):
        raise ValueError(f"{COMPONENT}: fit data t, mu must be finite")
    if np.unique(t).size < 4:
        raise ValueError(
            f"{COMPONENT}: fitting a e^(bt) + c needs at least 4 distinct years, got "
            f"{np.unique(t).size}"
        )
    sig = None if sigma is None else np.asarray(sigma, dtype=float)
    if sig is not None and (sig.shape != t.shape or np.any(~(sig > 0))):
        raise ValueError(f"{COMPONENT}: sigma must be > 0 for every point (got {sigma!r})")
    weights = np.ones_like(t) if sig is None else 1 / sig
    p0 = _start(t, mu, weights)
    params, cov = curve_fit(
        mu_model, t, mu, p0=p0, sigma=sig, absolute_sigma=absolute_sigma, maxfev=20000
    )
    resid = mu - mu_model(t, *params)
    ss_tot = float(np.sum((mu - mu.mean()) ** 2))
    r2 = 1 - float(np.sum(resid**2)) / ss_tot if ss_tot > 0 else math.nan
    stderr = tuple(float(s) for s in np.sqrt(np.clip(np.diag(cov), 0, None)))
    return MuFit(
        *(float(p) for p in params),
        cov=tuple(tuple(float(v) for v in row) for row in cov),
        stderr=stderr,
        rmse=float(np.sqrt(np.mean(resid**2))),
        r2=r2,
        n=int(t.size),
        absolute_sigma=absolute_sigma,
    )


def proposed_im(
    t: float | np.ndarray, f_hz: float, params: Sequence[float] = PAPER_MU_FIT
) -> float | np.ndarray:
    """Eq. 29: IM = μ_t · IM0(f), μ_t = a e^{bt} + c (default: the paper's eq. 28)."""
    a, b, c = params
    return mu_model(t, a, b, c) * jtg_d60_im(f_hz)


# ------------------------------------------------------------------------------ tables
CASE_COLUMNS = ("case_id", "path", "rho", "alpha", "year", "seed")


def tidy_table(records: Iterable[Mapping[str, Any]], governing: str = "static") -> Any:
    """One row per case and response location, from sweep records.

    Rows have ``location`` = ``span[j]`` for every span and ``governing`` for the governing
    span of that case (``span`` then holds its number), with Rd, Rs (m), IM, every other
    scalar number of the case result as further columns (NaN where a case lacks it), and
    ``invalid_reason`` ("" for a case inside the case function's validity).
    """
    import pandas as pd

    rows = []
    for rec in records:
        case, result = rec["case"], rec["result"]
        spans, gov = span_impacts(result, governing)
        base = {k: case.get(k) for k in CASE_COLUMNS if k != "case_id"}
        base["case_id"] = rec["case_id"]
        extras = {
            k: v
            for k, v in result.items()
            if isinstance(v, int | float) and not isinstance(v, bool) and not k.startswith("span[")
        }
        extras["wall_time_s"] = rec.get("meta", {}).get("wall_time_s", math.nan)
        extras["invalid_reason"] = str(result.get("invalid_reason", ""))
        for s in spans:
            rows.append(
                {
                    **base,
                    "location": f"span[{s.span}]",
                    "span": s.span,
                    "Rd": s.rd,
                    "Rs": s.rs,
                    "IM": s.im,
                    **extras,
                }
            )
        g = next(s for s in spans if s.span == gov)
        rows.append(
            {
                **base,
                "location": "governing",
                "span": gov,
                "Rd": g.rd,
                "Rs": g.rs,
                "IM": g.im,
                **extras,
            }
        )
    columns = list(CASE_COLUMNS) + ["location", "span", "Rd", "Rs", "IM"]
    table = pd.DataFrame(rows)
    if table.empty:
        return pd.DataFrame(columns=columns)
    return table[columns + [c for c in table.columns if c not in columns]]


def summarize(table: Any, level: float = 0.95) -> Any:
    """Mean and confidence interval over seeds of IM, Rd, Rs for each path, ρ, α, year, location."""
    import pandas as pd

    keys = ["path", "rho", "alpha", "year", "location"]
    rows = []
    for group, sub in table.groupby(keys, sort=True):
        row = dict(zip(keys, group, strict=True))
        im = mean_ci(sub["IM"], level)
        row.update(
            n_seeds=im["n"],
            IM_mean=im["mean"],
            IM_std=im["std"],
            IM_ci_low=im["ci_low"],
            IM_ci_high=im["ci_high"],
            Rd_mean=float(sub["Rd"].mean()),
            Rs_mean=float(sub["Rs"].mean()),
        )
        rows.append(row)
    return pd.DataFrame(rows)


def mu_table(summary: Any, im0: float, rho: float | None = None, path: str | None = None) -> Any:
    """The equivalent of the paper's table 5: μ_t by year (rows) and α (columns), and the mean.

    Uses the governing-span IM means of ``summary`` at occupancy ``rho`` (default: 0.15 if
    present, else the first) and ``path`` (default: the first present).
    """
    gov = summary[summary["location"] == "governing"]
    if gov.empty:
        raise ValueError(f"{COMPONENT}: no governing-span rows to build table 5 from")
    rho = _pick(gov["rho"], rho, 0.15, "rho")
    path = _pick(gov["path"], path, "fleet", "path")
    sub = gov[np.isclose(gov["rho"], rho) & (gov["path"] == path)]
    table = sub.pivot_table(index="year", columns="alpha", values="IM_mean") / im0
    table.columns = [f"alpha={a:g}" for a in table.columns]
    table["mean"] = table.mean(axis=1)
    table.attrs.update(rho=rho, path=path, im0=im0)
    return table


def _pick(values: Any, wanted: Any, preferred: Any, name: str) -> Any:
    present = list(dict.fromkeys(values))
    if wanted is not None:
        if not any(_same(wanted, v) for v in present):
            raise ValueError(f"{COMPONENT}: {name} = {wanted!r} is not among the cases {present}")
        return wanted
    return next((v for v in present if _same(preferred, v)), present[0])


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)
