"""The physics of the WheelLoads FMU (fmus/wheelloads/model.py), without FMI.

- The shipped wheel geometry equals what the vehicle models compute, and the weights add up
  to the masses times g (an independent sum).
- Interpolation in speed and position against closed forms (linear data are reproduced
  exactly; below the lowest speed the load goes linearly to zero; off the grid it is zero).
- The slot -> wheel map: contiguous wheels per slot, tyre-path entry k mod n, lanes blended in y,
  inactive slots parked with no load, total static load = weights of the active vehicles.
- The roughness scaling D0 + s (D - D0), the NPZ round trip, and one-line errors.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from fmus.wheelloads.model import (
    PARK_X,
    EdwlTable,
    VehicleGeometry,
    WheelLoadsModel,
    default_geometries,
    speed_weights,
)
from orchestrator.studies.catalogue import ssv
from orchestrator.studies.edwl import vehicle_defaults, vehicle_defaults_json

G = 9.81


def test_shipped_wheel_geometry_is_the_vehicle_models():
    shipped = default_geometries()
    computed = vehicle_defaults()
    for t in (1, 2, 3):
        for what in ("static_load", "offset", "lateral"):
            np.testing.assert_allclose(getattr(shipped[t], what), getattr(computed[t], what),
                                       rtol=1e-12, atol=0.0)  # fmt: skip
    # regenerate with orchestrator.studies.edwl.write_vehicle_defaults() if this fails
    from fmus.wheelloads.model import DEFAULTS_FILE

    assert json.loads(DEFAULTS_FILE.read_text()) == json.loads(json.dumps(vehicle_defaults_json()))


def test_static_wheel_loads_add_up_to_the_weights():
    truck = ssv("truck18")
    weight = (truck["m_t"] + truck["m_axle_front"] + truck["m_axle_rear"]) * G
    g = default_geometries()
    assert g[1].static_load.sum() == pytest.approx(weight, rel=1e-12)
    # lever arms: the front axle carries l2/(l1+l2) of the body plus its own axle
    front = truck["m_t"] * G * truck["l2"] / (truck["l1"] + truck["l2"]) + truck["m_axle_front"] * G
    assert g[1].static_load[:2].sum() == pytest.approx(front, rel=1e-12)
    np.testing.assert_allclose(g[1].offset, [0, 0, truck["l1"] + truck["l2"], 4.85], rtol=1e-12)
    np.testing.assert_allclose(g[1].lateral, [1.2, -1.2, 1.2, -1.2])
    for t, name in ((2, "light_truck"), (3, "sedan")):
        p = ssv(name)
        assert g[t].static_load.tolist() == pytest.approx([(p["ms"] + p["mu"]) * G], rel=1e-12)
        assert g[t].offset.tolist() == [0.0] and g[t].lateral.tolist() == [0.0]


# ------------------------------------------------------------------------ interpolation
SPEEDS = np.array([7.5, 15.0, 22.5, 30.0, 37.5])


@pytest.mark.parametrize(
    ("v", "expected"),
    [
        (15.0, {1: 1.0}),
        (18.75, {1: 0.5, 2: 0.5}),
        (20.0, {1: 1 / 3, 2: 2 / 3}),
        (37.5, {4: 1.0}),
        (50.0, {4: 1.0}),  # above the grid: the top speed, no extrapolation
        (3.75, {0: 0.5}),  # below the lowest speed: linear to zero at v = 0
        (0.0, {}),
    ],
)
def test_speed_weights(v, expected):
    i0, i1, w0, w1 = speed_weights(SPEEDS, np.array([v]))
    got: dict[int, float] = {}
    for i, w in ((int(i0[0]), float(w0[0])), (int(i1[0]), float(w1[0]))):
        if w:
            got[i] = got.get(i, 0.0) + w
    assert got.keys() == expected.keys()
    for k, w in expected.items():
        assert got[k] == pytest.approx(w, abs=1e-14)


def synthetic_table(n_entries=(2, 1, 1), lanes=(-1.875, 1.875), speeds=(10.0, 20.0, 30.0)):
    """Loads a + b x + c v (+ a lane and entry offset): interpolation must be exact."""
    x = np.linspace(-2.0, 60.0, 125)  # dx = 0.5 m
    g = default_geometries()
    dfz, dfy, dfz0, dfy0, s_path = {}, {}, {}, {}, {}
    for t in (1, 2, 3):
        n_w = g[t].n_wheels
        shape = (len(lanes), n_entries[t - 1], len(speeds), n_w, x.size)
        lane = np.arange(len(lanes))[:, None, None, None, None]
        entry = np.arange(n_entries[t - 1])[None, :, None, None, None]
        v = np.asarray(speeds)[None, None, :, None, None]
        wheel = np.arange(n_w)[None, None, None, :, None]
        base = 100.0 * t + 1000.0 * lane + 50.0 * entry + 7.0 * wheel
        dfz[t] = np.broadcast_to(base + 3.0 * x + 20.0 * v, shape).copy()
        dfy[t] = np.broadcast_to(-0.5 * base + 2.0 * v, shape).copy()
        dfz0[t] = np.broadcast_to(10.0 * t + 0.5 * x, shape).copy()
        dfy0[t] = np.full(shape, 5.0 * t)
        s_path[t] = np.zeros((n_entries[t - 1], 3))
    s_path[1][:, :] = [[4e-3, 8.0, 0.3], [3e-3, 7.0, 1.1]][: n_entries[0]]
    return EdwlTable(x, np.array(speeds), np.array(lanes), dfz, dfy, dfz0, dfy0, s_path, g,
                     {"road": {"seed": 1}})  # fmt: skip


def exact(t, lane, entry, wheel, x, v):
    return 100.0 * t + 1000.0 * lane + 50.0 * entry + 7.0 * wheel + 3.0 * x + 20.0 * v


def test_dynamic_loads_are_linear_interpolation_in_x_and_v():
    table = synthetic_table()
    rng = np.random.default_rng(4)
    x = rng.uniform(-2.0, 60.0, 50)
    v = rng.uniform(10.0, 30.0, 50)
    lane = rng.uniform(-0.2, 1.2, 50)  # lane "index" 0..1, beyond the lanes the outer one
    y = -1.875 + 3.75 * lane
    lane = np.clip(lane, 0.0, 1.0)
    entry = rng.integers(0, 2, 50)
    dfz, dfy = table.dynamic(1, y, entry, v, x)
    for i in range(4):
        np.testing.assert_allclose(dfz[:, i], exact(1, lane, entry, i, x, v), rtol=1e-12)
    np.testing.assert_allclose(dfy[:, 0], -0.5 * (100 + 1000 * lane + 50 * entry) + 2 * v,
                               rtol=1e-12)  # fmt: skip


def test_dynamic_loads_off_the_grid_and_below_the_lowest_speed():
    table = synthetic_table()
    dfz, dfy = table.dynamic(2, np.array([-1.875, 1.0]), np.array([0, 0]), np.array([20.0, 20.0]),
                             np.array([-2.5, 60.5]))  # fmt: skip
    assert np.all(dfz == 0.0) and np.all(dfy == 0.0)
    # v = 4 m/s, below the lowest grid speed 10: 0.4 of the load at 10 m/s
    dfz, _ = table.dynamic(3, np.array([1.875]), np.array([0]), np.array([4.0]), np.array([12.0]))
    assert dfz[0, 0] == pytest.approx(0.4 * exact(3, 1, 0, 0, 12.0, 10.0), rel=1e-12)


def test_roughness_scaling_keeps_the_smooth_road_part():
    table = synthetic_table()
    args = (np.array([1.875]), np.array([0]), np.array([20.0]), np.array([30.0]))
    d, dy = table.dynamic(2, *args)
    d0 = 10.0 * 2 + 0.5 * 30.0
    for s in (0.0, 0.5, 2.0):
        ds, dys = table.dynamic(2, *args, scale=s)
        assert ds[0, 0] == pytest.approx(d0 + s * (d[0, 0] - d0), rel=1e-12)
        assert dys[0, 0] == pytest.approx(10.0 + s * (dy[0, 0] - 10.0), rel=1e-12)
    np.testing.assert_array_equal(table.combined(1, 1.0)[0], table.dfz[1])  # bit for bit


def test_lift_off_share_counts_on_deck_samples_pulled_below_zero():
    """A car load falling linearly along the deck, -k x: it lifts off beyond x = F_s / (s k)."""
    table = synthetic_table()
    static = table.geometry[3].static_load[0]
    k = static / 20.0  # N/m: at scale 1 the wheel lifts off beyond x = 20 m
    table.dfz[3] = np.broadcast_to(-k * table.x, table.dfz[3].shape).copy()
    table.dfz0[3] = np.zeros_like(table.dfz[3])
    deck = table.x[(table.x >= 0.0) & (table.x <= 50.0)]
    for s in (0.5, 1.0, 2.0, 4.0):
        expected = np.count_nonzero(deck > 20.0 / s) / deck.size
        assert table.lift_off_share(3, s, 50.0) == pytest.approx(expected, abs=1e-15)
    assert table.lift_off_share(3, 0.0, 50.0) == 0.0
    # a load far below every weight: every on-deck sample of every truck wheel lifts off
    table.dfz[1] = np.full(table.dfz[1].shape, -1e9)
    assert table.lift_off_share(1, 1.0, 50.0) == 1.0


def test_npz_round_trip(tmp_path):
    table = synthetic_table()
    path = table.save(tmp_path / "db.npz")
    back = EdwlTable.load(path)
    assert back.meta == table.meta and back.types == [1, 2, 3]
    for t in (1, 2, 3):
        for name in ("dfz", "dfy", "dfz0", "dfy0", "s_path"):
            np.testing.assert_array_equal(getattr(back, name)[t], getattr(table, name)[t])
        np.testing.assert_array_equal(back.geometry[t].static_load, table.geometry[t].static_load)
    assert not list(tmp_path.glob(".*.tmp"))


def test_bad_files_give_one_line_errors(tmp_path):
    with pytest.raises(ValueError, match="not found"):
        EdwlTable.load(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(ValueError, match="is not an NPZ file"):
        EdwlTable.load(tmp_path / "junk.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(ValueError, match="is not an EDWL table"):
        EdwlTable.load(tmp_path / "other.npz")
    table = synthetic_table()
    table.dfz[2] = table.dfz[2][:, :, :2]
    with pytest.raises(ValueError, match="dFz of type 2 has shape"):
        table.check()


# ------------------------------------------------------------------------ slots -> wheels
def model(table=None, n_slots=(2, 1, 2), scale=1.0):
    return WheelLoadsModel(n_slots, default_geometries(), table, scale=scale)


def test_wheels_are_contiguous_per_slot_heavy_first():
    m = model()
    assert m.n_wheels == 2 * 4 + 1 + 2
    assert m.first_wheel.tolist() == [0, 4, 8, 9, 10]
    assert m.wheel_slot.tolist() == [0, 0, 0, 0, 1, 1, 1, 1, 2, 3, 4]


def test_inactive_slots_are_parked_without_load_and_active_ones_carry_their_weight():
    m = model()
    g = default_geometries()
    active = np.array([True, False, True, False, True])
    x = np.array([100.0, 50.0, 20.0, 7.0, 300.0])
    y = np.array([-1.875, 1.875, 1.875, -1.875, -1.875])
    out = m.evaluate(active, x, np.full(5, 20.0), y)
    parked = np.r_[4:8, 9]
    assert np.all(out.x[parked] == PARK_X) and np.all(out.fz[parked] == 0.0)
    assert np.all(out.fz_static[parked] == 0.0) and np.all(out.fy[parked] == 0.0)
    np.testing.assert_allclose(out.x[:4], 100.0 - g[1].offset)
    np.testing.assert_allclose(out.y[:4], -1.875 + g[1].lateral)
    assert out.x[8] == 20.0 and out.y[8] == 1.875 and out.x[10] == 300.0
    np.testing.assert_array_equal(out.fz, out.fz_static)  # no table: static loads only
    truck, light, car = (ssv(n) for n in ("truck18", "light_truck", "sedan"))
    weights = (truck["m_t"] + truck["m_axle_front"] + truck["m_axle_rear"]) * G
    weights += (light["ms"] + light["mu"]) * G + (car["ms"] + car["mu"]) * G
    assert out.fz_static.sum() == pytest.approx(weights, rel=1e-12)


def test_table_loads_entry_k_mod_n_lane_blend_and_s_path():
    table = synthetic_table()
    m = model(table, n_slots=(2, 1, 1))
    x = np.array([30.0, 40.0, 25.0, 12.0])
    v = np.array([15.0, 25.0, 20.0, 30.0])
    y = np.array([-1.875, 1.2, 1.875, -0.3])  # slots 2 and 4 are changing lanes
    out = m.evaluate(np.ones(4, dtype=bool), x, v, y)
    g = default_geometries()
    blend = (y + 1.875) / 3.75  # the synthetic loads are linear in the lane: blending is exact
    # slot 1 -> entry 1 mod 2 = 1, lane 1; slot 2 -> entry 0, 82 % of the way to lane 2
    for slot, entry, lane in ((0, 1, blend[0]), (1, 0, blend[1])):
        wheels = slice(4 * slot, 4 * slot + 4)
        dyn = exact(1, lane, entry, np.arange(4), x[slot], v[slot])
        np.testing.assert_allclose(out.fz[wheels], g[1].static_load + dyn, rtol=1e-12)
        amp, length, phase = table.s_path[1][entry]
        xw = x[slot] - g[1].offset
        ys = y[slot] + g[1].lateral + amp * np.sin(2 * np.pi * xw / length + phase)
        np.testing.assert_allclose(out.y[wheels], ys, rtol=1e-12)
    assert out.fz[8] == pytest.approx(g[2].static_load[0] + exact(2, 1, 0, 0, 25.0, 20.0))
    assert out.fz[9] == pytest.approx(g[3].static_load[0] + exact(3, 0.42, 0, 0, 12.0, 30.0))
    statics = np.concatenate([g[t].static_load for t in (1, 1, 2, 3)])
    np.testing.assert_array_equal(out.fz_static, statics)


def test_vertical_load_never_pulls_the_deck():
    table = synthetic_table()
    for t in (1, 2, 3):
        table.dfz[t][:] = -1e6
    out = model(table, n_slots=(1, 0, 0)).evaluate(
        np.array([True]), np.array([10.0]), np.array([20.0]), np.array([-1.875])
    )
    assert np.all(out.fz[:4] == 0.0) and np.all(out.fz_static[:4] > 0.0)


def test_bad_parameters_and_inputs_give_one_line_errors():
    with pytest.raises(ValueError, match="WheelLoads: parameter scale = -1.0 must be"):
        model(scale=-1.0)
    g = default_geometries()
    g[2] = VehicleGeometry(np.array([np.nan]), np.zeros(1), np.zeros(1))
    with pytest.raises(ValueError, match=r"parameter light.wheel\[1\].static_load = nan"):
        WheelLoadsModel((1, 1, 1), g)
    m = model()
    on = np.ones(5, dtype=bool)
    with pytest.raises(ValueError, match=r"input slot\[3\].x = nan is not finite"):
        m.evaluate(on, np.array([0, 0, np.nan, 0, 0.0]), np.zeros(5), np.zeros(5))
    with pytest.raises(ValueError, match=r"input slot\[2\].v = -1.0 m/s must be >= 0"):
        m.evaluate(on, np.zeros(5), np.array([0, -1.0, 0, 0, 0]), np.zeros(5))
    # an inactive slot's values are not looked at
    m.evaluate(~on, np.full(5, np.nan), np.full(5, -1.0), np.zeros(5))


def test_a_table_of_another_vehicle_is_refused():
    table = synthetic_table()
    g = default_geometries()
    g[1] = VehicleGeometry(g[1].static_load * 1.1, g[1].offset, g[1].lateral)
    with pytest.raises(ValueError, match=r"heavy.wheel\[\*\].static_load .* differs from the "):
        WheelLoadsModel((1, 0, 0), g, table)
    del table.dfz[3]
    with pytest.raises(ValueError, match="no loads of type 3 .car. but there are 2 car slots"):
        WheelLoadsModel((0, 0, 2), default_geometries(), table)


def test_one_gather_for_all_wheels_equals_the_per_vehicle_interpolation():
    table = synthetic_table()
    m = model(table, n_slots=(3, 2, 4), scale=0.7)
    rng = np.random.default_rng(11)
    n = 9
    active = rng.random(n) < 0.7
    x, v = rng.uniform(-5.0, 65.0, n), rng.uniform(0.0, 35.0, n)
    y = rng.choice([-1.875, 1.875, 0.2], n)
    out = m.evaluate(active, x, v, y)
    g = default_geometries()
    for k in np.flatnonzero(active):
        t = int(m.slot_type[k])
        e = np.array([(k + 1) % table.n_entries(t)])
        dz, dy = table.dynamic(t, y[k : k + 1], e, v[k : k + 1], x[k : k + 1], scale=0.7)
        wheels = slice(m.first_wheel[k], m.first_wheel[k] + g[t].n_wheels)
        np.testing.assert_allclose(out.fz[wheels], np.maximum(g[t].static_load + dz[0], 0.0),
                                   rtol=1e-12)  # fmt: skip
        np.testing.assert_allclose(out.fy[wheels], dy[0], rtol=1e-12, atol=1e-12)
