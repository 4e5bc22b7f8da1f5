"""The road's parameters, as an FMU declares them, and the road model they define.

Owns the one table of the road's parameters (name, default, description, unit, type) and the
step from their values to a ``RoadModel``: the year's roughness by the deterioration model or
as given, the track layout, the profile. The Road FMU declares them as they are; an FMU that
carries a road inside it (the traffic's wheel loads, fmus/wheelloads) declares them with a
prefix (``road.seed``, ``road.year``, ...), so that the same SSV parameter set serves both.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from fmus.road.measured import read_profile_csv
from fmus.road.model import (
    RoadConfig,
    RoadModel,
    Roughness,
    deterioration_from_params,
    resolve_roughness,
    track_layout,
)
from fmus.road.profile import COHERENCE_MODELS
from fmus.road.psd import PAPER_CLASSES

#: Defaults of the deterioration constants: the calibrated set ssp/params/road_deterioration.ssv
#: (fmus/road/calibrate_deterioration.py); tests check that the two agree.
CALIBRATED = {"iri0": 1.0, "eta": 0.089516, "snc": 3.914518, "esal0": 1.0}
METHOD_CODES = {1: "fft", 2: "midpoint"}
LATERAL_CODES = {1: "interpolate", 2: "nearest"}
#: lane centres of the two-lane deck, m (+ left)
LANES = (-1.875, 1.875)

#: name, default, description, unit (None: none), type
ROAD_PARAMETERS: tuple[tuple[str, Any, str, str | None, type], ...] = (
    ("seed", 1, "Seed of the random phases (PCG64)", None, int),
    ("roughness_mode", 1, "1 deterioration model (eq. 24) at year, alpha; 2 phi_n0_given; "
     "3 class_given, paper table (n0 = 1/(2 pi)); 4 class_given, ISO 8608 (n0 = 0.1)", None, int),
    ("year", 1.0, "Service year t of the deterioration model (years since opening)", "a", float),
    ("alpha", 0.0, "Annual growth rate of the traffic (ESAL), e.g. 0.03", "1/a", float),
    ("iri0", CALIBRATED["iri0"], "Initial roughness IRI0", "m/km", float),
    ("eta", CALIBRATED["eta"], "Environmental coefficient eta of eq. 24, 1/year", "1/a", float),
    ("snc", CALIBRATED["snc"], "Modified structural number SNC of the pavement", "1", float),
    ("esal0", CALIBRATED["esal0"], "First-year traffic, million 80 kN ESAL per year", None,
     float),
    ("deterioration_form", 1, "1 eq. 24 as printed; 2 HDM-III bracket", None, int),
    ("phi_n0_given", 5e-6, "phi(n0) for roughness_mode 2, n0 = 1/(2 pi) cycle/m", "m3", float),
    ("class_given", 1, "Road class 1..5 (A..E) for roughness_mode 3 and 4", None, int),
    ("phi_n0_max", PAPER_CLASSES.limits[-1],
     "Cap on phi(n0) used for the profile (default: top of class E); <= 0: no cap", "m3", float),
    ("w", 2.0, "Exponent w of the PSD phi(n0) (n/n0)^-w", "1", float),
    ("n1", 0.011, "Lower cut-off frequency of the PSD, cycle/m", "1/m", float),
    ("n2", 2.83, "Upper cut-off frequency of the PSD, cycle/m", "1/m", float),
    ("x_min", -1005.0, "Start of the modelled road (approach road before x = 0)", "m", float),
    ("x_max", 1355.0, "End of the modelled road (exit road after the bridge)", "m", float),
    ("dx", 0.05, "Grid step of the precomputed profile", "m", float),
    ("track_gauge", 2.40, "Distance between the left and right wheel tracks", "m", float),
    ("patch_length", 0.345, "Tyre contact length for the patch average", "m", float),
    ("coherence_model", 1, "1 isotropic, 2 independent, 3 identical tracks", None, int),
    ("generation_method", 1, "1 FFT grid, 2 direct sum at midpoint frequencies", None, int),
    ("n_freq", 2000, "Number of frequencies of generation_method 2", None, int),
    ("lateral_mode", 1, "1 interpolate between lines in y, 2 nearest line", None, int),
    ("centre_lines", True,
     "Also generate a coherent profile on each lane centre (for single-track vehicles)", None,
     bool),
    ("measured_csv", "", "CSV of measured elevations per track ('' for none)", None, str),
    ("blend_length", 5.0, "Ramp length joining a measured profile to the synthetic", "m", float),
)  # fmt: skip


def declare_road_parameters(slave: Any, prefix: str = "") -> None:
    """Declare every road parameter on a VbiSlave, named ``prefix + name``."""
    for name, default, description, unit, type_ in ROAD_PARAMETERS:
        slave.add_parameter(prefix + name, default, description, unit, type_=type_)


def _choice(name: str, value: int, table: dict[int, str], component: str) -> str:
    if value not in table:
        options = ", ".join(f"{k} = {v}" for k, v in table.items())
        raise ValueError(f"{component}: {name} = {value!r} must be one of {options}")
    return table[value]


def _named(component: str, exc: ValueError) -> ValueError:
    """The road modules' error (they name the Road FMU) as ``component``'s."""
    text = str(exc)
    if component == "Road":
        return ValueError(text)
    return ValueError(f"{component}: {text.removeprefix('Road: ')}")


def road_roughness(values: Mapping[str, Any], component: str = "Road") -> Roughness:
    """The roughness of the road of parameter ``values`` (every name of ``ROAD_PARAMETERS``):
    its year's phi(n0) by the deterioration model or as given, capped, and its class."""
    try:
        return _road_roughness(values, component)
    except ValueError as exc:
        raise _named(component, exc) from None


