"""The domain's vocabulary: what the rest of ``orchestrator.studies`` calls things, said once.

- the parameter sets (``ssp/params/<name>.ssv``, read by ``ssv(name)``);
- the components' FMU adapters (``BRIDGE``, ``ROAD``, ``TRAFFIC``, ``WHEELLOADS``) and the
  vehicle models' (``ADAPTERS``) with their wheels (``WHEELS``; a moving load has one per axle);
- the traffic's vehicle types 1 heavy, 2 light, 3 car (``TYPE_NAMES``, as the WheelLoads FMU
  names them): the model and parameter set each type runs as (``TYPES``), the type a listed
  vehicle of a model counts as (``TYPE_OF_MODEL``), the Traffic FMU's slot counts per type
  (``SLOT_KEYS``) and the named traffic scenarios (``SCENARIOS``, their occupancies from
  ``ssp/params/traffic_<name>.ssv``);
- the study bridge: its spans (``FIVE_SPANS``, the bridge model's default structure) and its
  first vertical frequency (``bridge_first_vertical_frequency``, from the bridge model).

Names the physics defines for its FMUs (type names, spans) are taken from it, not repeated.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from fmus.bridge.model import BridgeModel
from fmus.bridge.params import FIVE_SPAN_SPANS
from fmus.wheelloads.fleet import TYPE_NAMES
from orchestrator.paths import SSP_DIR
from orchestrator.ssp import read_ssv

PARAMS_DIR = SSP_DIR / "params"
VERIFICATION_DIR = SSP_DIR / "verification"


def ssv(name: str) -> dict[str, Any]:
    """The parameters of ``ssp/params/<name>.ssv``."""
    return read_ssv(PARAMS_DIR / f"{name}.ssv")


BRIDGE = "fmus/bridge/Bridge.py"
ROAD = "fmus/road/Road.py"
TRAFFIC = "fmus/traffic/Traffic.py"
WHEELLOADS = "fmus/wheelloads/WheelLoads.py"
ADAPTERS = {
    "moving_load": "fmus/vehicles/MovingLoad.py",
    "quarter_car": "fmus/vehicles/QuarterCar.py",
    "truck18": "fmus/vehicles/Truck18.py",
}
WHEELS = {"quarter_car": 1, "truck18": 4}


class VehicleType(NamedTuple):
    """How a traffic vehicle type runs: its model (``ADAPTERS``) and its parameter set."""

    model: str
    parameters: str


TYPES = {
    1: VehicleType("truck18", "truck18"),
    2: VehicleType("quarter_car", "light_truck"),
    3: VehicleType("quarter_car", "sedan"),
}
#: the traffic type a listed vehicle of a model is, unless it says
TYPE_OF_MODEL = {"truck18": 1, "moving_load": 1, "quarter_car": 2}
SLOT_KEYS = tuple(f"n_slots_{TYPE_NAMES[t]}" for t in TYPES)
SCENARIOS = {name: ssv(f"traffic_{name}")["occupancy"] for name in ("smooth", "median", "busy")}
FIVE_SPANS = tuple(float(s) for s in FIVE_SPAN_SPANS)


def vehicle_parameters(vtype: int) -> dict[str, Any]:
    """The parameter set of a traffic vehicle type (a fresh dict: callers may change it)."""
    return ssv(TYPES[vtype].parameters)


def bridge_first_vertical_frequency() -> float:
    """f1 (Hz) of the default bridge model (``fmus.bridge.model``), its first vertical mode."""
    return float(BridgeModel.from_params().modes.first("vertical"))
