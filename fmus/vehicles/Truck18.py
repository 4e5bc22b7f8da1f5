"""FMU adapter of fmus/vehicles/truck18_model.py: the paper's 18-DOF 3D truck (table 3).

Defaults are ssp/params/truck18.ssv: table 3 plus the documented values of the parameters the
paper omits (docs/vehicles.md gives every source). ``seed`` draws the "S" path (eq. 5).
"""

from __future__ import annotations

from fmus.vehicles.contact import VehicleInputs
from fmus.vehicles.truck18_model import Truck18Model, Truck18Params
from fmus.vehicles.vehicle_slave import VehicleSlave

_D = Truck18Params()
# name: (unit, description); the default comes from Truck18Params
_INFO = {
    "m_t": ("kg", "Body mass"),
    "I_roll": ("kg.m2", "Body roll inertia about x"),
    "I_pitch": ("kg.m2", "Body pitch inertia about y"),
    "I_yaw": ("kg.m2", "Body yaw inertia about z (assumed)"),
    "m_axle_front": ("kg", "Front axle mass (wheels 1, 2)"),
    "m_axle_rear": ("kg", "Rear axle mass (wheels 3, 4)"),
    "I_axle_front": ("kg.m2", "Front axle roll inertia"),
    "I_axle_rear": ("kg.m2", "Rear axle roll inertia"),
    "k_sz_front": ("N/m", "Vertical suspension stiffness per front wheel"),
    "c_sz_front": ("N.s/m", "Vertical suspension damping per front wheel"),
    "k_sz_rear": ("N/m", "Vertical suspension stiffness per rear wheel"),
    "c_sz_rear": ("N.s/m", "Vertical suspension damping per rear wheel"),
    "k_sy_front": ("N/m", "Lateral suspension stiffness per front wheel (assumed)"),
    "c_sy_front": ("N.s/m", "Lateral suspension damping per front wheel (assumed)"),
    "k_sy_rear": ("N/m", "Lateral suspension stiffness per rear wheel (assumed)"),
    "c_sy_rear": ("N.s/m", "Lateral suspension damping per rear wheel (assumed)"),
    "k_sx_front": ("N/m", "Longitudinal suspension stiffness per front wheel (assumed)"),
    "c_sx_front": ("N.s/m", "Longitudinal suspension damping per front wheel (assumed)"),
    "k_sx_rear": ("N/m", "Longitudinal suspension stiffness per rear wheel (assumed)"),
    "c_sx_rear": ("N.s/m", "Longitudinal suspension damping per rear wheel (assumed)"),
    "k_tz": ("N/m", "Tyre radial stiffness (whole patch)"),
    "c_tz": ("N.s/m", "Tyre radial damping (whole patch)"),
    "k_ty": ("N/m", "Tyre lateral stiffness (assumed)"),
    "c_ty": ("N.s/m", "Tyre lateral damping (assumed)"),
    "patch_length": ("m", "Contact patch length"),
    "patch_width": ("m", "Contact patch width (recorded, not used)"),
    "tyre_radius": ("m", "Unloaded tyre radius (assumed)"),
    "n_patch": (None, "Integration points over the patch length"),
    "l1": ("m", "Front axle ahead of the body centre of mass"),
    "l2": ("m", "Rear axle behind the body centre of mass"),
    "s1": ("m", "Front track width"),
    "s2": ("m", "Rear track width"),
    "h1": ("m", "Body centre of mass above the suspension attachment (assumed)"),
    "C_alpha_front": ("N/rad", "Cornering stiffness per front wheel (assumed)"),
    "C_alpha_rear": ("N/rad", "Cornering stiffness per rear wheel (assumed)"),
    "C_gamma_front": ("N/rad", "Camber stiffness per front wheel (assumed)"),
    "C_gamma_rear": ("N/rad", "Camber stiffness per rear wheel (assumed)"),
    "C_s_front": ("N", "Longitudinal slip stiffness per front wheel (assumed)"),
    "C_s_rear": ("N", "Longitudinal slip stiffness per rear wheel (assumed)"),
    "mu_x": ("1", "Longitudinal tyre-road friction coefficient (assumed)"),
    "mu_y": ("1", "Lateral tyre-road friction coefficient (assumed)"),
    "alpha_max": ("rad", "Slip angles are clipped to +-alpha_max"),
    "gamma_max": ("rad", "Camber angles are clipped to +-gamma_max"),
    "A_s_min": ("m", "S path amplitude, lower bound of the uniform draw"),
    "A_s_max": ("m", "S path amplitude, upper bound"),
    "l_s_min": ("m", "S path wavelength, lower bound of the uniform draw"),
    "l_s_max": ("m", "S path wavelength, upper bound"),
    "seed": (None, "Seed of the S path draw (amplitude, wavelength, phase)"),
    "v_min": ("m/s", "Slips below this speed are computed as at v_min"),
    "g": ("m/s2", "Gravitational acceleration"),
}
PARAMETERS = {name: (getattr(_D, name), *_INFO[name]) for name in Truck18Params.names()}


class Truck18(VehicleSlave):
    """18-DOF truck: body x, y, z, roll, pitch, yaw and per-wheel x, y, z."""

    description = "Three-dimensional 18-DOF truck with patch tyres and Gim tyre forces"
    author = "vbi-cosim"

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)
        self.declare_parameters(PARAMETERS)
        self.declare_interface(4, n_extra=18)  # the t18_outputs of truck18_kernel.c
        self.extra = self._out[20:30]  # body_z ... s_phase, in the order declared here
        for name, unit, text in (
            ("body_z", "m", "Body vertical displacement from static, + up"),
            ("body_y", "m", "Body lateral displacement, + left"),
            ("body_roll", "rad", "Body roll, + left side up"),
            ("body_pitch", "rad", "Body pitch, + nose down"),
            ("body_yaw", "rad", "Body yaw, + nose left"),
            ("body_az", "m/s2", "Body vertical acceleration at the centre of mass, + up"),
            ("body_ay", "m/s2", "Body lateral acceleration at the centre of mass, + left"),
            ("s_amplitude", "m", "Amplitude of the drawn S path"),
            ("s_wavelength", "m", "Wavelength of the drawn S path"),
            ("s_phase", "rad", "Phase of the drawn S path"),
        ):
            self.add_scalar(name, "output", 0.0, text, unit, storage=self.output_storage())
        self.susp_ext = self.add_output_array(
            "wheel[{}].susp_ext", 4, "m", "Vertical suspension extension from static",
            storage=self.output_storage(4),
        )  # fmt: skip
        self.contact = self.add_output_array(
            "wheel[{}].contact", 4, "1", "Fraction of the patch in contact (0: lifted off)",
            depends_on=["road_r", "road_drdx", "deck_w", "deck_dwdx", "x", "v", "active"],
            storage=self.output_storage(4),
        )  # fmt: skip

    def make_model(self) -> Truck18Model:
        values = {}
        for name in Truck18Params.names():
            value = getattr(self, name)
            values[name] = int(value) if name in ("seed", "n_patch") else float(value)
        return Truck18Model(Truck18Params(**values), component="Truck18", compiled=self.compiled())

    def extra_outputs(self, inputs: VehicleInputs) -> None:
        m = self.model
        q = m.q
        # contact_forces, called just before, left the accelerations and contact fractions
        acc = m.last_acceleration
        self.extra[:] = (q[2], q[1], q[3], q[4], q[5], acc[2], acc[1],
                         m.s_amplitude, m.s_wavelength, m.s_phase)  # fmt: skip
        self.susp_ext[:] = m.suspension_extension()
        self.contact[:] = m.last_contact
