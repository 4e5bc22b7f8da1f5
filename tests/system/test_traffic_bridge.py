"""Traffic on the bridge through the real FMUs and the master: the wiring of the three paths.

(What the fleet path computes against the fully coupled one is tests/system/
test_fleet_vs_coupled.py.)

- Superposition: two vehicles on the one-way edwl path (each vehicle's loads on a rigid deck,
  so independent of the other's) = the sum of each alone, because the bridge is linear; to
  round-off.
- Slot wiring, on busy CA traffic over the 5-span bridge (the fleet path): every active
  vehicle's static loads reach the bridge once and inactive slots put nothing on it: the load
  on the deck equals the weights (masses x g) of the vehicles on it, every wheel is where its
  vehicle's axle is, and the static mid-span deflections equal pycba's (an independent
  continuous-beam code) under the wheel loads.
- A short fully coupled busy-traffic run: its Rs(t) equals the fleet path's static chain on the
  same traffic, the deck starts in static equilibrium, the dynamic deflection stays near the
  static one (slow).
- ``vbi system traffic`` writes a system that ``vbi run`` runs.
"""

from __future__ import annotations

import numpy as np
import pycba
import pytest

from orchestrator.simulate import simulate
from orchestrator.studies.catalogue import FIVE_SPANS, ssv
from orchestrator.studies.systems import (
    convoy_traffic_system,
    traffic_parameters,
    traffic_record_patterns,
    traffic_slots,
    traffic_system,
)

G = 9.81
SHORT = [30.0, 40.0]  # m: a short two-span bridge keeps the runs cheap
SHORT_BRIDGE = {k: v for k, v in ssv("bridge_5span").items() if k != "supports"}
ROAD = {"seed": 2, "roughness_mode": 3, "class_given": 3}  # class C: lively wheel loads


def run(builder, record):
    result = simulate(builder, record)
    return result.times, result.data


# ------------------------------------------------------------------------ superposition
def test_two_vehicles_on_edwl_are_the_sum_of_each_alone():
    truck, light = (1, 1, 25.0, -5.0), (2, 2, 20.0, -40.0)
    away = -1.0e4  # behind the zone for the whole run: that slot stays empty
    record = traffic_record_patterns() + ["wheelloads.wheel[*].Fz"]
    runs = {}
    for key, convoy in (("both", [truck, light]), ("truck", [truck, (2, 2, 20.0, away)]),
                        ("light", [(1, 1, 25.0, away), light])):  # fmt: skip
        builder = convoy_traffic_system(
            key, convoy, path="edwl", road=ROAD, stop=5.5, step=5e-3,
            zone=(-50.0, 80.0), spans=SHORT, bridge_parameters=SHORT_BRIDGE,
        )  # fmt: skip
        runs[key] = run(builder, record)[1]
    for name in traffic_record_patterns():
        name = name.replace("[*]", "[2]")
        both, total = runs["both"][name], runs["truck"][name] + runs["light"][name]
        peak = np.max(np.abs(both))
        assert peak > 0
        assert np.max(np.abs(both - total)) <= 1e-9 * peak, name
    # the wheel loads are dynamic (a rough road), and both vehicles are on the deck together
    # for a while: the test is not trivial
    fz = runs["both"]["wheelloads.wheel[5].Fz"]
    assert np.ptp(fz[fz > 0]) > 0.05 * np.median(fz[fz > 0])
    on_both = (np.abs(runs["truck"]["bridge.span[2].w_mid"]) > 1e-5) & (
        np.abs(runs["light"]["bridge.span[2].w_mid"]) > 1e-5
    )
    assert on_both.sum() > 100


# ------------------------------------------------------------------------ slot wiring
def _weights():
    """Per type: (axle offsets behind the front axle, axle loads), from masses and levers."""
    t, lt, car = ssv("truck18"), ssv("light_truck"), ssv("sedan")
    base = t["l1"] + t["l2"]
    front = t["m_t"] * G * t["l2"] / base + t["m_axle_front"] * G
    rear = t["m_t"] * G * t["l1"] / base + t["m_axle_rear"] * G
    return {
        1: (np.array([0.0, base]), np.array([front, rear])),
        2: (np.array([0.0]), np.array([(lt["ms"] + lt["mu"]) * G])),
        3: (np.array([0.0]), np.array([(car["ms"] + car["mu"]) * G])),
    }


