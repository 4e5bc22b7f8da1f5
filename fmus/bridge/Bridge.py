"""FMU adapter of fmus/bridge/model.py: the bridge deck under K moving contact loads.

Structural parameters (resources/structure.json, fixed at build): ``n_slots`` (K contact slots,
default 16) and ``spans`` (list of span lengths in m, default the paper's 55+70+90+80+55 m),
which set how many slot, span and support variables exist. Everything else is a parameter read
at initialisation; the variables are listed in docs/bridge.md.

Inputs are held over a communication step and applied as the loads at its end (the modal
force goes linearly from the previous loads to these, and the step is exact for it): with
Gauss-Seidel ordering the vehicles first, or with input extrapolation, there is no lag; with
plain held inputs the loads lag by one step. Slot outputs are read at the current slot
positions, and only when a master asks for them (after each step or change of x, y): a direct
feed-through of position only, the loads act through ``do_step``. The span and support
outputs come with every step.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from pythonfmu.enums import Fmi2Status

from fmus.bridge.model import BridgeModel
from fmus.bridge.params import FIVE_SPAN_SECTION, FIVE_SPAN_SPANS, BridgeParams
from fmus.common.slave import VbiSlave

DEFAULT_SLOTS = 16


class Bridge(VbiSlave):
    """Spine-beam bridge deck: modal dynamics with a static correction, K contact slots."""

    description = (
        "Bridge deck (3D spine beam, modal superposition + static correction, exact modal "
        "step) under moving contact loads; mid-span, static and reaction outputs"
    )
    author = "vbi-cosim"
    state_attributes = ("bridge_state",)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        n = int(self.structure.get("n_slots", DEFAULT_SLOTS))
        spans = self.structure.get("spans", list(FIVE_SPAN_SPANS))
        if not isinstance(spans, list | tuple) or not spans:
            raise ValueError(f"Bridge: structure 'spans' = {spans!r} must be a list of lengths")
        self.spans = tuple(float(s) for s in spans)
        n_spans, n_sup = len(self.spans), len(self.spans) + 1
        self.model: BridgeModel | None = None
        # until initialisation ends (a master may read outputs before), nothing to read
        self._read: Callable[[], None] = lambda: None
        self._step: Callable[[float], None] | None = None

        sec = FIVE_SPAN_SECTION
        self.add_parameter("E", sec["E"], "Young's modulus of the deck", "Pa")
        self.add_parameter("G", sec["G"], "Shear modulus of the deck", "Pa")
        self.add_parameter("A", sec["A"], "Section area (axial stiffness, rotary inertia)", "m2")
        self.add_parameter("Iy", sec["Iy"], "Second moment for vertical bending (about y)", "m4")
        self.add_parameter("Iz", sec["Iz"], "Second moment for lateral bending (about z)", "m4")
        self.add_parameter("J", sec["J"], "St Venant torsion constant", "m4")
        self.add_parameter("m", sec["m"], "Mass per length, structure and superimposed", "kg/m")
        self.add_parameter(
            "Im", sec["Im"], "Torsional mass moment of inertia per length", "kg.m2/m"
        )
        self.add_parameter("rotary_inertia", True, "Include rotary inertia of bending", type_=bool)
        self.add_parameter("element_size", 2.0, "Largest FE element length", "m")
        self.add_parameter(
            "supports",
            "",
            "Restraint codes per support from x=0, comma-separated, letters x y z t or '-' "
            "(empty: yzt everywhere, x at the support nearest mid-bridge)",
            type_=str,
        )
        self.add_parameter("damping", "modal", "Damping model: modal or rayleigh", type_=str)
        self.add_parameter("zeta", 0.02, "Damping ratio (modal, or at the Rayleigh anchors)", "1")
        self.add_parameter("rayleigh_f1", 0.0, "Rayleigh anchor 1 (0: lowest kept mode)", "Hz")
        self.add_parameter("rayleigh_f2", 0.0, "Rayleigh anchor 2 (0: highest kept mode)", "Hz")
        self.add_parameter("f_cut", 30.0, "Keep the modes below this frequency (0: no limit)", "Hz")
        self.add_parameter(
            "n_modes_max", 0, "Keep at most this many modes (0: no limit)", type_=int
        )
        self.add_parameter(
            "modal_csv",
            "",
            "Imported modal data (CSV, docs/bridge.md) instead of the FE model; empty: FE model",
            type_=str,
        )
        self.add_parameter(
            "start_static", False, "Start in static equilibrium under the initial loads", type_=bool
        )

        # the slot inputs are the rows of one array, the loads the physics steps in one piece
        self.loads = np.zeros((4, n))
        self.x = self.add_input_array(
            "slot[{}].x", n, "m", "Contact point along the deck", storage=self.loads[0]
        )
        self.y = self.add_input_array(
            "slot[{}].y", n, "m", "Contact point lateral, +left", storage=self.loads[1]
        )
        self.Fz = self.add_input_array(
            "slot[{}].Fz", n, "N", "Contact force on deck, +down", storage=self.loads[2]
        )
        self.Fy = self.add_input_array(
            "slot[{}].Fy", n, "N", "Lateral contact force on deck, +y", storage=self.loads[3]
        )
        # the slot outputs too: a master reading all of them moves one slice
        self.deck = np.zeros((4, n))
        pos = ["x", "y"]
        self.w = self.add_output_array(
            "slot[{}].w", n, "m", "Deck vertical displacement at the contact, +up",
            depends_on=pos, storage=self.deck[0],
        )  # fmt: skip
        self.dwdt = self.add_output_array(
            "slot[{}].dwdt", n, "m/s", "Partial time derivative of w at fixed x",
            depends_on=pos, storage=self.deck[1],
        )  # fmt: skip
        self.dwdx = self.add_output_array(
            "slot[{}].dwdx", n, "1", "Slope dw/dx of the deck at the contact",
            depends_on=pos, storage=self.deck[2],
        )  # fmt: skip
        self.v = self.add_output_array(
            "slot[{}].v", n, "m", "Deck lateral displacement at the contact, +y",
            depends_on=pos, storage=self.deck[3],
        )  # fmt: skip
        self.lazy_outputs([self.w, self.dwdt, self.dwdx, self.v], self._read_slots)
        self.w_mid = self.add_output_array("span[{}].w_mid", n_spans, "m", "Mid-span vertical")
        self.v_mid = self.add_output_array("span[{}].v_mid", n_spans, "m", "Mid-span lateral")
        self.a_mid = self.add_output_array(
            "span[{}].a_mid", n_spans, "m/s2", "Mid-span vertical acceleration"
        )
        self.w_mid_static = self.add_output_array(
            "span[{}].w_mid_static", n_spans, "m", "Mid-span vertical under the loads, static"
        )
        self.Rz = self.add_output_array("support[{}].Rz", n_sup, "N", "Reaction on deck, +up")
        self.add_scalar("f1_vertical", "output", 0.0, "First vertical frequency", "Hz")
        self.add_scalar("f1_lateral", "output", 0.0, "First lateral frequency", "Hz")
        self.add_scalar("f1_torsional", "output", 0.0, "First torsional frequency", "Hz")
        self.add_scalar("n_modes", "output", 0, "Number of modes kept", type_=int)

    # ------------------------------------------------------------------ physics
    def _params(self) -> BridgeParams:
        return BridgeParams(
            spans=self.spans,
            E=self.E,
            G=self.G,
            A=self.A,
            Iy=self.Iy,
            Iz=self.Iz,
            J=self.J,
            m=self.m,
            Im=self.Im,
            rotary_inertia=self.rotary_inertia,
            element_size=self.element_size,
            supports=self.supports,
            damping=self.damping.strip().lower(),
            zeta=self.zeta,
            rayleigh_f1=self.rayleigh_f1,
            rayleigh_f2=self.rayleigh_f2,
            f_cut=self.f_cut,
            n_modes_max=self.n_modes_max,
        )

    def _modal_csv_path(self) -> Path:
        path = Path(self.modal_csv)
        if not path.is_absolute() and not path.is_file() and self.resources:
            path = Path(self.resources) / path  # a CSV shipped inside the FMU
        return path

    def initialize(self) -> None:
        params = self._params()
        if self.modal_csv.strip():
            self.model = BridgeModel.from_modal_csv(str(self._modal_csv_path()), params)
        else:
            self.model = BridgeModel.from_params(params)
        model = self.model
        model.use_outputs(self.w_mid, self.v_mid, self.a_mid, self.w_mid_static, self.Rz)
        # the step and the slot read, bound to this FMU's arrays (one C call each)
        self._step, self._read = model.bind(
            self.loads, (self.x, self.y, self.w, self.dwdt, self.dwdx, self.v)
        )
        model.reset(self.x, self.y, self.Fz, self.Fy, static=self.start_static)
        modes = model.modes
        self.f1_vertical = modes.first("vertical")
        self.f1_lateral = modes.first("lateral")
        self.f1_torsional = modes.first("torsional")
        self.n_modes = len(modes.freq_hz)
        if model.kernel is None:
            self.log(f"Bridge: the numpy step runs: {model.kernel_reason}", Fmi2Status.ok)

    def _read_slots(self) -> None:
        self._read()

    def advance(self, current_time: float, step_size: float) -> None:
        self._step(step_size)

    # ------------------------------------------------------------------ FMU state
    @property
    def bridge_state(self) -> dict[str, Any] | None:
        """The physics' dynamic state, saved and restored by get/set FMU state."""
        return None if self.model is None else self.model.get_state()

    @bridge_state.setter
    def bridge_state(self, state: dict[str, Any] | None) -> None:
        if state is not None and self.model is not None:
            self.model.set_state(state)
