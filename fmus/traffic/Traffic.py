"""FMU adapter of fmus/traffic/model.py: stochastic two-lane traffic (or a convoy) in slots.

Structural parameters (resources/structure.json): ``n_slots_heavy``, ``n_slots_light``,
``n_slots_car``. Slots are numbered 1..N, heavy-truck slots first, then light trucks, then cars.
docs/traffic.md lists every variable with its unit and meaning.

The model writes the slot outputs straight into the slot variables' arrays (``use_outputs``),
with its compiled step (fmus/traffic/traffic_kernel.c) where it loads: a communication step is
one C call, and the statistics are copied only when the automaton has moved on. The automaton's
warm-up and steps run compiled too (fmus/traffic/ca_kernel.c) where that kernel loads.
"""

from __future__ import annotations

from pythonfmu.enums import Fmi2Status

from fmus.common.slave import VbiSlave
from fmus.traffic import ca
from fmus.traffic.model import TrafficConfig, TrafficModel

DEFAULT_SLOTS = {"n_slots_heavy": 14, "n_slots_light": 20, "n_slots_car": 30}


class Traffic(VbiSlave):
    """Two-lane NaSch traffic with next-nearest-neighbour braking, smoothed, in vehicle slots."""

    description = (
        "Stochastic two-lane cellular-automaton traffic (NaSch with next-nearest-neighbour "
        "braking) or a convoy; per slot: active, type, lane, y, x, v of one vehicle"
    )
    author = "vbi-cosim"
    state_attributes = ("traffic_state",)

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)
        n = [int(self.structure.get(k, d)) for k, d in DEFAULT_SLOTS.items()]
        for (key, _), value in zip(DEFAULT_SLOTS.items(), n, strict=True):
            if value < 0:
                raise ValueError(f"Traffic: structure {key} = {value} must be >= 0")
        self.n_slots = (n[0], n[1], n[2])
        d = TrafficConfig()
        p = self.add_parameter
        p("scenario", d.scenario, "'ca' (cellular automaton) or 'convoy'", type_=str)
        p("seed", d.seed, "Seed of the automaton's random numbers", type_=int)
        p("occupancy", d.occupancy, "Occupancy rho, read as occupancy_definition says", "1")
        p(
            "occupancy_definition",
            d.occupancy_definition,
            "'cover': rho = share of all cells covered; 'vehicles': vehicles per cell",
            type_=str,
        )
        p("cell_length", d.cell_length, "Length of one CA cell", "m")
        p("ca_dt", d.ca_dt, "Time of one CA step", "s")
        p("approach_length", d.approach_length, "CA road before the bridge", "m")
        p("bridge_length", d.bridge_length, "Bridge length (x from 0 to it)", "m")
        p("exit_length", d.exit_length, "CA road after the bridge", "m")
        p("n_lanes", d.n_lanes, "Number of lanes, 1 or 2, both in +x", type_=int)
        for k, name in enumerate(("heavy", "light", "car")):
            p(f"vmax_{name}", d.vmax[k], f"Maximum speed of {name} vehicles, cells/step", type_=int)
            p(f"length_{name}", d.lengths[k], f"Length of {name} vehicles in cells", type_=int)
            p(f"share_{name}", d.mix[k], f"Share of {name} vehicles among all vehicles", "1")
        p("p_slow", d.p_slow, "NaSch randomisation probability per step", "1")
        p("lambda1", d.lambda1, "Eq. 21 sensitivity to the vehicle ahead", "1")
        p("lambda2", d.lambda2, "Eq. 21 sensitivity to the vehicle two ahead", "1")
        p("nnn_scale", d.nnn_scale, "'ratio': kappa = lambda2/lambda1; 'absolute'", type_=str)
        p("lane_change", d.lane_change, "Allow lane changes", type_=bool)
        p("p_change", d.p_change, "Probability of a wanted and safe lane change", "1")
        p("boundary", d.boundary, "'ring' (periodic) or 'open' (arrivals at the start)", type_=str)
        p("arrival_rate", d.arrival_rate, "Open road: arrivals per second and lane", "1/s")
        p("warmup_factor", d.warmup_factor, "Warm-up steps per cell of all lanes", "1")
        p("zone_start", d.zone_start, "Start of the modelled zone (slots active)", "m")
        p("zone_end", d.zone_end, "End of the modelled zone", "m")
        p("lane_y_1", d.lane_y[0], "Lateral position of the centre of lane 1 (right)", "m")
        p("lane_y_2", d.lane_y[1], "Lateral position of the centre of lane 2", "m")
        p("lane_change_duration", d.lane_change_duration, "Time of the lateral move", "s")
        p("convoy", d.convoy, "Convoy 'type:lane:speed:x0;...' or a CSV path", type_=str)
        p("stats_window", d.stats_window, "Averaging window of the statistics outputs", "s")

        n_all = sum(self.n_slots)
        self.active = self.add_output_array(
            "slot[{}].active", n_all, None, "Slot holds a vehicle", start=False, type_=bool
        )
        self.type = self.add_output_array(
            "slot[{}].type",
            n_all,
            None,
            "Vehicle type: 1 heavy, 2 light, 3 car",
            start=3,
            type_=int,
        )
        self.lane = self.add_output_array(
            "slot[{}].lane", n_all, None, "Lane, 1 = right", start=1, type_=int
        )
        self.y = self.add_output_array("slot[{}].y", n_all, "m", "Lateral lane-centre position")
        self.x = self.add_output_array("slot[{}].x", n_all, "m", "Front-axle position on the road")
        self.v = self.add_output_array("slot[{}].v", n_all, "m/s", "Speed")
        o = self.add_scalar
        o("stats.v_mean", "output", 0.0, "Mean speed on the bridge over the window", "m/s")
        o("stats.v_std", "output", 0.0, "Standard deviation of those speeds", "m/s")
        o("stats.density", "output", 0.0, "Vehicles per metre of lane on the bridge", "1/m")
        o("stats.flow", "output", 0.0, "Vehicles per second past mid-bridge, all lanes", "1/s")
        o("stats.n_bridge", "output", 0, "Vehicles on the bridge now", type_=int)
        o("n_in_zone", "output", 0, "Vehicles in the modelled zone now", type_=int)
        self.model: TrafficModel | None = None
        self._stats_node = -1  # the CA node the statistics outputs were copied at
        self._write_slots_type()

    def _write_slots_type(self) -> None:
        h, li, _ = self.n_slots
        self.type[:h] = 1
        self.type[h : h + li] = 2
        self.type[h + li :] = 3

    def _config(self) -> TrafficConfig:
        names = [v.name for v in self.vars.values() if v.causality.name == "parameter"]
        return TrafficConfig.from_parameters({n: getattr(self, n) for n in names})

    def initialize(self) -> None:
        self._adopt(TrafficModel(self._config(), self.n_slots))
        if self.model.kernel is None:
            self.log(f"Traffic: the numpy step runs: {self.model.kernel_reason}", Fmi2Status.ok)
        if self.model.cfg.scenario == "ca" and ca.kernel_reason():
            self.log(f"Traffic: the numpy automaton runs: {ca.kernel_reason()}", Fmi2Status.ok)

    def _adopt(self, model: TrafficModel) -> None:
        """Make ``model`` this FMU's: it writes the slot outputs into the slot variables."""
        self.model = model
        model.use_outputs(self.active, self.lane, self.y, self.x, self.v)
        self._stats_node = -1
        self._publish()

    def advance(self, current_time: float, step_size: float) -> None:
        self.model.advance(current_time + step_size)  # slot outputs in place
        self._publish()

    def _publish(self) -> None:
        m = self.model
        self.n_in_zone = m.n_in_zone
        if m.K != self._stats_node:  # the statistics change once per CA step
            self._stats_node = m.K
            v_mean, v_std, density, flow, n_bridge = m.statistics()
            self.stats_v_mean = float(v_mean)
            self.stats_v_std = float(v_std)
            self.stats_density = float(density)
            self.stats_flow = float(flow)
            self.stats_n_bridge = int(n_bridge)

    # ------------------------------------------------------------------ FMU state
    @property
    def traffic_state(self) -> TrafficModel | None:
        """The traffic model, saved (deep-copied) and restored by get/set FMU state."""
        return self.model

    @traffic_state.setter
    def traffic_state(self, model: TrafficModel | None) -> None:
        # the base class passes a fresh copy of the saved model: this FMU may take it
        if model is None:
            self.model = None
        else:
            self._adopt(model)