def _road_roughness(values: Mapping[str, Any], component: str) -> Roughness:
    v = {name: values[name] for name, *_ in ROAD_PARAMETERS}
    if v["roughness_mode"] in (3, 4) and not 1 <= v["class_given"] <= 5:
        raise ValueError(f"{component}: class_given = {v['class_given']!r} must be 1..5 (A..E)")
    deterioration = None
    if v["roughness_mode"] == 1:
        deterioration = deterioration_from_params(
            v["iri0"], v["eta"], v["snc"], v["esal0"], v["deterioration_form"]
        )
    if not math.isfinite(v["phi_n0_max"]):
        raise ValueError(f"{component}: phi_n0_max = {v['phi_n0_max']!r} m^3 is not finite")
    return resolve_roughness(
        v["roughness_mode"],
        year=v["year"],
        alpha=v["alpha"],
        deterioration=deterioration,
        phi_n0=v["phi_n0_given"],
        road_class=v["class_given"],
        w=v["w"],
        phi_n0_max=v["phi_n0_max"] if v["phi_n0_max"] > 0 else math.inf,
    )


def road_model(
    values: Mapping[str, Any],
    lane_y: tuple[float, ...] = LANES,
    resources: str | None = None,
    component: str = "Road",
) -> tuple[RoadModel, Roughness]:
    """The road model of parameter ``values`` (every name of ``ROAD_PARAMETERS``) and the
    roughness of its year; ValueError naming ``component`` and the parameter on a bad one.

    A relative ``measured_csv`` is looked for beside the working folder, then in ``resources``
    (a CSV shipped inside the FMU).
    """
    v = {name: values[name] for name, *_ in ROAD_PARAMETERS}
    rough = road_roughness(v, component)
    coherence = _choice(
        "coherence_model", v["coherence_model"], dict(enumerate(COHERENCE_MODELS, 1)), component
    )
    method = _choice("generation_method", v["generation_method"], METHOD_CODES, component)
    lateral = _choice("lateral_mode", v["lateral_mode"], LATERAL_CODES, component)
    names, _ = track_layout(lane_y, v["track_gauge"], v["centre_lines"])
    measured = None
    if v["measured_csv"]:
        path = Path(v["measured_csv"])
        if not path.is_absolute() and not path.is_file() and resources:
            alt = Path(resources) / path
            if alt.is_file():
                path = alt
        if not path.is_file():
            raise ValueError(f"{component}: measured_csv = {v['measured_csv']!r}: file not found")
        measured = read_profile_csv(path, names)
    config = RoadConfig(
        phi_n0=rough.phi_n0, seed=v["seed"], w=v["w"], n1=v["n1"], n2=v["n2"],
        x_min=v["x_min"], x_max=v["x_max"], dx=v["dx"], lane_y=lane_y,
        track_gauge=v["track_gauge"], patch_length=v["patch_length"], coherence=coherence,
        method=method, n_freq=v["n_freq"], measured=measured, blend_length=v["blend_length"],
        lateral=lateral, centre_lines=v["centre_lines"],
    )  # fmt: skip
    return RoadModel(config), rough