def test_every_active_vehicle_loads_the_deck_once_and_empty_slots_nothing():
    bridge = ssv("bridge_5span")
    builder = traffic_system("slots", rho=0.30, seed=3, path="fleet", road=ROAD, stop=12.0,
                             step=0.02)  # fmt: skip
    record = ["traffic.slot[*].active", "traffic.slot[*].x", "traffic.slot[*].type",
              "wheelloads.wheel[*].x", "wheelloads.wheel[*].Fz",
              "wheelloads.wheel[*].Fz_static", "bridge_static.span[*].w_mid_static"]  # fmt: skip
    times, data = run(builder, record)
    n_slot = sum(1 for k in data if k.startswith("traffic.slot[") and k.endswith(".x"))
    n_wheel = sum(1 for k in data if k.startswith("wheelloads.wheel[") and k.endswith(".x"))
    active = np.array([data[f"traffic.slot[{k}].active"] for k in range(1, n_slot + 1)]) > 0.5
    x = np.array([data[f"traffic.slot[{k}].x"] for k in range(1, n_slot + 1)])
    vtype = np.array([data[f"traffic.slot[{k}].type"] for k in range(1, n_slot + 1)])
    wx = np.array([data[f"wheelloads.wheel[{j}].x"] for j in range(1, n_wheel + 1)])
    wfz = np.array([data[f"wheelloads.wheel[{j}].Fz_static"] for j in range(1, n_wheel + 1)])
    assert active.sum(axis=0).min() >= 10  # busy traffic: many vehicles in the zone
    length = sum(FIVE_SPANS)
    axles = _weights()
    n_wheels_of = {1: 4, 2: 1, 3: 1}
    first = np.concatenate([[0], np.cumsum([n_wheels_of[int(t)] for t in vtype[:, 0]])])
    checked = 0
    for i in range(times.size):
        # empty slots: wheels parked far off the deck, no load
        for k in np.flatnonzero(~active[:, i]):
            wheels = slice(first[k], first[k + 1])
            assert np.all(wx[wheels, i] == -1000.0) and np.all(wfz[wheels, i] == 0.0)
        # load on the deck = weights of the vehicles entirely on it (none straddles an end)
        weight, straddles = 0.0, False
        for k in np.flatnonzero(active[:, i]):
            offsets, loads = axles[int(vtype[k, 0])]
            on = (x[k, i] - offsets >= 0.0) & (x[k, i] - offsets <= length)
            straddles |= bool(on.any() and not on.all())
            weight += loads.sum() if on.all() else 0.0
        if straddles:
            continue
        on_deck = (wx[:, i] >= 0.0) & (wx[:, i] <= length)
        assert wfz[on_deck, i].sum() == pytest.approx(weight, rel=1e-12, abs=1e-6)
        checked += 1
    assert checked > times.size // 3
    # every wheel where its vehicle's axle is (a truck's wheels move by up to centimetres
    # along the road when it brakes or speeds up; a wheel of another vehicle is metres away)
    for k in range(n_slot):
        offsets = axles[int(vtype[k, 0])][0]
        nominal = x[k][None, :] - np.repeat(offsets, 2 if len(offsets) == 2 else 1)[:, None]
        wheels = slice(first[k], first[k + 1])
        on = active[k]
        assert np.all(np.abs(wx[wheels][:, on] - nominal[:, on]) < 0.1)
    # the static mid-span deflections are pycba's under the same wheel loads at the same places
    # (from the first step on: at t = 0 the bridges start in equilibrium under the loads at
    # the nominal places, systems._initial_deck_loads, which are mm from the trucks' wheels)
    supports = np.concatenate([[0.0], np.cumsum(FIVE_SPANS)])
    mids = supports[:-1] + np.array(FIVE_SPANS) / 2
    ei = bridge["E"] * bridge["Iy"]
    for i in np.linspace(1, times.size - 1, 4).astype(int):
        loads = []
        for j in np.flatnonzero((wx[:, i] > 0.0) & (wx[:, i] < length)):
            span = int(np.searchsorted(supports, wx[j, i]) - 1)
            loads.append([span + 1, 2, float(wfz[j, i]), float(wx[j, i] - supports[span])])
        assert loads
        ba = pycba.BeamAnalysis(list(FIVE_SPANS), ei, [-1, 0] * 6, loads)
        ba.analyze(npts=10001)
        res = ba.beam_results.results
        ux, at = np.unique(res.x, return_index=True)
        ref = np.interp(mids, ux, res.D[at])
        ours = np.array([data[f"bridge_static.span[{j}].w_mid_static"][i] for j in range(1, 6)])
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-6 * np.abs(ref).max())


