"""QuarterCar3: the quarter car of fmus/vehicles/quarter_car.py as an FMI 3.0 co-simulation FMU.

Built with pythonfmu3 (``build_quarter_car_fmi3``), not with ``vbi build``: the file name is
lower case on purpose, so that ``orchestrator.build.fmu_sources`` (FMI 2.0, pythonfmu) does not
pick it up. It exists to prove that FMI 3.0 FMUs run in our master next to FMI 2.0 ones; the
FMI 2.0 QuarterCar (fmus/vehicles/QuarterCar.py) stays the one the studies use.

Interface (docs/conventions.md, the same names as the FMI 2.0 vehicles): inputs x, v, y (m, m/s,
m), active (Boolean), wheel[1].road_r, .road_drdx, .deck_w, .deck_dwdt, .deck_dwdx, .deck_v;
outputs wheel[1].x, .y (m), .Fz, .Fy, .Fx (N, Fz + down on the deck); parameters ms, mu (kg),
ks, kt (N/m), cs, ct (N.s/m) with the paper's sedan (table 4) as defaults. Inputs are held as
set over a step (first-order hold of the surface height through its rate, as the physics
does); activation puts the car on its quasi-static path, as QuarterCarModel.activate does, with
the FMI 2.0 vehicles' timing (docs/vehicles.md, "Activation"): placed again on every read until
its first step, and, when activated during the run, a first step that only places it, so that
it starts on the road of its new place.
"""

from __future__ import annotations

import copy
import shutil
import tempfile
from pathlib import Path

from pythonfmu3 import (
    Boolean,
    Float64,
    Fmi3Causality,
    Fmi3Initial,
    Fmi3Slave,
    Fmi3Status,
    Fmi3Variability,
    Unit,
)

# inside the FMU the physics sits under resources/fmus/vehicles (a copy, see the builder)
from fmus.vehicles.activation import Activation
from fmus.vehicles.contact import MOTION_INPUTS, SURFACE_INPUTS, WHEEL_OUTPUTS, VehicleInputs
from fmus.vehicles.quarter_car import PARAMETERS, QuarterCarModel, QuarterCarParams

#: the FMI 2.0 vehicles' interface for one wheel: name: (unit, description)
INPUTS = {**MOTION_INPUTS, **{f"wheel[1].{name}": v for name, v in SURFACE_INPUTS.items()}}
OUTPUTS = {f"wheel[1].{name}": v for name, v in WHEEL_OUTPUTS.items()}
UNITS = {
    "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "1": {}, "N": {"kg": 1, "m": 1, "s": -2},
    "kg": {"kg": 1}, "N/m": {"kg": 1, "s": -2}, "N.s/m": {"kg": 1, "s": -1}, "s": {"s": 1},
}  # fmt: skip


