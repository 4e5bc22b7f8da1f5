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

import numpy as np
from pythonfmu.enums import Fmi2Status

from fmus.common.slave import VbiSlave
from fmus.road.model import RoadModel
from fmus.road.parameters import LANES, ROAD_PARAMETERS, declare_road_parameters, road_model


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

        declare_road_parameters(self)
        self.lane_y = self.add_array(
            "lane[{}].y",
            n_lanes,
            "parameter",
            "m",
            "Lateral position of the lane centre",
            start=0.0,
        )
        if n_lanes == 2:
            self.lane_y[:] = LANES

        # x, y and r, drdx are the rows of one array each: a master's batch of all points'
        # inputs (or outputs) moves in one slice
        self._points = np.zeros((2, n))
        self._surface = np.zeros((2, n))
        self.x = self.add_input_array(
            "point[{}].x", n, "m", "Query point along the road", storage=self._points[0]
        )
        self.y = self.add_input_array(
            "point[{}].y", n, "m", "Lateral position of query point", storage=self._points[1]
        )
        self.r = self.add_output_array(
            "point[{}].r", n, "m", "Road elevation at the point, + up", depends_on=["x", "y"],
            storage=self._surface[0],
        )  # fmt: skip
        self.drdx = self.add_output_array(
            "point[{}].drdx", n, "1", "Slope dr/dx of the road at the point",
            depends_on=["x", "y"], storage=self._surface[1],
        )  # fmt: skip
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
    def initialize(self) -> None:
        values = {name: getattr(self, name) for name, *_ in ROAD_PARAMETERS}
        lanes = tuple(float(v) for v in self.lane_y)
        self.model, rough = road_model(values, lanes, self.resources)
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
