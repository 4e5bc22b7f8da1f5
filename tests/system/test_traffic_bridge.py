"""Traffic on the bridge through the real FMUs and the master: EDWL against fully coupled.

- A single vehicle through the EDWL path reproduces its own fully coupled run (same tyre
  seed, same start) within 1 % of the max deflection (truck and light truck; slow).
- Superposition: two vehicles on the EDWL path = the sum of each alone (the bridge is linear),
  to round-off.
- Slot wiring, on busy CA traffic over the 5-span bridge: every active vehicle's static loads
  reach the bridge once and inactive slots put nothing on it: the load on the deck equals the
  weights (masses x g) of the vehicles on it, and the static mid-span deflections equal pycba's
  (an independent continuous-beam code) under the vehicles' axle loads.
- A short fully coupled busy-traffic run: Rs(t) equals the static chain of the EDWL path, the
  dynamic deflection stays near it, the deck starts in static equilibrium (slow).
- Roughness scaling: loads of a database built at class A and scaled to class C against a
  database built at class C, for the truck and the quarter cars (slow; the errors are printed
  and stated in docs/traffic_on_bridge.md).
"""

from __future__ import annotations

import math

import numpy as np
import pycba
import pytest

from fmus.wheelloads.model import EdwlTable, default_geometries
from orchestrator.simulate import simulate
from orchestrator.studies.catalogue import FIVE_SPANS, ssv
from orchestrator.studies.edwl import Database, DatabaseGrid
from orchestrator.studies.edwl_build import build_database, run_edwl_case
from orchestrator.studies.systems import (
    convoy_traffic_system,
    traffic_parameters,
    traffic_record_patterns,
    traffic_slots,
    traffic_system,
)

G = 9.81
SHORT = [30.0, 40.0]  # m: a short two-span bridge keeps the single-vehicle runs cheap
SHORT_BRIDGE = {k: v for k, v in ssv("bridge_5span").items() if k != "supports"}
ROAD = {"seed": 2, "roughness_mode": 2, "phi_n0_given": 5e-6}


def run(builder, record):
    result = simulate(builder, record)
    return result.times, result.data


def synthetic_database(path, spans, bridge, road, zero=False, seed=5):
    """A database of made-up smooth loads (or zeros) for the given bridge and road."""
    rng = np.random.default_rng(seed)
    x = np.arange(-2.0, sum(spans) + 8.0, 0.5)
    g = default_geometries()
    arrays = {name: {} for name in ("dfz", "dfy", "dfz0", "dfy0")}
    for t, n_e in ((1, 2), (2, 1), (3, 1)):
        shape = (2, n_e, 2, g[t].n_wheels, 1)
        for name in arrays:
            amp = 0.0 if zero else rng.uniform(1000.0, 8000.0, shape)
            arrays[name][t] = amp * np.sin(x / rng.uniform(1.0, 5.0, shape) + rng.uniform(0, 6))
    s_path = {1: np.array([[3e-3, 8.0, 0.2], [4e-3, 9.0, 2.0]]), 2: np.zeros((1, 3)),
              3: np.zeros((1, 3))}  # fmt: skip
    meta = {"road": road, "bridge": bridge, "spans": list(spans), "tyre_seeds": [101, 102]}
    table = EdwlTable(x, np.array([10.0, 30.0]), np.array([-1.875, 1.875]), **arrays,
                      s_path=s_path, geometry=g, meta=meta)  # fmt: skip
    return Database(table.save(path), table)


# ------------------------------------------------------------------------ single vehicle
SHORT_GRID = DatabaseGrid(speeds=(25.0,), lanes=(1,), types=(1, 2), tyre_seeds=(101,),
                          spans=tuple(SHORT), bridge=SHORT_BRIDGE)  # fmt: skip


@pytest.fixture(scope="module")
def short_database(tmp_path_factory):
    out = tmp_path_factory.mktemp("edwl") / "short.npz"
    return build_database(out, ROAD, SHORT_GRID, serial=True)


@pytest.mark.slow
@pytest.mark.parametrize("vtype", [1, 2])
def test_single_vehicle_edwl_reproduces_its_coupled_run(short_database, vtype):
    approach = short_database.meta["approach_m"][f"t{vtype}-l1-v25-e0"]
    stop = (approach + sum(SHORT) + 6.0) / 25.0
    record = traffic_record_patterns()
    out = {}
    for path in ("coupled", "edwl"):
        builder = convoy_traffic_system(
            f"one_{path}", [(vtype, 1, 25.0, -approach)], path=path, road=ROAD,
            database=short_database, stop=stop, step=1e-3, zone=(-approach - 1.0, 80.0),
            spans=SHORT, bridge_parameters=SHORT_BRIDGE,
        )  # fmt: skip
        out[path] = run(builder, record)[1]
    for j in (1, 2):
        name = f"bridge.span[{j}].w_mid"
        coupled, edwl_ = out["coupled"][name], out["edwl"][name]
        peak = np.max(np.abs(coupled))
        error = abs(np.max(np.abs(edwl_)) - peak) / peak
        history = np.max(np.abs(edwl_ - coupled)) / peak
        print(f"type {vtype} {name}: max {peak * 1e3:.4f} mm coupled, error of the max "
              f"{error:.2e}, of the history {history:.2e}")  # fmt: skip
        assert error < 1e-2
        assert history < 1e-2
        static = f"bridge_static.span[{j}].w_mid_static"
        np.testing.assert_array_equal(out["coupled"][static], out["edwl"][static])