class QuarterCar3(Fmi3Slave):
    """Two-mass quarter car on one point tyre with lift-off, as an FMI 3.0 FMU."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)
        self.description = "Quarter-car vehicle, FMI 3.0 (pythonfmu3) build of the FMI 2.0 one"
        self.author = "vbi-cosim"
        self.register_units([Unit(name, **dims) for name, dims in UNITS.items()])
        self.values: dict[str, float] = {}
        self.active = False
        self.model: QuarterCarModel | None = None
        self.activation = Activation()  # when the model is put on the road
        self.time = 0.0  # FMI 3.0 requires one independent variable
        self.register_variable(
            Float64("time", causality=Fmi3Causality.independent,
                    variability=Fmi3Variability.continuous, unit="s", description="Time"),
        )  # fmt: skip
        for name, (start, unit, text) in PARAMETERS.items():
            self._float(name, start, unit, text, Fmi3Causality.parameter, Fmi3Variability.fixed)
        for name, (unit, text) in INPUTS.items():
            self._float(name, 0.0, unit, text, Fmi3Causality.input, Fmi3Variability.continuous)
        for name, (unit, text) in OUTPUTS.items():
            self._float(name, 0.0, unit, text, Fmi3Causality.output, Fmi3Variability.continuous,
                        Fmi3Initial.exact)  # fmt: skip
        self.register_variable(
            Boolean("active", causality=Fmi3Causality.input, variability=Fmi3Variability.discrete,
                    start=False, description="On the road (else zero loads)",
                    getter=lambda: self.active, setter=self._set_active),
        )  # fmt: skip

    def _float(self, name, start, unit, text, causality, variability, initial=None) -> None:  # noqa: ANN001
        self.values[name] = float(start)

        def setter(v: float) -> None:
            self.values[name] = float(v)

        getter = (lambda: self._output(name)) if name in OUTPUTS else (lambda: self.values[name])
        self.register_variable(
            Float64(name, start=float(start), unit=unit, causality=causality,
                    variability=variability, initial=initial, description=text,
                    getter=getter, setter=setter),
        )  # fmt: skip

    def _set_active(self, value: bool) -> None:
        self.active = bool(value)

    def _inputs(self) -> VehicleInputs:
        import numpy as np

        w = {k: np.array([self.values[f"wheel[1].{k}"]]) for k in SURFACE_INPUTS}
        return VehicleInputs(self.values["x"], self.values["v"], self.values["y"], **w)

    def _sync(self, inputs: VehicleInputs) -> None:
        if self.model is None:
            return
        self.activation.sync(self.active, self.model, lambda: inputs, "QuarterCar3")

    def _output(self, name: str) -> float:
        if name == "wheel[1].x":
            return self.values["x"]
        if name == "wheel[1].y":
            return self.values["y"]
        if self.model is None or name != "wheel[1].Fz":
            return 0.0
        inputs = self._inputs()
        self._sync(inputs)
        return float(self.model.contact_forces(inputs)[0][0])

    def exit_initialization_mode(self) -> Fmi3Status:
        try:
            params = QuarterCarParams(**{k: self.values[k] for k in PARAMETERS})
            self.model = QuarterCarModel(params, component=f"QuarterCar3 '{self.instance_name}'")
        except ValueError as exc:
            self.log(str(exc), Fmi3Status.error, "logStatusError")
            return Fmi3Status.error
        return Fmi3Status.ok

    def do_step(self, current_time: float, step_size: float) -> bool:
        inputs = self._inputs()
        try:
            self._sync(inputs)
            if self.activation.integrates() and self.model.active:
                inputs.check("QuarterCar3")
                self.model.step(step_size, inputs)
        except ValueError as exc:
            self.log(f"t={current_time:g} s: {exc}", Fmi3Status.error, "logStatusError")
            return False
        self.time = current_time + step_size
        return True

    # FMU state for a master's rollback: the physics' state besides every variable
    def _get_fmu_state(self) -> dict:
        state = {"values": dict(self.values), "active": self.active,
                 "activation": copy.deepcopy(self.activation)}  # fmt: skip
        state["model"] = None if self.model is None else self.model.get_state()
        return state

    def _set_fmu_state(self, state: dict) -> None:
        self.values = dict(state["values"])
        self.active = state["active"]
        self.activation = copy.deepcopy(state["activation"])
        if self.model is not None and state["model"] is not None:
            self.model.set_state(state["model"])


def build_quarter_car_fmi3(out_dir: str | Path) -> Path:
    """Build QuarterCar3.fmu into ``out_dir`` with pythonfmu3, carrying fmus/vehicles' physics."""
    from pythonfmu3 import FmuBuilder

    here = Path(__file__).resolve()
    vehicles = here.parents[1] / "vehicles"
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="vbi_fmi3_") as tmp:
        stage = Path(tmp) / "fmus" / "vehicles"
        stage.mkdir(parents=True)
        for name in ("activation.py", "contact.py", "quarter_car.py"):
            shutil.copy2(vehicles / name, stage / name)
        (Path(tmp) / "requirements.txt").write_text("numpy\nscipy\n")
        return FmuBuilder.build_FMU(
            here, dest=out_dir, project_files=[Path(tmp) / "fmus", Path(tmp) / "requirements.txt"],
            canGetAndSetFMUState=True,
        )  # fmt: skip
