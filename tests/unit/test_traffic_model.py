"""The traffic model behind the FMU: slots, smooth outputs, convoy, statistics, Table 1 trend."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fmus.traffic.convoy import parse_convoy
from fmus.traffic.measure import bridge_speed_statistics
from fmus.traffic.model import TrafficConfig, TrafficModel, slot_demand
from fmus.traffic.slots import SlotTable
from orchestrator.ssp import read_ssv

FAST = TrafficConfig(warmup_factor=1.0)


def run(model, t_end, dt):
    """Record slot outputs at every communication point."""
    rec = {k: [] for k in ("active", "x", "v", "lane", "y")}
    t = 0.0
    while t < t_end - 1e-12:
        t += dt
        model.advance(t)
        for k in rec:
            rec[k].append(getattr(model, k).copy())
    return {k: np.array(v) for k, v in rec.items()}


# ------------------------------------------------------------------ slot table


def test_slots_are_numbered_heavy_light_car():
    table = SlotTable((2, 3, 1))
    assert table.slot_type.tolist() == [1, 1, 2, 2, 2, 3]


def test_slot_table_keeps_lets_go_and_cools_down():
    table = SlotTable((1, 0, 1))
    vid, vt, lap = np.array([4, 7]), np.array([1, 3]), np.zeros(2, int)
    idx = table.update(vid, vt, lap, np.array([True, True]), 0.0)
    assert idx.tolist() == [0, 1]
    # vehicle 4 leaves; a new heavy vehicle 9 arrives at once: it must wait one update
    vid, vt, lap = np.array([4, 7, 9]), np.array([1, 3, 1]), np.zeros(3, int)
    with pytest.raises(ValueError, match=r"needs 2 heavy-truck slots .* n_slots_heavy = 1"):
        table.update(vid, vt, lap, np.array([False, True, True]), 1.0)
    table = SlotTable((1, 0, 1))
    table.update(np.array([4, 7]), np.array([1, 3]), np.zeros(2, int), np.array([True, True]), 0)
    idx = table.update(vid, vt, lap, np.array([False, True, False]), 1.0)
    assert idx.tolist() == [-1, 1]
    idx = table.update(vid, vt, lap, np.array([False, True, True]), 2.0)
    assert idx.tolist() == [2, 1]


def test_slot_is_let_go_on_a_new_lap():
    # on a ring whose zone is the whole road a vehicle re-enters at once: it gets another slot
    table = SlotTable((0, 0, 2))
    one = np.array([3])
    table.update(one, one, np.array([0]), np.array([True]), 0.0)
    assert table.update(one, one, np.array([1]), np.array([True]), 1.0).tolist() == [-1, 0]


def test_running_out_of_slots_says_how_many_are_needed():
    need = slot_demand(FAST, 0.0)
    cfg = replace(FAST, occupancy=0.3)
    need = slot_demand(cfg, 0.0)
    with pytest.raises(ValueError, match=rf"needs {need[2]} car slots .*n_slots_car >= {need[2]}"):
        TrafficModel(cfg, (50, 50, need[2] - 1))
    TrafficModel(cfg, (50, 50, need[2]))  # exactly enough at t = 0


def goto_demand(cfg, duration, step):
    """slot_demand written as ``goto`` at every sample, one sample after the other."""
    model = TrafficModel(cfg, (0, 0, 0), assign=False)
    most = np.zeros(3, dtype=np.int64)
    t = 0.0
    while t <= duration + 1e-9:
        veh = model.goto(t)
        for k in (1, 2, 3):
            most[k - 1] = max(most[k - 1], int(np.sum(veh["in_zone"] & (veh["type"] == k))))
        t += step
    return tuple(int(m) for m in most)


@pytest.mark.parametrize(
    "change, duration, step",
    [
        ({"occupancy": 0.15, "zone_start": -150.0, "zone_end": 360.0}, 40.0, 0.01),
        ({"occupancy": 0.3, "seed": 4, "zone_start": -1005.0, "zone_end": 1355.0}, 30.0, 0.37),
        ({"boundary": "open", "arrival_rate": 0.5, "zone_start": -400.0, "zone_end": 20.0},
         60.0, 0.013),
        ({"occupancy": 0.07, "ca_dt": 0.5}, 12.0, 0.5),  # samples on the nodes
    ],
)  # fmt: skip
def test_slot_demand_is_goto_at_every_sample(change, duration, step):
    cfg = replace(FAST, **change)
    assert slot_demand(cfg, duration, step) == goto_demand(cfg, duration, step)


def test_positions_of_an_interval_are_goto_s_to_the_bit():
    model = TrafficModel(replace(FAST, occupancy=0.3, seed=8), (0, 0, 0), assign=False)
    other = TrafficModel(replace(FAST, occupancy=0.3, seed=8), (0, 0, 0), assign=False)
    times = [k * 0.01 for k in range(1500)]
    for t in times:
        x = model.goto(t)["x"]
        other.goto(t)
        np.testing.assert_array_equal(other.positions_at([t])[:, 0], x, err_msg=f"t = {t}")
    # several times of one interval at once: the columns are the single times'
    group = [other.K * other.dt + f for f in (0.0, 0.13, 0.5, 0.999, 1.0)]
    together = other.positions_at(group)
    for j, t in enumerate(group):
        np.testing.assert_array_equal(together[:, j], other.positions_at([t])[:, 0])


def test_a_reused_warm_up_runs_no_automaton_step(monkeypatch):
    from fmus.traffic import model as traffic_model

    cfg = replace(FAST, seed=12)
    monkeypatch.setattr(traffic_model, "_WARM", {})
    TrafficModel(cfg, (20, 20, 20))
    steps = []
    run = traffic_model.ca.run

    def counted(state, params, rng, n, *args):  # ca.step is ca.run of one step
        steps.append(n)
        return run(state, params, rng, n, *args)

    monkeypatch.setattr(traffic_model.ca, "run", counted)
    TrafficModel(cfg, (20, 20, 20))
    assert steps == [1, 1, 1]  # the model's first nodes, no warm-up


# ------------------------------------------------------------------ smooth outputs, CA


@pytest.fixture(scope="module")
def busy_run():
    cfg = replace(FAST, occupancy=0.3, seed=3)
    model = TrafficModel(cfg, (30, 40, 60))
    return cfg, run(model, 40.0, 0.01)


def test_active_slots_move_continuously_with_bounded_acceleration(busy_run):
    cfg, rec = busy_run
    both = rec["active"][1:] & rec["active"][:-1]
    dx = np.diff(rec["x"], axis=0)[both]
    v = rec["v"][1:][both]
    vmax = 5 * cfg.cell_length / cfg.ca_dt
    assert dx.min() >= 0.0
    assert np.all(dx <= vmax * 0.01 + 1e-9)
    assert rec["v"].max() <= vmax + 1e-9
    acc = np.diff(rec["v"], axis=0)[both] / 0.01
    # braking is at most vmax per CA step, acceleration at most one cell/s per step
    assert acc.min() >= -vmax / cfg.ca_dt - 1e-6
    assert acc.max() <= cfg.cell_length / cfg.ca_dt**2 + 1e-6
    assert v.size > 1000


def test_a_slot_keeps_its_vehicle_while_it_crosses_the_zone(busy_run):
    cfg, rec = busy_run
    act, x = rec["active"], rec["x"]
    n_segments = 0
    for k in range(act.shape[1]):
        a = act[:, k].astype(int)
        starts = np.flatnonzero(np.diff(a) == 1) + 1
        ends = np.flatnonzero(np.diff(a) == -1) + 1
        for s in starts:
            n_segments += 1
            # a vehicle enters at the zone start (within one step's travel)
            assert x[s, k] == pytest.approx(cfg.zone_start, abs=0.5)
        for e in ends:
            assert x[e - 1, k] == pytest.approx(cfg.zone_end, abs=0.5)
            assert not act[e, k]  # one inactive point at least between two vehicles
    assert n_segments > 10


def test_lanes_and_lateral_positions(busy_run):
    cfg, rec = busy_run
    act = rec["active"]
    assert set(np.unique(rec["lane"][act])) <= {1, 2}
    y = rec["y"][act]
    assert y.min() >= cfg.lane_y[0] - 1e-9 and y.max() <= cfg.lane_y[1] + 1e-9
    both = act[1:] & act[:-1]
    assert np.abs(np.diff(rec["y"], axis=0)[both]).max() < 0.05  # no lateral jump
    settled = rec["y"][act][np.abs(rec["y"][act]) > 1.874]
    assert settled.size > 0


def _lane_of(snapshot, ids):
    j = np.searchsorted(snapshot["vid"], ids)
    jj = np.minimum(j, snapshot["vid"].size - 1)
    ok = (j < snapshot["vid"].size) & (snapshot["vid"][jj] == ids)
    return np.where(ok, snapshot["lane"][jj], -1)


def test_smooth_vehicles_do_not_overlap_in_a_lane():
    """Same-lane pairs that keep their lane over the filter window [t - dt, t + dt] stay apart
    (x is the front of the cells, the rear is x - length)."""
    cfg = replace(FAST, occupancy=0.3, seed=5)
    model = TrafficModel(cfg, (0, 0, 0), assign=False)
    lengths = np.array(cfg.lengths, float) * cfg.cell_length
    ring = cfg.n_cells * cfg.cell_length
    history, checked = [], 0
    for t in np.arange(0.0, 80.0, 0.05):
        history.append(dict(model.goto(t)))
        if len(history) < 61:
            continue
        history = history[-61:]  # t_mid - 1.5 s .. t_mid + 1.5 s
        veh = history[30]
        ids = veh["vid"]
        kept = (_lane_of(history[0], ids) == veh["lane"]) & (
            _lane_of(history[-1], ids) == veh["lane"]
        )
        for lane in (0, 1):
            m = np.flatnonzero((veh["lane"] == lane) & kept)
            X = veh["X"][m] % ring
            order = np.argsort(X)
            front = X[order]
            rear = front - lengths[veh["type"][m][order] - 1]
            gaps = rear[1:] - front[:-1]  # leader's rear minus follower's front
            checked += gaps.size
            assert gaps.size == 0 or gaps.min() >= -1e-6
    assert checked > 10000


def test_initial_outputs_are_set_and_seed_reproduces():
    a = TrafficModel(replace(FAST, seed=4), (20, 20, 20))
    b = TrafficModel(replace(FAST, seed=4), (20, 20, 20))
    c = TrafficModel(replace(FAST, seed=5), (20, 20, 20))
    assert a.active.any()
    for t in (0.5, 1.0, 7.25):
        a.advance(t)
        b.advance(t)
        c.advance(t)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.active, b.active)
    assert not np.array_equal(a.x, c.x)


def test_a_reused_warm_up_gives_the_traffic_of_a_fresh_one(monkeypatch):
    from fmus.traffic import model as traffic_model

    cfg = replace(FAST, seed=11)
    monkeypatch.setattr(traffic_model, "_WARM", {})
    fresh = TrafficModel(cfg, (20, 20, 20))  # warms up and keeps the result
    assert len(traffic_model._WARM) == 1
    fresh.advance(30.0)  # moving one model on must not move the kept state
    monkeypatch.setattr(traffic_model.ca, "step", _no_warm_up(traffic_model.ca.step, cfg))
    again = TrafficModel(cfg, (20, 20, 20))  # from the kept state: no warm-up steps run
    monkeypatch.undo()
    monkeypatch.setattr(traffic_model, "_WARM", {})
    reference = TrafficModel(cfg, (20, 20, 20))  # warmed up anew, nothing kept
    for t in (0.5, 3.0, 12.25, 30.0):
        again.advance(t)
        reference.advance(t)
        assert np.array_equal(again.x, reference.x) and np.array_equal(again.v, reference.v)
        assert np.array_equal(again.active, reference.active)


def _no_warm_up(step, cfg):
    """``ca.step`` that fails when called as often as a warm-up needs."""
    calls = {"n": 0}

    def counted(*args):
        calls["n"] += 1
        assert calls["n"] < cfg.warmup_steps, "the warm-up ran again"
        return step(*args)

    return counted


def test_time_cannot_run_backwards():
    model = TrafficModel(FAST, (20, 20, 30))
    model.advance(2.0)
    with pytest.raises(ValueError, match="before the model time"):
        model.advance(1.0)


def test_open_boundary_scenario_runs():
    cfg = replace(FAST, boundary="open", arrival_rate=0.2, occupancy=0.05, zone_start=-1005.0)
    model = TrafficModel(cfg, (30, 30, 40))
    rec = run(model, 120.0, 0.1)
    both = rec["active"][1:] & rec["active"][:-1]
    assert np.diff(rec["x"], axis=0)[both].min() >= 0.0
    assert rec["active"].any(axis=1).all()


# ------------------------------------------------------------------ convoy


def test_single_test_truck_at_constant_speed():
    cfg = TrafficConfig(scenario="convoy", convoy="1:1:16.67:-150", zone_start=-100.0)
    model = TrafficModel(cfg, (1, 0, 0))
    assert not model.active[0]  # starts before the zone
    rec = run(model, 40.0, 0.01)
    t = np.arange(1, 4001) * 0.01
    x = -150.0 + 16.67 * t
    inside = (x >= -100.0) & (x <= 380.0)
    assert np.array_equal(rec["active"][:, 0], inside)
    assert rec["x"][inside, 0] == pytest.approx(x[inside], abs=1e-9)
    assert rec["v"][inside, 0] == pytest.approx(16.67)
    assert np.all(rec["lane"][:, 0] == 1)
    assert rec["y"][inside, 0] == pytest.approx(-1.875)


def test_convoy_statistics_are_exact():
    # two cars on the bridge all the time (window 10 s): 20 and 30 m/s, lane 1 and 2
    cfg = TrafficConfig(
        scenario="convoy", convoy="car:1:20:0;3:2:30:10", stats_window=10.0, zone_start=-50.0
    )
    model = TrafficModel(cfg, (0, 0, 2))
    model.advance(10.0)
    mean, std, density, flow, n_now = model.statistics()
    assert mean == pytest.approx(25.0) and std == pytest.approx(5.0)
    assert density == pytest.approx(2 / (350.0 * 2))
    assert n_now == 2
    # mid-bridge (175 m) crossings within nodes 1..10: car 1 at t = 8.75 s, car 2 at 5.5 s
    assert flow == pytest.approx(2 / 10.0)


def test_convoy_parse_errors_name_the_entry():
    with pytest.raises(ValueError, match=r"entry 2 .* 4 fields"):
        parse_convoy("1:1:20:0;2:1:20")
    with pytest.raises(ValueError, match=r"lane 3 must be in 1..2"):
        parse_convoy("1:3:20:0")
    with pytest.raises(ValueError, match=r"type 'bus'"):
        parse_convoy("bus:1:20:0")
    with pytest.raises(ValueError, match=r"speed -1.0 m/s must be > 0"):
        parse_convoy("1:1:-1:0")
    with pytest.raises(ValueError, match="empty"):
        parse_convoy("  ")


def test_convoy_from_csv(tmp_path):
    f = tmp_path / "convoy.csv"
    f.write_text("# field test\ntype,lane,speed,x0\nheavy,1,11.1,-40\n3,2,20,-90\n")
    c = parse_convoy(str(f))
    assert c.vtype.tolist() == [1, 3] and c.lane.tolist() == [0, 1]
    assert c.speed.tolist() == [11.1, 20.0] and c.x0.tolist() == [-40.0, -90.0]


# ------------------------------------------------------------------ parameters


@pytest.mark.parametrize(
    "change, message",
    [
        ({"scenario": "cars"}, "scenario = 'cars'"),
        ({"occupancy": 1.0}, "occupancy = 1.0"),
        ({"zone_start": -2000.0}, "zone"),
        ({"zone_start": 400.0}, "zone_start = 400.0 m must be < zone_end"),
        ({"p_change": 2.0}, "p_change = 2.0"),
        ({"lambda1": 0.0}, "lambda1 = 0.0"),
        ({"ca_dt": 0.0}, "ca_dt = 0.0"),
        ({"boundary": "open", "arrival_rate": 2.0}, "arrival_rate = 2.0"),
        ({"scenario": "convoy", "convoy": ""}, "convoy is empty"),
    ],
)
def test_bad_parameters_give_one_line_errors(change, message):
    with pytest.raises(ValueError, match=message) as info:
        replace(TrafficConfig(), **change).validate()
    assert str(info.value).startswith("Traffic:") and "\n" not in str(info.value)


# ------------------------------------------------------------------ Table 1 trend


def test_table1_trend_speed_falls_and_spread_grows_with_occupancy():
    """Paper: 94.31/15.58, 85.56/24.42, 50.32/39.76 km/h at rho = 0.07, 0.15, 0.30.
    Our absolute values differ (docs/traffic.md); the trend must hold."""
    stats = [
        bridge_speed_statistics(replace(TrafficConfig(warmup_factor=5.0), occupancy=rho), 1800)
        for rho in (0.07, 0.15, 0.30)
    ]
    means = [s["mean"] for s in stats]
    stds = [s["std"] for s in stats]
    assert means[0] > means[1] > means[2]
    assert stds[0] < stds[1] < stds[2]
    assert all(s["samples"] > 1000 for s in stats)


# ------------------------------------------------------------------ parameter files


SSV_DIR = Path(__file__).resolve().parents[2] / "ssp" / "params"


@pytest.mark.parametrize(
    "name, rho", [("traffic_smooth", 0.07), ("traffic_median", 0.15), ("traffic_busy", 0.30)]
)
def test_parameter_sets_of_the_three_occupancies(name, rho):
    cfg = TrafficConfig.from_parameters(read_ssv(SSV_DIR / f"{name}.ssv"))
    cfg.validate()
    assert cfg.occupancy == rho and cfg.n_cells == 315
    assert (cfg.lambda1, cfg.lambda2, cfg.mix) == (0.2, 0.05, (0.2, 0.3, 0.5))
    assert cfg.warmup_steps == 10 * 630


def test_test_truck_parameter_set_runs_one_truck():
    cfg = TrafficConfig.from_parameters(read_ssv(SSV_DIR / "traffic_test_truck.ssv"))
    model = TrafficModel(cfg, (1, 0, 0))
    model.advance(6.0)
    assert model.active[0] and model.x[0] == pytest.approx(-100.0 + 6.0 * 16.6667)


def test_unknown_parameter_is_named():
    with pytest.raises(ValueError, match="unknown parameter.*vmax_bus"):
        TrafficConfig.from_parameters({"vmax_bus": 3})
