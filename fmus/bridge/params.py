"""Bridge parameters: the deck's spans, section, supports, damping and mode cut-off, checked.

Owns ``BridgeParams`` (every number that defines a bridge model, with its checks), the assumed
section of the paper's five-span bridge, and the DOF vocabulary the other bridge modules share:
node DOFs (u, v, w, theta_x, theta_y, theta_z), restraint letters, kinds of mode. Axes and
signs follow docs/conventions.md: x along the deck (0 at the first abutment), y to the left,
z up; rotations right-handed, so theta_y = -dw/dx and theta_z = +dv/dx.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

COMPONENT = "Bridge"
NDOF_NODE = 6
U, V, W, TX, TY, TZ = range(NDOF_NODE)
#: restraint letters of a support code and the node DOF each one fixes
RESTRAINT_DOF = {"x": U, "y": V, "z": W, "t": TX}
FREE_SUPPORT = "-"
KINDS = ("axial", "lateral", "vertical", "torsional")

FIVE_SPAN_SPANS = (55.0, 70.0, 90.0, 80.0, 55.0)
#: Section and mass of the assumed 1980 box girder: ``section.five_span_box()`` rounded to
#: 6 significant digits (tests/unit/test_bridge_params.py checks the two agree).
FIVE_SPAN_SECTION = {
    "E": 3.25e10,
    "G": 1.3e10,
    "A": 6.79,
    "Iy": 13.0645,
    "Iz": 46.8652,
    "J": 23.3426,
    "m": 21374.0,
    "Im": 217724.0,
}


@dataclass(frozen=True)
class BridgeParams:
    """Everything that defines the bridge model; defaults are the paper's 5-span bridge.

    Parameters
    ----------
    spans : tuple of float
        Span lengths from the first abutment, m.
    E, G : float
        Young's and shear moduli, Pa.
    A : float
        Section area (axial stiffness EA; rotary inertia radius sqrt(I/A)), m^2.
    Iy, Iz : float
        Second moments for vertical bending (about y) and lateral bending (about z), m^4.
    J : float
        St Venant torsion constant, m^4.
    m : float
        Mass per unit length, kg/m (structure and superimposed mass).
    Im : float
        Torsional mass moment of inertia per unit length about the x axis, kg*m^2/m.
    rotary_inertia : bool
        Include the rotary inertia of bending, m*I/A per unit length.
    element_size : float
        Largest element length, m; each span gets an even number of equal elements, so that
        every mid-span is a node.
    supports : str
        Comma-separated restraint codes, one per support from x = 0: letters ``x`` (longitudinal),
        ``y`` (lateral), ``z`` (vertical), ``t`` (torsion), or ``-`` for none. Empty: ``yzt``
        everywhere plus ``x`` at the support nearest the middle of the bridge.
    damping : str
        ``"modal"`` (ratio ``zeta`` in every mode) or ``"rayleigh"`` (C = a0 M + a1 K with
        ratio ``zeta`` at ``rayleigh_f1`` and ``rayleigh_f2``).
    zeta : float
        Damping ratio, 1 (default 0.02, see docs/bridge.md).
    rayleigh_f1, rayleigh_f2 : float
        Rayleigh anchor frequencies, Hz; 0 means the lowest / highest kept mode.
    f_cut : float
        Keep the modes below this frequency, Hz (0: no frequency limit).
    n_modes_max : int
        Keep at most this many modes (0: no count limit).
    static_correction : bool
        Add the mode-acceleration correction (FE model only). Off, the response is the
        truncated modal sum (for studying the truncation error).
    """

    spans: tuple[float, ...] = FIVE_SPAN_SPANS
    E: float = FIVE_SPAN_SECTION["E"]
    G: float = FIVE_SPAN_SECTION["G"]
    A: float = FIVE_SPAN_SECTION["A"]
    Iy: float = FIVE_SPAN_SECTION["Iy"]
    Iz: float = FIVE_SPAN_SECTION["Iz"]
    J: float = FIVE_SPAN_SECTION["J"]
    m: float = FIVE_SPAN_SECTION["m"]
    Im: float = FIVE_SPAN_SECTION["Im"]
    rotary_inertia: bool = True
    element_size: float = 2.0
    supports: str = ""
    damping: str = "modal"
    zeta: float = 0.02
    rayleigh_f1: float = 0.0
    rayleigh_f2: float = 0.0
    f_cut: float = 30.0
    n_modes_max: int = 0
    static_correction: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "spans", tuple(float(s) for s in np.atleast_1d(self.spans)))
        for name, value in vars(self).items():  # numpy scalars print as np.float64(...)
            if isinstance(value, np.floating | np.integer | np.bool_):
                object.__setattr__(self, name, value.item())

    @property
    def length(self) -> float:
        """Total deck length, m."""
        return float(sum(self.spans))

    @property
    def support_x(self) -> np.ndarray:
        """Positions of the supports (abutments and piers), m."""
        return np.concatenate([[0.0], np.cumsum(self.spans)])

    def support_codes(self) -> list[str]:
        """The restraint code of every support, defaults filled in."""
        n_sup = len(self.spans) + 1
        if not self.supports.strip():
            middle = int(np.argmin(np.abs(self.support_x - self.length / 2)))
            return ["xyzt" if s == middle else "yzt" for s in range(n_sup)]
        return [c.strip().lower() for c in self.supports.split(",")]

    def check(self) -> None:
        """Raise ValueError naming the first bad parameter."""
        if len(self.spans) == 0:
            raise ValueError(f"{COMPONENT}: spans is empty; give at least one span length (m)")
        for j, s in enumerate(self.spans):
            if not (math.isfinite(s) and s > 0):
                raise ValueError(f"{COMPONENT}: span {j + 1} length = {s!r} m must be > 0")
        units = {"E": "Pa", "G": "Pa", "A": "m2", "Iy": "m4", "Iz": "m4", "J": "m4",
                 "m": "kg/m", "Im": "kg.m2/m", "element_size": "m"}  # fmt: skip
        for name, unit in units.items():
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{COMPONENT}: parameter {name} = {value!r} {unit} must be > 0")
        if not (math.isfinite(self.zeta) and 0 <= self.zeta < 1):
            raise ValueError(f"{COMPONENT}: parameter zeta = {self.zeta!r} must be in [0, 1)")
        if self.damping not in ("modal", "rayleigh"):
            raise ValueError(
                f"{COMPONENT}: parameter damping = {self.damping!r} must be 'modal' or 'rayleigh'"
            )
        for name in ("rayleigh_f1", "rayleigh_f2", "f_cut"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{COMPONENT}: parameter {name} = {value!r} Hz must be >= 0")
        if self.n_modes_max < 0:
            raise ValueError(f"{COMPONENT}: parameter n_modes_max = {self.n_modes_max} is < 0")
        if self.f_cut == 0 and self.n_modes_max == 0:
            raise ValueError(f"{COMPONENT}: f_cut = 0 and n_modes_max = 0 keep every mode; set one")
        codes = self.support_codes()
        if len(codes) != len(self.spans) + 1:
            raise ValueError(
                f"{COMPONENT}: parameter supports = {self.supports!r} has {len(codes)} codes, "
                f"expected {len(self.spans) + 1} (one per support of {len(self.spans)} spans)"
            )
        for s, code in enumerate(codes):
            bad = set(code) - set(RESTRAINT_DOF) - {FREE_SUPPORT}
            if bad or not code:
                raise ValueError(
                    f"{COMPONENT}: support {s + 1} code {code!r} in supports = {self.supports!r} "
                    f"is unknown; use letters x, y, z, t or '-'"
                )
        if not any("x" in c for c in codes):
            raise ValueError(
                f"{COMPONENT}: supports = {self.supports!r} fix no support longitudinally "
                "('x'); the deck would slide"
            )


def check_finite_inputs(loads: np.ndarray) -> None:
    """Raise ValueError naming the first slot input (x, y, Fz, Fy) that is not finite."""
    for row, name in enumerate(("x", "y", "Fz", "Fy")):
        bad = np.flatnonzero(~np.isfinite(loads[row]))
        if bad.size:
            k = int(bad[0])
            raise ValueError(
                f"{COMPONENT}: input slot[{k + 1}].{name} = {float(loads[row, k])} is not finite"
            )
