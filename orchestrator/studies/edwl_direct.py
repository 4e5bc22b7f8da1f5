"""The EDWL database's single-vehicle runs without FMI calls: the FMUs' own physics, in process.

A database run is one vehicle, the road and the bridge, fully coupled, for tens of thousands
of 1 ms steps. Through the master (``orchestrator.studies.systems.single_vehicle_system``) a step
costs two to three times its physics: the FMI calls and value copies, the Traffic FMU moving
one vehicle at constant speed, the output checks. This file runs the same case on the physics
objects that the FMU adapters build (each adapter class instantiated here and ``initialize()``
called on the same parameters and structure, so the models are the FMUs' own), stepped in the
order and with the input timing the Gauss–Seidel master gives this system (docs/master.md):

    traffic: x(t+h) = x0 + v (t+h)
    vehicle: steps t -> t+h on x(t+h) and the road and deck under its wheels at t;
             its wheel loads at t+h are those of the surface carried forward over the step
    road:    elevation and slope at the wheels' positions at t+h
    bridge:  steps t -> t+h under the wheel loads at t+h (none for a rigid-deck case: the
             deck's response stays zero)

The loads agree with the FMU run to 5e-5 of their peak, to round-off on a smooth road
(tests/system/test_edwl_direct.py). The FMU engine stays the reference, and the only choice
when a component is another tool's FMU.
"""

from __future__ import annotations

import importlib
import json
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from fmus.bridge.model import Response
from fmus.traffic.model import TrafficConfig
from fmus.vehicles.contact import VehicleInputs
from orchestrator.errors import VbiError
from orchestrator.studies.catalogue import ADAPTERS, BRIDGE, ROAD, TYPES, WHEELS
from orchestrator.studies.catalogue import vehicle_parameters as _vehicle_parameters

_CONVERT = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


def physics_of(adapter: str, parameters: dict[str, Any], structure: dict | None = None) -> Any:
    """The initialised FMU adapter ``adapter`` (e.g. ``fmus/road/Road.py``), in this process.

    Parameters are set by name as a master sets start values (converted to the variable's
    type); the structure is what the FMU's ``resources/structure.json`` would hold. The
    adapter's physics is then its ``model`` attribute.
    """
    path = Path(adapter)
    module = importlib.import_module(".".join(path.with_suffix("").parts))
    cls = getattr(module, path.stem)
    with tempfile.TemporaryDirectory(prefix="vbi_direct_") as resources:
        (Path(resources) / "structure.json").write_text(json.dumps(structure or {}))
        slave = cls(instance_name=path.stem, resources=resources)
        for name, value in parameters.items():
            vr = slave._name_to_vr.get(name)
            if vr is None:
                raise VbiError(f"{adapter}: no parameter {name!r}")
            var = slave.vars[vr]
            var.setter(_CONVERT[type(var).__name__](value))
        try:
            slave.initialize()
        except ValueError as exc:
            raise VbiError(str(exc)) from None
    return slave


