"""Figures of the road component: profiles by class and by service year, PSDs, eq. 24 by year.

``write_road_figures(out_dir)`` writes PNG files and returns their paths (the ``vbi road
figures`` command). Every figure is drawn from the physics modules of fmus/road with fixed
seeds, so the same call gives the same figures. Matplotlib is used through its object API and
the Agg canvas: no pyplot state and no global backend switch.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy import signal

from fmus.road import profile as prof
from fmus.road.deterioration import Deterioration
from fmus.road.model import RoadConfig, RoadModel
from fmus.road.psd import CLASS_LETTERS, CLASS_NAMES, N0_PAPER, PAPER_CLASSES, PowerLawPSD
from orchestrator.studies.catalogue import ssv

SEED = 2001  # one road for every figure: the year-by-year profiles share their phases
BRIDGE = (0.0, 350.0)
ALPHAS = (0.0, 0.03, 0.05)
TABLE2 = {t: 1 for t in range(1, 9)} | {9: 2, 10: 2, 11: 3, 12: 3, 13: 4, 14: 5, 15: 5}


def _calibrated() -> Deterioration:
    p = ssv("road_deterioration")
    form = {1: "paper", 2: "hdm"}[int(p["deterioration_form"])]
    return Deterioration(p["iri0"], p["eta"], p["snc"], p["esal0"], form)


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=130)
    return path


def _deck_profile(phi_n0: float) -> tuple[np.ndarray, np.ndarray]:
    """x (m) and r (mm) of lane 1's right track over the deck, road of seed SEED."""
    road = RoadModel(RoadConfig(phi_n0=phi_n0, seed=SEED))
    x, r, _ = road.track("lane1_right")
    on = (x >= BRIDGE[0]) & (x <= BRIDGE[1])
    return x[on], 1e3 * r[on]


def _profile_stack(
    path: Path, phis: list[float], titles: list[str], height: float, suptitle: str
) -> Path:
    """Lane 1's profile over the deck for each phi(n0) of ``phis``, one panel each on one x
    axis, titled by ``titles`` (``{rms}`` in a title: the profile's rms, mm)."""
    fig = Figure(figsize=(8, height))
    axes = fig.subplots(len(phis), 1, sharex=True)
    for ax, phi, title in zip(axes, phis, titles, strict=True):
        x, r = _deck_profile(phi)
        ax.plot(x, r, lw=0.6)
        ax.set_ylabel("r (mm)")
        ax.set_title(title.format(rms=np.std(r)), fontsize=9)
    axes[-1].set_xlabel("x along the deck (m)")
    fig.suptitle(suptitle)
    fig.tight_layout()
    return _save(fig, path)


def profiles_by_class(path: Path) -> Path:
    phis = [PAPER_CLASSES.mean(k) for k in range(1, 6)]
    titles = [f"class {CLASS_LETTERS[i]} ({CLASS_NAMES[i]}): phi(n0) = {phi * 1e6:g}e-6 m^3, "
              "rms {rms:.1f} mm" for i, phi in enumerate(phis)]  # fmt: skip
    suptitle = "Road profile samples on the deck by class (lane 1, right track, patch-averaged)"
    return _profile_stack(path, phis, titles, 9, suptitle)


def profiles_by_year(path: Path) -> Path:
    det = _calibrated()
    years = (1, 8, 10, 12, 13, 15)
    phis = [float(det.phi_n0(year)) for year in years]
    titles = []
    for year, phi in zip(years, phis, strict=True):
        k = PAPER_CLASSES.classify(phi)
        titles.append(f"year {year}: phi(n0) = {phi:.3g} m^3, IRI {float(det.iri(year)):.2f} "
                      f"m/km, class {CLASS_LETTERS[k - 1]} ({CLASS_NAMES[k - 1]})")  # fmt: skip
    suptitle = "The same road by service year (calibrated eq. 24, alpha = 0; cf. paper fig. 5)"
    return _profile_stack(path, phis, titles, 10, suptitle)