# ------------------------------------------------------------------------ fully coupled
@pytest.mark.slow
def test_short_fully_coupled_busy_traffic():
    slots = traffic_slots(traffic_parameters(0.30, 3), 2.0)
    common = dict(rho=0.30, seed=3, road=ROAD, stop=2.0, step=1e-3, n_slots=slots)
    coupled = traffic_system("busy_coupled", path="coupled", **common)
    fleet = traffic_system("busy_fleet", path="fleet", **common)
    n_vehicles = sum(1 for c in coupled.components if c.startswith("vehicle"))
    assert n_vehicles >= 20
    record = traffic_record_patterns()
    _, c = run(coupled, record)
    _, s = run(fleet, record)
    largest = max(np.max(np.abs(c[f"bridge_static.span[{j}].w_mid_static"])) for j in range(1, 6))
    for j in range(1, 6):
        key = f"bridge_static.span[{j}].w_mid_static"
        rs_c, rs_s = c[key], s[key]
        # the same vehicles at nearly the same places: a truck's wheels move along the road
        # with its bodies (mm to cm when it brakes), and the bodies of the two paths differ by
        # the deck feedback's first-order hold, so the static chains part by up to 0.13 %
        np.testing.assert_allclose(rs_c, rs_s, rtol=0, atol=3e-3 * largest)
        rd = c[f"bridge.span[{j}].w_mid"]
        peak = np.max(np.abs(rs_c))
        assert abs(rd[0] - rs_c[0]) <= 1e-9 * peak  # starts in static equilibrium
        print(f"span {j}: max Rs {peak * 1e3:.3f} mm, max |Rd - Rs| "
              f"{np.max(np.abs(rd - rs_c)) * 1e3:.3f} mm")  # fmt: skip
        # dynamic part: a few % of the largest static deflection (vibration of a span whose
        # vehicles have left stays while its static deflection goes)
        assert np.max(np.abs(rd - rs_c)) < 0.15 * largest


# ------------------------------------------------------------------------ CLI
def test_cli_writes_a_traffic_system_that_vbi_run_runs(tmp_path):
    import json

    from orchestrator.cli import main, run_system
    from orchestrator.ssp import read_ssv

    ssd = tmp_path / "sys" / "busy.ssd"
    args = ["system", "traffic", "--scenario", "busy", "--path", "fleet", "--road-seed", "2",
            "--phi", "2e-5", "--stop", "0.5", "--out", str(ssd)]  # fmt: skip
    assert main(args) == 0
    assert ssd.is_file() and ssd.with_suffix(".ssv").is_file()
    scenario = read_ssv(ssd.with_suffix(".ssv"))
    assert scenario["traffic.occupancy"] == 0.30
    out = tmp_path / "run"
    manifest = run_system(ssd, out, stop=0.1, record=traffic_record_patterns())
    assert manifest["status"] == "ok"
    summary = json.loads((out / "summary.json").read_text())["variables"]
    assert summary["bridge.span[3].w_mid"]["max_abs"] > 0
    assert "bridge_static.span[5].w_mid_static" in summary
    partial = ["system", "traffic", "--slots-heavy", "3", "--stop", "1", "--out", str(ssd)]
    assert main(partial) == 2  # all three slot counts or none
