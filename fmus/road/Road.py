"""Road FMU: elevation and slope of the rough road at K query points, and the year's roughness.

A thin pythonfmu adapter over fmus/road/model.py. The profile is generated once, when the
master leaves initialisation mode, on a fine grid over the whole road; each step only
interpolates, in one call of the compiled query (fmus/road/road_kernel.c) on the point
variables' own arrays, or of the numpy ``RoadModel.query`` where no kernel loads. Outputs
point[k].r and point[k].drdx are direct feed-through of point[k].x and point[k].y. The
variables are listed in docs/road.md.

Structural parameters (resources/structure.json): ``n_points`` (K, default 8) and
``n_lanes`` (default 2).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

from pythonfmu.enums import Fmi2Status

from fmus.common.slave import VbiSlave
from fmus.road.measured import MeasuredProfile, read_profile_csv
from fmus.road.model import (
    RoadConfig,
    RoadModel,
    deterioration_from_params,
    resolve_roughness,
    track_layout,
)
from fmus.road.profile import COHERENCE_MODELS
from fmus.road.psd import PAPER_CLASSES

# Defaults of the deterioration constants: the calibrated set ssp/params/road_deterioration.ssv
# (fmus/road/calibrate_deterioration.py); tests check that the two agree.
CALIBRATED = {"iri0": 1.0, "eta": 0.089516, "snc": 3.914518, "esal0": 1.0}
METHOD_CODES = {1: "fft", 2: "midpoint"}
LATERAL_CODES = {1: "interpolate", 2: "nearest"}


def _choice(name: str, value: int, table: dict[int, str]) -> str:
    if value not in table:
        options = ", ".join(f"{k} = {v}" for k, v in table.items())
        raise ValueError(f"Road: {name} = {value!r} must be one of {options}")
    return table[value]


class Road(VbiSlave):
    """Random (or measured) road profile of two wheel tracks per lane, queried at K points."""

    description = "Road roughness: elevation r(x, y) and slope at query points; eq. 24 ageing"
    author = "vbi-cosim"
    state_attributes = ()

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)
        n = int(self.structure.get("n_points", 8))
        n_lanes = int(self.structure.get("n_lanes", 2))
        if n < 1 or n_lanes < 1:
            raise ValueError(f"Road: structure n_points = {n}, n_lanes = {n_lanes} must be >= 1")

        p = self.add_parameter
        p("seed", 1, "Seed of the random phases (PCG64)", type_=int)
        p(
            "roughness_mode",
            1,
            "1 deterioration model (eq. 24) at year, alpha; 2 phi_n0_given; "
            "3 class_given, paper table (n0 = 1/(2 pi)); 4 class_given, ISO 8608 (n0 = 0.1)",
            type_=int,
        )
        p("year", 1.0, "Service year t of the deterioration model (years since opening)", "a")
        p("alpha", 0.0, "Annual growth rate of the traffic (ESAL), e.g. 0.03", "1/a")
        p("iri0", CALIBRATED["iri0"], "Initial roughness IRI0", "m/km")
        p("eta", CALIBRATED["eta"], "Environmental coefficient eta of eq. 24, 1/year", "1/a")
        p("snc", CALIBRATED["snc"], "Modified structural number SNC of the pavement", "1")
        p("esal0", CALIBRATED["esal0"], "First-year traffic, million 80 kN ESAL per year")
        p("deterioration_form", 1, "1 eq. 24 as printed; 2 HDM-III bracket", type_=int)
        p("phi_n0_given", 5e-6, "phi(n0) for roughness_mode 2, n0 = 1/(2 pi) cycle/m", "m3")
        p("class_given", 1, "Road class 1..5 (A..E) for roughness_mode 3 and 4", type_=int)
        p(
            "phi_n0_max",
            PAPER_CLASSES.limits[-1],
            "Cap on phi(n0) used for the profile (default: top of class E); <= 0: no cap",
            "m3",
        )
        p("w", 2.0, "Exponent w of the PSD phi(n0) (n/n0)^-w", "1")
        p("n1", 0.011, "Lower cut-off frequency of the PSD, cycle/m", "1/m")
        p("n2", 2.83, "Upper cut-off frequency of the PSD, cycle/m", "1/m")
        p("x_min", -1005.0, "Start of the modelled road (approach road before x = 0)", "m")
        p("x_max", 1355.0, "End of the modelled road (exit road after the bridge)", "m")
        p("dx", 0.05, "Grid step of the precomputed profile", "m")
        self.lane_y = self.add_array(
            "lane[{}].y",
            n_lanes,
            "parameter",
            "m",
            "Lateral position of the lane centre",
            start=0.0,
        )
        if n_lanes == 2:
            self.lane_y[:] = (-1.875, 1.875)
        p("track_gauge", 2.40, "Distance between the left and right wheel tracks", "m")
        p("patch_length", 0.345, "Tyre contact length for the patch average", "m")
        p("coherence_model", 1, "1 isotropic, 2 independent, 3 identical tracks", type_=int)
        p("generation_method", 1, "1 FFT grid, 2 direct sum at midpoint frequencies", type_=int)
        p("n_freq", 2000, "Number of frequencies of generation_method 2", type_=int)
        p("lateral_mode", 1, "1 interpolate between lines in y, 2 nearest line", type_=int)
        p(
            "centre_lines",
            True,
            "Also generate a coherent profile on each lane centre (for single-track vehicles)",
            type_=bool,
        )
        p("measured_csv", "", "CSV of measured elevations per track ('' for none)", type_=str)
        p("blend_length", 5.0, "Ramp length joining a measured profile to the synthetic", "m")

        self.x = self.add_input_array("point[{}].x", n, "m", "Query point along the road")
        self.y = self.add_input_array("point[{}].y", n, "m", "Lateral position of query point")
        self.r = self.add_output_array(
            "point[{}].r", n, "m", "Road elevation at the point, + up", depends_on=["x", "y"]
        )
        self.drdx = self.add_output_array(
            "point[{}].drdx",
            n,
            "1",
            "Slope dr/dx of the road at the point",
            depends_on=["x", "y"],
        )
        self.add_scalar("phi_n0", "output", 0.0, "phi(n0) of the profile, n0 = 1/(2 pi)", "m3")
        self.add_scalar("phi_n0_model", "output", 0.0, "phi(n0) before the cap phi_n0_max", "m3")
        self.add_scalar("IRI", "output", 0.0, "International Roughness Index", "m/km")
        self.add_scalar(
            "road_class", "output", 0, "Class 1..5 = A..E (paper, n0 = 1/(2 pi))", type_=int
        )
        self.add_scalar(
            "road_class_iso8608", "output", 0, "Class 1..5 = A..E (ISO 8608)", type_=int
        )
        self.add_scalar(
            "n_out_of_range",
            "output",
            0,
            "Point evaluations so far outside [x_min, x_max]",
            type_=int,
            depends_on=["x"],
        )
        self.model: RoadModel | None = None
        self._evaluate: Callable[[], None] | None = None

    # ------------------------------------------------------------------ physics set-up
    def _measured(self, names: tuple[str, ...]) -> MeasuredProfile | None:
        if not self.measured_csv:
            return None
        path = Path(self.measured_csv)
        if not path.is_absolute() and not path.is_file() and self.resources:
            alt = Path(self.resources) / path
            if alt.is_file():
                path = alt
        if not path.is_file():
            raise ValueError(f"Road: measured_csv = {self.measured_csv!r}: file not found")
        return read_profile_csv(path, names)

    def initialize(self) -> None:
        if self.roughness_mode in (3, 4) and not 1 <= self.class_given <= 5:
            raise ValueError(f"Road: class_given = {self.class_given!r} must be 1..5 (A..E)")
        deterioration = None
        if self.roughness_mode == 1:
            deterioration = deterioration_from_params(
                self.iri0, self.eta, self.snc, self.esal0, self.deterioration_form
            )
        if not math.isfinite(self.phi_n0_max):
            raise ValueError(f"Road: phi_n0_max = {self.phi_n0_max!r} m^3 is not finite")
        rough = resolve_roughness(
            self.roughness_mode,
            year=self.year,
            alpha=self.alpha,
            deterioration=deterioration,
            phi_n0=self.phi_n0_given,
            road_class=self.class_given,
            w=self.w,
            phi_n0_max=self.phi_n0_max if self.phi_n0_max > 0 else math.inf,
        )
        coherence = _choice(
            "coherence_model", self.coherence_model, dict(enumerate(COHERENCE_MODELS, 1))
        )
        method = _choice("generation_method", self.generation_method, METHOD_CODES)
        lateral = _choice("lateral_mode", self.lateral_mode, LATERAL_CODES)
        lanes = tuple(float(v) for v in self.lane_y)
        names, _ = track_layout(lanes, self.track_gauge, self.centre_lines)
        config = RoadConfig(
            phi_n0=rough.phi_n0,
            seed=self.seed,
            w=self.w,
            n1=self.n1,
            n2=self.n2,
            x_min=self.x_min,
            x_max=self.x_max,
            dx=self.dx,
            lane_y=lanes,
            track_gauge=self.track_gauge,
            patch_length=self.patch_length,
            coherence=coherence,
            method=method,
            n_freq=self.n_freq,
            measured=self._measured(names),
            blend_length=self.blend_length,
            lateral=lateral,
            centre_lines=self.centre_lines,
        )
        self.model = RoadModel(config)
        # the step's query, on the point variables' own arrays: one C call per step
        self._evaluate = self.model.bind_points(self.x, self.y, self.r, self.drdx)
        if self.model.kernel is None:
            self.log(f"Road: the numpy query runs: {self.model.kernel_reason}", Fmi2Status.ok)
        self.phi_n0 = rough.phi_n0
        self.phi_n0_model = rough.phi_n0_model
        self.IRI = rough.iri if math.isfinite(rough.iri) else 0.0
        self.road_class = rough.road_class
        self.road_class_iso8608 = rough.road_class_iso8608
        if rough.capped:
            self.log(
                f"Road: phi(n0) = {rough.phi_n0_model:.4g} m^3 of year {self.year:g} is capped "
                f"at phi_n0_max = {self.phi_n0_max:.4g} m^3",
                Fmi2Status.warning,
            )

    # ------------------------------------------------------------------ stepping
    def update_outputs(self) -> None:
        if self._evaluate is None:
            return
        self._evaluate()  # point[k].r, point[k].drdx in place
        self.n_out_of_range = self.model.out_of_range

    def advance(self, current_time: float, step_size: float) -> None:
        # The road does not change during a run: its outputs follow the inputs only, and the
        # base class refreshes them (update_outputs) before they are next read.
        pass
