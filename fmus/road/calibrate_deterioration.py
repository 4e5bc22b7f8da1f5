"""Calibrate the deterioration constants so that eq. 24 gives the class sequence of table 2.

The calibration itself; scripts/calibrate_deterioration.py runs it, prints the fits and
writes them as the parameter sets ssp/params/road_deterioration*.ssv:

    python scripts/calibrate_deterioration.py            # prints, writes the SSV files
    python scripts/calibrate_deterioration.py --dry-run  # prints only

What is calibrated, and why this way (details and results in docs/road.md):

- Target (data, the paper's table 2, alpha = 0): years 1-8 class A (very good), 9-10 B,
  11-12 C, 13 D, 14-15 E, in the paper's convention (n0 = 1/(2 pi); limits 2, 8, 32, 128, 512,
  2048 x 1e-6 m^3). Through eq. 24's IRI -> phi map each class is an interval of IRI, so the
  target is a set of 15 interval constraints on IRI(t), t = 1..15 (end of service year t).
- With alpha = 0 the traffic term is 263 (1 + SNC)^-5 ESAL0 t, so SNC and ESAL0 enter only
  through their product c = 263 (1 + SNC)^-5 ESAL0 (IRI rise per year, m/km): they cannot be
  told apart from table 2. We fix ESAL0 (assumed first-year traffic) and IRI0 (assumed
  as-built roughness), and calibrate eta and SNC.
- Criterion: the largest margin. For each eta the margin m (m/km) by which every IRI(t) lies
  inside its class interval is linear in c, so the best c is a small linear programme; the
  best eta is found on a fine grid then refined. Bounds: eta in [0.01, 0.7] (the paper's
  range), SNC in [2, 8] (inside the 1.5-8.7 range of the HDM-III data, Paterson 1987).
  Nothing forces a class: the sequence comes out of eq. 24, or the script says it cannot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog, minimize_scalar

from fmus.road.deterioration import FORMS, Deterioration, iri_from_phi
from fmus.road.psd import CLASS_LETTERS, PAPER_CLASSES

#: The paper's table 2 (alpha = 0): service year -> class 1..5 (A..E). Calibration data.
TABLE2 = {t: 1 for t in range(1, 9)} | {9: 2, 10: 2, 11: 3, 12: 3, 13: 4, 14: 5, 15: 5}

#: Assumed, not calibrated (see the module docstring and docs/road.md).
IRI0 = 1.0  # m/km, as-built roughness of a new asphalt surface
ESAL0 = 1.0  # million 80 kN ESAL in the first year
#: Calibration bounds.
ETA_RANGE = (0.01, 0.7)  # 1/year
SNC_RANGE = (2.0, 8.0)


def class_iri_intervals() -> tuple[np.ndarray, np.ndarray]:
    """IRI bounds (m/km) of classes A..E: lower (A has none) and upper, via eq. 24's map."""
    limits = np.asarray(PAPER_CLASSES.limits)
    lower = np.concatenate([[-np.inf], iri_from_phi(limits[1:-1])])
    upper = iri_from_phi(limits[1:])
    return lower, upper


@dataclass(frozen=True)
class Fit:
    """Result of one calibration."""

    form: str
    eta: float
    snc: float
    margin: float  # m/km: smallest distance of IRI(t) inside its class interval

    def model(self, iri0: float = IRI0, esal0: float = ESAL0) -> Deterioration:
        return Deterioration(iri0=iri0, eta=self.eta, snc=self.snc, esal0=esal0, form=self.form)


def _terms(form: str, eta: float, t: np.ndarray, iri0: float) -> tuple[np.ndarray, np.ndarray]:
    """IRI(t) = p + c q for alpha = 0: the parts independent of and linear in c."""
    growth = 1.04 * np.exp(eta * t)
    if form == "paper":
        return growth * iri0, t
    return growth * iri0, growth * t


def best_c(
    form: str, eta: float, iri0: float, c_bounds: tuple[float, float]
) -> tuple[float, float]:
    """For fixed eta: the c (m/km/year) with the largest margin m, by linear programming."""
    years = np.array(sorted(TABLE2))
    target = np.array([TABLE2[t] for t in years]) - 1
    lower, upper = class_iri_intervals()
    p, q = _terms(form, eta, years.astype(float), iri0)
    rows, rhs = [], []
    for k in range(years.size):
        # p + c q - m >= lower  ->  -q c + m <= p - lower
        if math.isfinite(lower[target[k]]):
            rows.append([-q[k], 1.0])
            rhs.append(p[k] - lower[target[k]])
        # p + c q + m <= upper  ->   q c + m <= upper - p
        rows.append([q[k], 1.0])
        rhs.append(upper[target[k]] - p[k])
    res = linprog(
        c=[0.0, -1.0],
        A_ub=np.array(rows),
        b_ub=np.array(rhs),
        bounds=[c_bounds, (None, None)],
        method="highs",
    )
    if not res.success:
        raise RuntimeError(f"linear programme failed at eta = {eta}: {res.message}")
    return float(res.x[0]), float(res.x[1])


