"""FMU adapter of fmus/vehicles/quarter_car.py: the paper's sedans and light trucks (table 4).

Parameter sets ship as ssp/params/sedan.ssv, light_truck.ssv and yang_yau_sprung_mass.ssv;
the defaults are the sedan's. Variables and their meaning: docs/vehicles.md.
"""

from __future__ import annotations

from fmus.vehicles.contact import VehicleInputs
from fmus.vehicles.quarter_car import PARAMETERS, QuarterCarModel, QuarterCarParams
from fmus.vehicles.vehicle_slave import VehicleSlave


class QuarterCar(VehicleSlave):
    """Two-mass quarter car on one point tyre with lift-off, integrated exactly per step."""

    description = "Quarter-car vehicle (sprung and unsprung mass) for vehicle-bridge interaction"
    author = "vbi-cosim"

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)
        self.declare_parameters(PARAMETERS)
        self.declare_interface(1, n_extra=4)  # the qc_outputs of quarter_car_kernel.c
        self.extra = self._out[5:]  # body_z, body_az, susp_ext, tyre_comp
        self.add_scalar("body_z", "output", 0.0, "Body displacement from static, + up", "m",
                        storage=self.output_storage())  # fmt: skip
        self.add_scalar("body_az", "output", 0.0, "Body vertical acceleration, + up", "m/s2",
                        storage=self.output_storage())  # fmt: skip
        self.add_scalar(
            "susp_ext", "output", 0.0, "Suspension extension from static (+ body rises)", "m",
            storage=self.output_storage(),
        )  # fmt: skip
        self.add_scalar(
            "tyre_comp", "output", 0.0, "Total tyre compression (< 0: wheel in the air)", "m",
            depends_on=["road_r", "deck_w", "x", "v"], storage=self.output_storage(),
        )  # fmt: skip

    def make_model(self) -> QuarterCarModel:
        params = QuarterCarParams(**{name: float(getattr(self, name)) for name in PARAMETERS})
        return QuarterCarModel(params, component="QuarterCar", compiled=self.compiled())

    def extra_outputs(self, inputs: VehicleInputs) -> None:
        m = self.model
        self.extra[0] = m.state[0]
        self.extra[1] = m.body_acceleration()
        self.extra[2] = m.suspension_deflection()
        self.extra[3] = m.tyre_compression(inputs) if m.active else m.t0 / m.p.kt
