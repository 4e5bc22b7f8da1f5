"""The road as the Road FMU sees it: roughness of the year, tracks, grid and fast queries.

This file owns the assembly of the other road modules into one object: it decides the
roughness coefficient (directly, by class, or from the deterioration model of the year),
lays out two wheel tracks per lane, generates their profiles once on a fine grid over the
whole road (approach road, deck, exit road: one continuous profile), blends in measured
profiles, averages over the tyre patch, and answers queries r(x, y), dr/dx(x, y) by cubic
Hermite interpolation of the grid values and their exact slopes. The numpy ``query`` is the
definition; ``bind_points`` runs the same arithmetic compiled (``kernel.py``,
``road_kernel.c``) for the Road FMU's step when the kernel is available.

Axes (docs/conventions.md): x along the road in the direction of travel, the bridge from
x = 0 to 350 m; y lateral, positive to the left, deck centreline y = 0. The right wheel track
of a lane is at y_lane - gauge / 2, the left one at y_lane + gauge / 2. Elevation r is
positive up, in m.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fmus.common.arrays import clip
from fmus.road import measured as meas
from fmus.road import profile as prof
from fmus.road.deterioration import FORMS, Deterioration, iri_from_phi
from fmus.road.kernel import RoadKernel
from fmus.road.psd import (
    ISO8608_CLASSES,
    N0_PAPER,
    PAPER_CLASSES,
    PowerLawPSD,
    phi_iso8608_from_paper,
    phi_paper_from_iso8608,
)

#: How the roughness coefficient is chosen (the FMU's Integer parameter roughness_mode).
ROUGHNESS_MODES = {1: "deterioration", 2: "phi_n0", 3: "class_paper", 4: "class_iso8608"}
METHODS = ("fft", "midpoint")
LATERAL = ("interpolate", "nearest")
#: Largest grid the model accepts (points per track), against accidental huge memory use.
MAX_GRID_POINTS = 20_000_000


@dataclass(frozen=True)
class Roughness:
    """The roughness of one road condition.

    Attributes
    ----------
    phi_n0 : float
        Coefficient used to generate the profile, m^3/cycle at n0 = 1/(2 pi).
    phi_n0_model : float
        The value before the cap ``phi_n0_max`` (eq. 24's own value in mode 1), m^3/cycle.
    iri : float
        IRI, m/km: from the deterioration model in mode 1, else eq. 24's phi -> IRI map
        inverted (NaN below phi = 2e-6, where that map has no inverse).
    road_class : int
        Class 1..5 (A..E) of phi_n0 in the paper's convention.
    road_class_iso8608 : int
        Class 1..5 (A..E) of the same PSD in ISO 8608's convention, Gd(0.1).
    capped : bool
        True if phi_n0_model exceeded phi_n0_max.
    """

    phi_n0: float
    phi_n0_model: float
    iri: float
    road_class: int
    road_class_iso8608: int
    capped: bool


def resolve_roughness(
    mode: int,
    *,
    year: float = 1.0,
    alpha: float = 0.0,
    deterioration: Deterioration | None = None,
    phi_n0: float = 5e-6,
    road_class: int = 1,
    w: float = 2.0,
    phi_n0_max: float = math.inf,
) -> Roughness:
    """Roughness coefficient of the road from one of the four modes of ``ROUGHNESS_MODES``.

    Parameters
    ----------
    mode : int
        1 deterioration model at ``year`` and ``alpha``; 2 ``phi_n0`` given (m^3/cycle,
        n0 = 1/(2 pi)); 3 the value of ``road_class`` in the paper's table 2; 4 the geometric
        mean Gd(0.1) of ``road_class`` in ISO 8608, converted to n0 = 1/(2 pi) along the same
        power law of exponent ``w``.
    phi_n0_max : float
        Cap on the coefficient used for the profile, m^3/cycle (inf: none). Eq. 24 grows
        doubly exponentially; past the top of class E its profiles stop being roads.
    """
    if mode not in ROUGHNESS_MODES:
        raise ValueError(
            f"Road: roughness_mode = {mode!r} must be one of {sorted(ROUGHNESS_MODES)} "
            f"({', '.join(f'{k} {v}' for k, v in ROUGHNESS_MODES.items())})"
        )
    if not (phi_n0_max > 0):
        raise ValueError(f"Road: phi_n0_max = {phi_n0_max!r} m^3 must be > 0 (inf: no cap)")
    if mode == 1:
        if deterioration is None:
            raise ValueError("Road: roughness_mode = 1 needs the deterioration parameters")
        iri = float(deterioration.iri(year, alpha))
        value = float(deterioration.phi_n0(year, alpha))
    elif mode == 2:
        if not (math.isfinite(phi_n0) and phi_n0 > 0):
            raise ValueError(f"Road: phi_n0_given = {phi_n0!r} m^3 must be finite and > 0")
        value = float(phi_n0)
    elif mode == 3:
        value = PAPER_CLASSES.mean(road_class)
    else:
        value = phi_paper_from_iso8608(ISO8608_CLASSES.mean(road_class), w)
    used = min(value, phi_n0_max)
    if mode != 1:
        iri = float(iri_from_phi(used))
    return Roughness(
        phi_n0=used,
        phi_n0_model=value,
        iri=iri,
        road_class=PAPER_CLASSES.classify(used),
        road_class_iso8608=ISO8608_CLASSES.classify(phi_iso8608_from_paper(used, w)),
        capped=value > phi_n0_max,
    )


def track_layout(
    lane_y: tuple[float, ...], gauge: float, centre_lines: bool = False
) -> tuple[tuple[str, ...], np.ndarray]:
    """Names and lateral positions (m) of the profile lines.

    The wheel tracks come first, right then left, lane by lane (``lane1_right``,
    ``lane1_left``, ``lane2_right``, ...); with ``centre_lines`` a line on each lane centre
    (``lane1_centre``, ...) follows them. Lines later in the list do not change the profiles
    of earlier ones (profile.py), so adding the centre lines leaves the wheel tracks as
    they are.
    """
    if not (math.isfinite(gauge) and gauge > 0):
        raise ValueError(f"Road: track_gauge = {gauge!r} m must be finite and > 0")
    names: list[str] = []
    ys: list[float] = []
    for j, y in enumerate(lane_y, start=1):
        if not math.isfinite(y):
            raise ValueError(f"Road: lane[{j}].y = {y!r} m is not a finite number")
        names += [f"lane{j}_right", f"lane{j}_left"]
        ys += [y - 0.5 * gauge, y + 0.5 * gauge]
    for i, a in enumerate(lane_y):
        for j, b in enumerate(lane_y[:i]):
            if abs(a - b) <= gauge:
                raise ValueError(
                    f"Road: track_gauge = {gauge!r} m is not less than the distance "
                    f"{abs(a - b):g} m between lane[{j + 1}].y = {b!r} and lane[{i + 1}].y = "
                    f"{a!r} m: the wheel tracks of the two lanes would overlap"
                )
    if centre_lines:
        names += [f"lane{j}_centre" for j in range(1, len(lane_y) + 1)]
        ys += list(lane_y)
    return tuple(names), np.asarray(ys)


@dataclass(frozen=True)
class RoadConfig:
    """Everything that defines one generated road (all lengths in m, frequencies cycle/m).

    Parameters
    ----------
    phi_n0 : float
        Roughness coefficient at n0 = 1/(2 pi), m^3/cycle.
    seed : int
        Seed of the random phases.
    w, n1, n2 : float
        PSD exponent and cut-off frequencies.
    x_min, x_max : float
        Extent of the road: default 1005 m of approach road, the 350 m bridge, 1005 m of exit.
    dx : float
        Grid step of the precomputed profile; n2 dx <= 0.25 is required (4 points per
        shortest wavelength) so that the cubic interpolation error stays below 2 % of the
        amplitude of the shortest wave, and far below that for the longer waves that carry
        almost all the variance.
    lane_y : tuple of float
        Lane centres, m (default lane 1 at -1.875, lane 2 at +1.875).
    track_gauge : float
        Lateral distance between the left and right wheel tracks of a lane (paper's truck:
        2.40 m).
    patch_length : float
        Tyre contact length over which the profile is averaged (paper's truck: 0.345 m).
    coherence : str
        Coherence model between tracks, see ``profile.coherence``.
    method : {"fft", "midpoint"}
        FFT-grid frequencies summed by FFT (fast, default) or midpoint frequencies summed
        directly (eq. 22 as printed; slow for long roads).
    n_freq : int
        Number of midpoint frequencies (method "midpoint").
    measured : MeasuredProfile or None
        Measured elevations blended in over their x range.
    blend_length : float
        Length of the raised-cosine ramps at each end of a measured range.
    lateral : {"interpolate", "nearest"}
        Between two lines, interpolate linearly in y, or take the nearest line.
    centre_lines : bool
        Also generate a profile line on each lane centre, coherent with the wheel tracks by
        the same model. A single-track vehicle (a quarter car) following the lane centre then
        sees a profile with the full PSD, where interpolating halfway between two tracks
        would give it the variance (1 + gamma) / 2 of one track at each frequency.
    """

    phi_n0: float = 5e-6
    seed: int = 1
    w: float = 2.0
    n1: float = 0.011
    n2: float = 2.83
    x_min: float = -1005.0
    x_max: float = 1355.0
    dx: float = 0.05
    lane_y: tuple[float, ...] = (-1.875, 1.875)
    track_gauge: float = 2.40
    patch_length: float = 0.345
    coherence: str = "isotropic"
    method: str = "fft"
    n_freq: int = 2000
    measured: meas.MeasuredProfile | None = field(default=None, compare=False)
    blend_length: float = 5.0
    lateral: str = "interpolate"
    centre_lines: bool = True

    def check(self) -> None:
        """ValueError naming the first bad parameter and its value."""
        for name in ("x_min", "x_max", "dx", "patch_length", "blend_length"):
            value = getattr(self, name)
            if not (isinstance(value, int | float | np.floating) and math.isfinite(value)):
                raise ValueError(f"Road: {name} = {value!r} m is not a finite number")
        if self.x_max <= self.x_min:
            raise ValueError(
                f"Road: x_max = {self.x_max!r} m must be greater than x_min = {self.x_min!r} m"
            )
        if self.dx <= 0:
            raise ValueError(f"Road: dx = {self.dx!r} m must be > 0")
        if self.n2 * self.dx > 0.25:
            raise ValueError(
                f"Road: dx = {self.dx!r} m is too coarse for n2 = {self.n2!r} cycle/m "
                f"(need n2 dx <= 0.25, i.e. dx <= {0.25 / self.n2:.4g} m)"
            )
        points = (self.x_max - self.x_min) / self.dx + 1
        if points > MAX_GRID_POINTS:
            raise ValueError(
                f"Road: dx = {self.dx!r} m over [{self.x_min}, {self.x_max}] m gives "
                f"{points:.3g} grid points, more than {MAX_GRID_POINTS:.3g}"
            )
        if self.patch_length < 0 or self.patch_length > 0.5 * (self.x_max - self.x_min):
            raise ValueError(f"Road: patch_length = {self.patch_length!r} m is out of range")
        if self.blend_length < 0:
            raise ValueError(f"Road: blend_length = {self.blend_length!r} m must be >= 0")
        if self.method not in METHODS:
            raise ValueError(f"Road: method = {self.method!r} must be one of {METHODS}")
        if self.lateral not in LATERAL:
            raise ValueError(f"Road: lateral mode = {self.lateral!r} must be one of {LATERAL}")
        if not self.lane_y:
            raise ValueError("Road: at least one lane is needed")
        prof.check_seed(self.seed)


_POWERS = np.arange(4.0)  # t^0 ... t^3 of a cubic
_DERIVATIVE = np.arange(1.0, 4.0)  # d/dt of c1 t + c2 t^2 + c3 t^3 = c1 + 2 c2 t + 3 c3 t^2


class RoadModel:
    """Profiles of all wheel tracks on a grid, queried by (x, y).

    Parameters
    ----------
    config : RoadConfig
        The road; checked here (ValueError on bad input).
    compiled : bool
        Let ``bind_points`` query with the compiled kernel when it is available (else the
        numpy ``query``).

    Attributes
    ----------
    track_names : tuple of str
        ``lane1_right, lane1_left, lane2_right, lane2_left[, lane1_centre, lane2_centre]``.
    track_y : ndarray (T,)
        Lateral positions of these lines, m.
    x0, dx : float
        Grid origin and step, m.
    r, s : ndarray (T, N)
        Patch-averaged elevation (m) and its slope dr/dx (1) at the grid points.
    components : Components
        The random-phase components of the synthetic part (before the patch average).
    """

    def __init__(self, config: RoadConfig, compiled: bool = True) -> None:
        config.check()
        self.config = config
        self.psd = PowerLawPSD(config.phi_n0, N0_PAPER, config.w, config.n1, config.n2)
        self.track_names, self.track_y = track_layout(
            config.lane_y, config.track_gauge, config.centre_lines
        )
        self.x0 = float(config.x_min)
        self.dx = float(config.dx)
        n_points, period = prof.fft_period(config.x_min, config.x_max, config.dx)
        self.x_grid = self.x0 + self.dx * np.arange(n_points)

        if config.method == "fft":
            self.components = prof.fft_components(
                self.psd, config.seed, period, self.track_y, config.coherence
            )
            smooth = self.components.patch_averaged(config.patch_length)
            self.r = smooth.on_grid(self.x0, self.dx, n_points)
            self.s = smooth.derivative().on_grid(self.x0, self.dx, n_points)
        else:
            self.components = prof.midpoint_components(
                self.psd, config.seed, config.n_freq, self.track_y, config.coherence
            )
            smooth = self.components.patch_averaged(config.patch_length)
            self.r = smooth.evaluate(self.x_grid)
            self.s = smooth.derivative().evaluate(self.x_grid)

        if config.measured is not None:
            self._blend_measured(config.measured)

        order = np.argsort(self.track_y, kind="stable")
        self._order = order
        self._y_sorted = self.track_y[order]
        gaps = np.diff(self._y_sorted)
        # 1/(gap to the next track) per sorted track; 0 for the last (no track beyond it)
        self._inverse_gaps = np.append(np.where(gaps > 0, 1.0 / np.where(gaps > 0, gaps, 1), 0), 0)
        self._cubic_table: np.ndarray | None = None  # built on the first query (_cubics)
        self.out_of_range = 0
        self._compiled = compiled
        self._kernel: RoadKernel | None = None  # built by the first bind_points (kernel)
        self.kernel_reason = "not yet loaded" if compiled else "compiled=False"

    def _blend_measured(self, m: meas.MeasuredProfile) -> None:
        """Replace the synthetic profile by the measured one over its range, with C1 ramps."""
        c = self.config
        x_first, x_last = float(m.x[0]), float(m.x[-1])
        if x_first < c.x_min or x_last > c.x_max:
            raise ValueError(
                f"Road: measured profile '{m.path}' spans x = [{x_first}, {x_last}] m, "
                f"outside the road [x_min, x_max] = [{c.x_min}, {c.x_max}] m"
            )
        if 2 * c.blend_length > x_last - x_first:
            raise ValueError(
                f"Road: blend_length = {c.blend_length!r} m is more than half the measured "
                f"length {x_last - x_first:g} m of '{m.path}'"
            )
        used = [n for n in self.track_names if m.for_track(n) is not None]
        if not used:
            raise ValueError(
                f"Road: measured profile '{m.path}' has none of the tracks {self.track_names}"
            )
        lo = np.searchsorted(self.x_grid, x_first - c.patch_length, side="left")
        hi = np.searchsorted(self.x_grid, x_last + c.patch_length, side="right")
        xg = self.x_grid[lo:hi]
        weight, dweight = meas.blend_weight(xg, x_first, x_last, c.blend_length)
        for i, name in enumerate(self.track_names):
            rs = m.for_track(name)
            if rs is None:
                continue
            r_m, s_m = meas.patch_average_linear(m.x, rs, xg, c.patch_length)
            r_s, s_s = self.r[i, lo:hi].copy(), self.s[i, lo:hi].copy()
            self.r[i, lo:hi] = weight * r_m + (1.0 - weight) * r_s
            self.s[i, lo:hi] = weight * s_m + (1.0 - weight) * s_s + dweight * (r_m - r_s)

    # ------------------------------------------------------------------ queries
    def _cubics(self) -> np.ndarray:
        """Each grid interval's cubic r = c0 + c1 t + c2 t² + c3 t³, t in [0, 1]; (T·(N-1), 4).

        The cubic Hermite interpolant of a track's r and dr/dx between grid points i and i+1,
        written in powers of t = (x - x_i)/dx, so that a query is one row lookup per point.
        """
        if self._cubic_table is None:
            r0, r1 = self.r[:, :-1], self.r[:, 1:]
            s0, s1 = self.s[:, :-1] * self.dx, self.s[:, 1:] * self.dx
            c = np.stack([r0, s0, 3 * (r1 - r0) - 2 * s0 - s1, 2 * (r0 - r1) + s0 + s1], -1)
            self._cubic_table = c.reshape(-1, 4)
        return self._cubic_table

    def track_weights(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each lateral position: two track indices and the weight of the first.

        Between two adjacent tracks the weight is linear in y ("interpolate") or 0/1
        ("nearest"); beyond the outermost tracks the outermost track is used.
        """
        ys = self._y_sorted
        j = clip(np.searchsorted(ys, y, side="right") - 1, 0, ys.size - 1)
        frac = clip((y - ys[j]) * self._inverse_gaps[j], 0.0, 1.0)
        if self.config.lateral == "nearest":
            frac = (frac >= 0.5).astype(float)
        return self._order[j], self._order[np.minimum(j + 1, ys.size - 1)], 1.0 - frac

    def query(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Elevation r (m) and slope dr/dx (1) at points (x, y) in m; arrays of one shape.

        Along x: cubic Hermite interpolation of a track's r and dr/dx on its grid
        (``_cubics``); across: the two tracks either side of y, weighted (``track_weights``),
        which blend the cubics' coefficients (the interpolation is linear in them). Outside
        [x_min, x_max] the end value holds with zero slope (counted in ``out_of_range``):
        vehicles are meant to start and end on the modelled road.
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        check_points(x, y)
        xf, yf = x.ravel(), y.ravel()
        n_cells = self.x_grid.size - 1
        u = (xf - self.x0) / self.dx
        outside = None
        if u.size and not (u.min() >= 0.0 and u.max() <= n_cells):
            outside = (u < 0) | (u > n_cells)
            self.out_of_range += int(np.count_nonzero(outside))
            u = clip(u, 0.0, n_cells)
        i = np.minimum(u.astype(np.int64), n_cells - 1)  # u >= 0: truncation is the floor
        t = u - i
        a, b, wa = self.track_weights(yf)
        cubics = self._cubics()
        ca, cb = cubics[a * n_cells + i], cubics[b * n_cells + i]
        c = cb + wa[:, None] * (ca - cb)
        powers = t[:, None] ** _POWERS
        r = np.einsum("pk,pk->p", c, powers)
        drdx = np.einsum("pk,pk->p", c[:, 1:], powers[:, :3] * _DERIVATIVE) / self.dx
        if outside is not None:
            drdx[outside] = 0.0
        return r.reshape(x.shape), drdx.reshape(x.shape)

    @property
    def kernel(self) -> RoadKernel | None:
        """The compiled query of this profile, or None (``kernel_reason`` says why)."""
        if self._compiled and self._kernel is None:
            kernel = RoadKernel(self)
            self.kernel_reason = kernel.reason
            if kernel.available:
                self._kernel = kernel
            else:
                self._compiled = False  # do not try again
        return self._kernel

    def bind_points(
        self, x: np.ndarray, y: np.ndarray, r: np.ndarray, drdx: np.ndarray
    ) -> Callable[[], None]:
        """The query of fixed arrays as one call: ``r[:], drdx[:] = query(x, y)``.

        x, y (m) are read and r (m), drdx (1) written in place at each call of the returned
        function, with the compiled kernel when it is available (one C call on pointers set
        here, which is why the arrays must stay in place: C-contiguous floats of one shape),
        else with ``query``. Points off the road count in ``out_of_range`` the same way;
        a point that is not finite raises the same ValueError.
        """
        kernel = self.kernel
        if kernel is None:

            def evaluate() -> None:
                r[:], drdx[:] = self.query(x, y)

            return evaluate
        bound = kernel.bind(x, y, r, drdx)  # the closure keeps it (and its struct) alive
        call, arg = bound.call, bound.arg

        def evaluate_compiled() -> None:
            n = call(arg)
            if n:
                if n < 0:
                    check_points(*bound.arrays[:2])  # raises, naming the point
                self.out_of_range += n

        return evaluate_compiled

    def __getstate__(self) -> dict:
        # a copy or pickle rebuilds its kernel on first use (ctypes pointers do not travel)
        state = self.__dict__.copy()
        state["_kernel"] = None
        return state

    def track(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Grid x (m), elevation r (m) and slope (1) of the track called ``name``."""
        if name not in self.track_names:
            raise ValueError(f"Road: track {name!r} is not one of {self.track_names}")
        i = self.track_names.index(name)
        return self.x_grid, self.r[i], self.s[i]


def check_points(x: np.ndarray, y: np.ndarray) -> None:
    """ValueError unless the query points x, y (m) have one shape and are finite; the error
    names the first bad point (1-based, as the FMU's point[k])."""
    if x.shape != y.shape:
        raise ValueError(f"Road: x has shape {x.shape} but y has shape {y.shape}")
    if not math.isfinite(float(x.sum()) + float(y.sum())):
        bad = np.flatnonzero(~(np.isfinite(x) & np.isfinite(y)))[0]
        raise ValueError(
            f"Road: point[{bad + 1}] has x = {float(x.flat[bad])!r}, "
            f"y = {float(y.flat[bad])!r} m: not finite"
        )


def deterioration_from_params(
    iri0: float, eta: float, snc: float, esal0: float, form: int | str
) -> Deterioration:
    """A ``Deterioration`` from FMU-style parameters; ``form`` 1 = paper, 2 = hdm (or name)."""
    if isinstance(form, str):
        name = form
    else:
        if form not in (1, 2):
            raise ValueError(
                f"Road: deterioration_form = {form!r} must be 1 (paper eq. 24) or 2 (HDM)"
            )
        name = FORMS[form - 1]
    return Deterioration(iri0=iri0, eta=eta, snc=snc, esal0=esal0, form=name)