# ------------------------------------------------------------------------ superposition
def test_two_vehicles_on_edwl_are_the_sum_of_each_alone(tmp_path):
    db = synthetic_database(tmp_path / "db.npz", SHORT, SHORT_BRIDGE, ROAD)
    truck, light = (1, 1, 25.0, -5.0), (2, 2, 20.0, -40.0)
    away = -1.0e4  # behind the zone for the whole run: that slot stays empty
    record = traffic_record_patterns()
    runs = {}
    for key, convoy in (("both", [truck, light]), ("truck", [truck, (2, 2, 20.0, away)]),
                        ("light", [(1, 1, 25.0, away), light])):  # fmt: skip
        builder = convoy_traffic_system(
            key, convoy, path="edwl", road=ROAD, database=db, stop=5.5, step=5e-3,
            zone=(-50.0, 80.0), spans=SHORT, bridge_parameters=SHORT_BRIDGE,
        )  # fmt: skip
        runs[key] = run(builder, record)[1]
    for name in runs["both"]:
        both, total = runs["both"][name], runs["truck"][name] + runs["light"][name]
        peak = np.max(np.abs(both))
        assert peak > 0
        assert np.max(np.abs(both - total)) <= 1e-9 * peak, name
        # both vehicles are on the deck together for a while: the test is not trivial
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


def test_every_active_vehicle_loads_the_deck_once_and_empty_slots_nothing(tmp_path):
    bridge = ssv("bridge_5span")
    db = synthetic_database(tmp_path / "zero.npz", FIVE_SPANS, bridge, ROAD, zero=True)
    builder = traffic_system("slots", rho=0.30, seed=3, path="edwl", road=ROAD, database=db,
                             stop=20.0, step=0.02)  # fmt: skip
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
    # the static mid-span deflections are pycba's under the same axle loads
    supports = np.concatenate([[0.0], np.cumsum(FIVE_SPANS)])
    mids = supports[:-1] + np.array(FIVE_SPANS) / 2
    ei = bridge["E"] * bridge["Iy"]
    for i in np.linspace(0, times.size - 1, 4).astype(int):
        loads = []
        for k in np.flatnonzero(active[:, i]):
            offsets, axle = axles[int(vtype[k, 0])]
            for xa, p in zip(x[k, i] - offsets, axle, strict=True):
                if 0.0 < xa < length:
                    span = int(np.searchsorted(supports, xa) - 1)
                    loads.append([span + 1, 2, float(p), float(xa - supports[span])])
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
def test_short_fully_coupled_busy_traffic(tmp_path):
    bridge = ssv("bridge_5span")
    db = synthetic_database(tmp_path / "zero.npz", FIVE_SPANS, bridge, ROAD, zero=True)
    slots = traffic_slots(traffic_parameters(0.30, 3), 2.0)
    common = dict(rho=0.30, seed=3, road=ROAD, stop=2.0, step=1e-3, n_slots=slots)
    coupled = traffic_system("busy_coupled", path="coupled", database=None, **common)
    static_only = traffic_system("busy_static", path="edwl", database=db, **common)
    n_vehicles = sum(1 for c in coupled.components if c.startswith("vehicle"))
    assert n_vehicles >= 20
    record = traffic_record_patterns()
    _, c = run(coupled, record)
    _, s = run(static_only, record)
    largest = max(np.max(np.abs(c[f"bridge_static.span[{j}].w_mid_static"])) for j in range(1, 6))
    for j in range(1, 6):
        key = f"bridge_static.span[{j}].w_mid_static"
        rs_c, rs_s = c[key], s[key]
        np.testing.assert_allclose(rs_c, rs_s, rtol=0, atol=1e-12)
        rd = c[f"bridge.span[{j}].w_mid"]
        peak = np.max(np.abs(rs_c))
        assert abs(rd[0] - rs_c[0]) <= 1e-9 * peak  # starts in static equilibrium
        print(f"span {j}: max Rs {peak * 1e3:.3f} mm, max |Rd - Rs| "
              f"{np.max(np.abs(rd - rs_c)) * 1e3:.3f} mm")  # fmt: skip
        # dynamic part: a few % of the largest static deflection (vibration of a span whose
        # vehicles have left stays while its static deflection goes)
        assert np.max(np.abs(rd - rs_c)) < 0.15 * largest