def run_direct(case: Any) -> dict[str, Any]:
    """Run one ``EdwlCase`` in process; the time series its FMU run records.

    Returns
    -------
    dict
        ``x`` (n,) front-axle position, m; ``Fz``, ``Fy`` (n_wheels, n) wheel loads on the
        deck, N (+ down, + left); ``w_mid`` (n_spans, n) mid-span deflections, m; ``s_path``
        [amplitude m, wavelength m, phase rad] (zeros for a quarter car); ``steps``. Samples
        at t = 0, h, 2h, ... as a recorder of the FMU run has them.
    """
    model_name = TYPES[case.vtype][0]
    params = _vehicle_parameters(case.vtype)
    truck = model_name == "truck18"
    if truck:
        params["seed"] = int(case.tyre_seed)
    n_wheels = WHEELS[model_name]
    vehicle = physics_of(ADAPTERS[model_name], params).model
    road = None
    if not case.smooth:
        road = physics_of(ROAD, json.loads(case.road), {"n_points": n_wheels}).model
    bridge = None  # a rigid deck
    if not case.rigid_deck:
        bridge_structure = {"n_slots": n_wheels, "spans": list(case.spans)}
        bridge = physics_of(BRIDGE, json.loads(case.bridge), bridge_structure).model

    h, v = case.step, case.speed
    x0 = -case.approach
    n_steps = int(round(case.stop_time / h))  # as the master counts them
    lane_y = TrafficConfig().lane_y[case.lane - 1]
    zeros = np.zeros(n_wheels)

    def surface(xs: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (zeros.copy(), zeros.copy()) if road is None else road.query(xs, ys)

    # t = 0, the master's initial exchange: the vehicle placed on the road under its wheels
    # (twice: its wheel positions depend on its state), the bridge unloaded at rest (the
    # vehicle starts on the approach road)
    inputs = VehicleInputs.flat(n_wheels, x0, v, lane_y)
    for _ in range(2):
        inputs.road_r, inputs.road_drdx = surface(*vehicle.contact_points(inputs))
        vehicle.activate(inputs)
    xs, ys = vehicle.contact_points(inputs)
    road_r, road_drdx = surface(xs, ys)
    inputs = VehicleInputs(x0, v, lane_y, road_r, road_drdx, *(zeros.copy() for _ in range(4)))
    fz, fy, _ = vehicle.contact_forces(inputs)
    n_spans = len(case.spans)
    if bridge is None:
        deck = Response(*(zeros.copy() for _ in range(4)), *(np.zeros(n_spans) for _ in range(4)),
                        Rz=np.zeros(0))  # fmt: skip
    else:
        deck = bridge.evaluate(xs, ys)

    out_x = np.empty(n_steps + 1)
    out_fz, out_fy = np.empty((n_wheels, n_steps + 1)), np.empty((n_wheels, n_steps + 1))
    out_w = np.empty((n_spans, n_steps + 1))
    out_x[0], out_fz[:, 0], out_fy[:, 0], out_w[:, 0] = x0, fz, fy, deck.w_mid
    for k in range(1, n_steps + 1):
        x = x0 + v * (k * h)
        inputs = VehicleInputs(
            x, v, lane_y, road_r, road_drdx, deck.w, deck.dwdt, deck.dwdx, deck.v
        )
        inputs.check(model_name)
        if k == 1:
            # the vehicle FMU places itself again on its first step's inputs, as a master
            # that steps the traffic first gives them (VehicleSlave._sync_activation)
            vehicle.activate(inputs)
        vehicle.step(h, inputs)
        # what the vehicle FMU outputs after its step: inputs held to first order over it
        held = VehicleInputs(
            x, v, lane_y, road_r + v * road_drdx * h, road_drdx,
            deck.w + (deck.dwdt + v * deck.dwdx) * h, deck.dwdt, deck.dwdx, deck.v,
        )  # fmt: skip
        xs, ys = vehicle.contact_points(held)
        fz, fy, _ = vehicle.contact_forces(held)
        road_r, road_drdx = surface(xs, ys)
        if bridge is not None:
            deck = bridge.step(xs, ys, fz, fy, h)
        out_x[k], out_fz[:, k], out_fy[:, k], out_w[:, k] = x, fz, fy, deck.w_mid
    if not (np.all(np.isfinite(out_fz)) and math.isfinite(float(out_w.sum()))):
        raise VbiError(f"EDWL case {case.case_id}: the direct run gave non-finite loads")
    s_path = [0.0, 0.0, 0.0]
    if truck:
        s_path = [vehicle.s_amplitude, vehicle.s_wavelength, vehicle.s_phase]
    return {
        "x": out_x, "Fz": out_fz, "Fy": out_fy, "w_mid": out_w, "s_path": s_path,
        "steps": n_steps,
    }  # fmt: skip