def psd_against_class_bands(path: Path) -> Path:
    fig = Figure(figsize=(8, 6))
    ax = fig.subplots()
    n = np.geomspace(0.005, 5.0, 200)
    for lo, hi in zip(PAPER_CLASSES.limits[:-1], PAPER_CLASSES.limits[1:], strict=True):
        ax.fill_between(n, lo * (n / N0_PAPER) ** -2, hi * (n / N0_PAPER) ** -2, alpha=0.08)
    dx, m = 0.05, 2**18
    for k in range(1, 6):
        psd = PowerLawPSD(PAPER_CLASSES.mean(k))
        comp = prof.fft_components(psd, SEED + k, m * dx)
        r = comp.on_grid(0.0, dx, m)[0]
        f, s = signal.welch(r, fs=1 / dx, nperseg=2**14)
        band = (f >= psd.n1) & (f <= psd.n2)
        ax.loglog(f[band], s[band], lw=0.8, label=f"class {CLASS_LETTERS[k - 1]} (Welch)")
        ax.loglog(n, psd(n), "k--", lw=0.6)
    ax.set_xlabel("spatial frequency n (cycle/m)")
    ax.set_ylabel("PSD (m^3/cycle)")
    ax.set_title(
        "Welch PSD of 13 km generated profiles, targets (dashed) and class bands "
        "(paper, n0 = 1/(2 pi))",
        fontsize=9,
    )
    ax.set_xlim(0.005, 5.0)
    ax.legend(fontsize=8)
    ax.grid(True, which="both", lw=0.3)
    fig.tight_layout()
    return _save(fig, path)


def deterioration_by_year(path: Path) -> Path:
    det = _calibrated()
    t = np.linspace(0, 20, 401)
    years = np.arange(1, 21)
    fig = Figure(figsize=(8, 8))
    ax_iri, ax_phi = fig.subplots(2, 1, sharex=True)
    for alpha in ALPHAS:
        label = f"alpha = {alpha:.0%}"
        ax_iri.plot(t, det.iri(t, alpha), label=label)
        ax_phi.semilogy(t, det.phi_n0(t, alpha), label=label)
        ax_phi.plot(years, det.phi_n0(years, alpha), "o", ms=3, color=ax_phi.lines[-1].get_color())
    for lim in PAPER_CLASSES.limits:
        ax_phi.axhline(lim, color="grey", lw=0.5, ls=":")
    for k, letter in enumerate(CLASS_LETTERS):
        ax_phi.text(20.2, PAPER_CLASSES.means[k], letter, va="center", fontsize=8)
    t2 = np.array(sorted(TABLE2))
    ax_phi.plot(
        t2,
        [PAPER_CLASSES.mean(TABLE2[y]) for y in t2],
        "ks",
        mfc="none",
        ms=6,
        label="paper table 2",
    )
    ax_iri.set_ylabel("IRI (m/km)")
    ax_phi.set_ylabel("phi(n0) (m^3/cycle), n0 = 1/(2 pi)")
    ax_phi.set_xlabel("service year t")
    ax_phi.set_ylim(1e-6, 1.0)
    ax_iri.legend(fontsize=8)
    ax_phi.legend(fontsize=8, loc="upper left")
    ax_iri.grid(True, lw=0.3)
    ax_phi.grid(True, which="both", lw=0.3)
    ax_iri.set_title(
        f"Calibrated eq. 24: IRI0 {det.iri0:g} m/km, eta {det.eta:.4g}/yr, SNC {det.snc:.4g}, "
        f"ESAL0 {det.esal0:g} M/yr (class limits dotted)",
        fontsize=9,
    )
    fig.tight_layout()
    return _save(fig, path)


def coherence_between_tracks(path: Path) -> Path:
    dx, m, gauge = 0.05, 2**18, 2.40
    psd = PowerLawPSD(80e-6)
    comp = prof.fft_components(psd, SEED, m * dx, [-gauge / 2, gauge / 2], "isotropic")
    r = comp.on_grid(0.0, dx, m)
    f, c = signal.coherence(r[0], r[1], fs=1 / dx, nperseg=2**13)
    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    band = (f >= psd.n1) & (f <= psd.n2)
    ax.semilogx(f[band], c[band], lw=0.6, label="estimated (Welch, 13 km)")
    ax.semilogx(f[band], prof.coherence(f[band], gauge) ** 2, "k", label="isotropic model")
    ax.set_xlabel("spatial frequency n (cycle/m)")
    ax.set_ylabel("magnitude-squared coherence")
    ax.set_title(f"Left and right wheel tracks {gauge} m apart", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(True, which="both", lw=0.3)
    fig.tight_layout()
    return _save(fig, path)


def write_road_figures(out_dir: Path) -> list[Path]:
    """Write the road figures as PNG files into ``out_dir`` (created); return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [
        profiles_by_class(out / "road_profiles_by_class.png"),
        profiles_by_year(out / "road_profiles_by_year.png"),
        psd_against_class_bands(out / "road_psd_classes.png"),
        deterioration_by_year(out / "road_deterioration_by_year.png"),
        coherence_between_tracks(out / "road_coherence.png"),
    ]