def c_bounds_from_snc(esal0: float) -> tuple[float, float]:
    """Range of c = 263 (1 + SNC)^-5 ESAL0 over SNC_RANGE (larger SNC, smaller c)."""
    return (263.0 * (1 + SNC_RANGE[1]) ** -5 * esal0, 263.0 * (1 + SNC_RANGE[0]) ** -5 * esal0)


def calibrate(form: str = "paper", iri0: float = IRI0, esal0: float = ESAL0) -> Fit:
    """Largest-margin eta and SNC for the given form, IRI0 (m/km) and ESAL0 (million/year)."""
    if form not in FORMS:
        raise ValueError(f"form = {form!r} must be one of {FORMS}")
    cb = c_bounds_from_snc(esal0)
    etas = np.linspace(ETA_RANGE[0], ETA_RANGE[1], 1381)
    margins = np.array([best_c(form, e, iri0, cb)[1] for e in etas])
    k = int(np.argmax(margins))
    lo, hi = etas[max(k - 1, 0)], etas[min(k + 1, etas.size - 1)]
    res = minimize_scalar(
        lambda e: -best_c(form, e, iri0, cb)[1],
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-9},
    )
    eta = float(res.x) if -res.fun >= margins[k] else float(etas[k])
    c, margin = best_c(form, eta, iri0, cb)
    snc = (263.0 * esal0 / c) ** 0.2 - 1.0
    return Fit(form=form, eta=eta, snc=snc, margin=margin)


def feasible_eta_range(
    form: str, iri0: float, esal0: float = ESAL0
) -> tuple[float, float, float] | None:
    """(eta_min, eta_max, best margin) over the etas where table 2 is met, or None."""
    cb = c_bounds_from_snc(esal0)
    etas = np.linspace(ETA_RANGE[0], ETA_RANGE[1], 1381)
    margins = np.array([best_c(form, e, iri0, cb)[1] for e in etas])
    ok = margins > 0
    if not ok.any():
        return None
    return float(etas[ok].min()), float(etas[ok].max()), float(margins.max())


def sequence(model: Deterioration, alpha: float, years: range = range(1, 21)) -> list[tuple]:
    """(year, IRI m/km, phi m^3, class letter or 'E+' beyond the scale) for each year."""
    out = []
    for t in years:
        iri = float(model.iri(t, alpha))
        phi = float(model.phi_n0(t, alpha))
        letter = CLASS_LETTERS[PAPER_CLASSES.classify(phi) - 1]
        out.append((t, iri, phi, letter + ("+" if PAPER_CLASSES.beyond_scale(phi) else "")))
    return out


def ssv_params(fit: Fit, iri0: float = IRI0, esal0: float = ESAL0) -> dict:
    """The FMU parameters of a calibrated set (names as in fmus/road/Road.py)."""
    return {
        "iri0": float(iri0),
        "eta": float(round(fit.eta, 6)),
        "snc": float(round(fit.snc, 6)),
        "esal0": float(esal0),
        "deterioration_form": FORMS.index(fit.form) + 1,
    }


def report(fit: Fit) -> str:
    """Human-readable summary of a fit: constants, margins, years 1-20 for alpha 0, 3, 5 %."""
    m = fit.model()
    lines = [
        f"form = {fit.form}: IRI0 = {IRI0} m/km, ESAL0 = {ESAL0} M/yr (assumed); "
        f"eta = {fit.eta:.6f} 1/yr, SNC = {fit.snc:.6f} (calibrated); "
        f"c = 263(1+SNC)^-5 ESAL0 = {m.traffic_coefficient * ESAL0:.6f} m/km/yr; "
        f"margin = {fit.margin:.4f} m/km",
    ]
    for alpha in (0.0, 0.03, 0.05):
        seq = sequence(m, alpha)
        lines.append(f"  alpha = {alpha:.0%}: " + " ".join(f"{t}:{c}" for t, _, _, c in seq))
        lines.append("    IRI   " + " ".join(f"{i:.3f}" for _, i, _, _ in seq))
        lines.append("    phi   " + " ".join(f"{p:.3g}" for _, _, p, _ in seq))
    return "\n".join(lines)