# ------------------------------------------------------------------------ roughness scaling
@pytest.mark.slow
def test_roughness_scaling_of_the_database():
    """Loads of class A scaled to class C, against loads computed at class C (5-span bridge)."""
    phi_a, phi_c = 5e-6, 80e-6
    scale = math.sqrt(phi_c / phi_a)
    loads = {}
    for phi in (phi_a, phi_c):
        road = {"seed": 1, "roughness_mode": 2, "phi_n0_given": phi}
        for case in DatabaseGrid(speeds=(30.0,), lanes=(1,), tyre_seeds=(101,)).cases(road):
            if case.smooth and phi != phi_a:
                continue
            loads[(phi, case.vtype, case.smooth)] = np.asarray(run_edwl_case(case)["dFz"])
    grid = DatabaseGrid(speeds=(30.0,), lanes=(1,), types=(1,)).cases(ROAD)[0].grid
    on = (grid > 0.0) & (grid < sum(FIVE_SPANS))
    errors = {}
    for vtype in (1, 2, 3):
        a, c = loads[(phi_a, vtype, False)], loads[(phi_c, vtype, False)]
        d0 = loads.get((phi_a, vtype, True), np.zeros_like(a))
        scaled = d0 + scale * (a - d0)

        def rms(v):
            return float(np.sqrt(np.mean(v[:, on] ** 2)))

        errors[vtype] = rms(c - scaled) / rms(c)
        plain = rms(c - scale * a) / rms(c)
        lift_off = float(np.min(c[:, on] + default_geometries()[vtype].static_load[:, None]))
        print(f"type {vtype}: rms dynamic load at C {rms(c):.0f} N; A scaled to C: rms error "
              f"{errors[vtype]:.3f} (plain scaling {plain:.3f}); least contact force at C "
              f"{lift_off:.0f} N")  # fmt: skip
        if vtype == 1:
            assert plain > 0.05  # why the smooth-road part is kept
    assert errors[1] < 0.03 and errors[2] < 0.01  # linear while the tyres stay on the road
    assert errors[3] < 0.3  # the sedan lifts off on class C at 30 m/s: not linear any more


# ------------------------------------------------------------------------ database and CLI
@pytest.mark.slow
def test_build_database_returns_at_once_when_it_exists(short_database):
    import time

    path = short_database.path
    stamp = path.stat().st_mtime_ns
    t0 = time.perf_counter()
    again = build_database(path, ROAD, SHORT_GRID, serial=True)
    assert again.path == path and path.stat().st_mtime_ns == stamp
    assert time.perf_counter() - t0 < 5.0
    database = Database.load(path)
    assert database.meta["speeds"] == [25.0] and database.meta["smooth_types"] == [1]
    assert database.grid == SHORT_GRID
    table = database.table
    assert np.abs(table.dfz0[1]).max() > 0 and np.all(table.dfz0[2] == 0)
    # another roughness of the same road is the same database, rescaled
    rougher = {**ROAD, "phi_n0_given": 20e-6}
    assert database.scale_for(rougher) == pytest.approx(2.0, rel=1e-12)
    with pytest.raises(Exception, match="road differs from the database's in"):
        database.scale_for({**ROAD, "seed": 9})


def test_cli_writes_a_traffic_system_that_vbi_run_runs(tmp_path):
    import json

    from orchestrator.cli import main, run_system

    db = synthetic_database(tmp_path / "db.npz", FIVE_SPANS, ssv("bridge_5span"), ROAD)
    ssd = tmp_path / "sys" / "busy.ssd"
    args = ["system", "traffic", "--scenario", "busy", "--path", "edwl", "--database", str(db.path),
            "--road-seed", "2", "--phi", "2e-5", "--stop", "0.5", "--out", str(ssd)]  # fmt: skip
    assert main(args) == 0
    assert ssd.is_file() and ssd.with_suffix(".ssv").is_file()
    from orchestrator.ssp import read_ssv

    scenario = read_ssv(ssd.with_suffix(".ssv"))
    assert scenario["traffic.occupancy"] == 0.30 and scenario["wheelloads.scale"] == 2.0
    out = tmp_path / "run"
    manifest = run_system(ssd, out, stop=0.1, record=traffic_record_patterns())
    assert manifest["status"] == "ok"
    summary = json.loads((out / "summary.json").read_text())["variables"]
    assert summary["bridge.span[3].w_mid"]["max_abs"] > 0
    assert "bridge_static.span[5].w_mid_static" in summary
    assert main(["system", "traffic", "--path", "edwl", "--stop", "1"]) == 2  # no database
