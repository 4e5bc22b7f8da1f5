"""The traffic cellular automaton: NaSch benchmarks, the next-nearest rule, lane changes, safety.

References: the NaSch fundamental diagram (Nagel & Schreckenberg 1992; values in
/work/shared/reference/benchmarks.md), an independent single-lane NaSch written here, and the
expected speed change of eq. 21's next-nearest term.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.traffic import ca
from fmus.traffic.measure import fundamental_diagram

# ------------------------------------------------------------------ fundamental diagram


def test_deterministic_nasch_capacity_is_five_sixths_at_density_one_sixth():
    flow = fundamental_diagram(0.0, [1.0 / 6.0], n_cells=600, warmup=600, steps=300)
    assert flow[0] == pytest.approx(5.0 / 6.0, abs=1e-12)


def test_deterministic_nasch_follows_the_triangular_diagram():
    # p = 0: q = rho vmax below 1/6, q = 1 - rho above (every gap is used, one cell per car)
    rho = np.array([0.05, 0.1, 0.3, 0.5, 0.8])
    flow = fundamental_diagram(0.0, rho, n_cells=600, warmup=1500, steps=300)
    assert flow == pytest.approx(np.minimum(5 * rho, 1 - rho), abs=2e-3)


@pytest.mark.parametrize(
    "p, q_max, rho_at_max, rho_grid",
    [
        (0.5, 0.32, 0.08, [0.06, 0.07, 0.08, 0.09, 0.10, 0.12]),
        (0.25, 0.51, 0.14, [0.10, 0.12, 0.14, 0.16, 0.18]),
    ],
)
def test_stochastic_nasch_maximum_flow(p, q_max, rho_at_max, rho_grid):
    # near its maximum a short ring keeps metastable free flow for long (flows up to 0.34 at
    # p = 0.5 on 1000 cells); 3000 cells let jams nucleate and the flow settle
    flow = fundamental_diagram(p, rho_grid, n_cells=3000, warmup=3000, steps=2000, seed=1)
    k = int(np.argmax(flow))
    assert flow[k] == pytest.approx(q_max, abs=0.012)
    # the maximum is flat: accept the neighbouring grid points of the published density
    assert abs(rho_grid[k] - rho_at_max) <= 0.031


# ------------------------------------------------------------------ independent NaSch


def reference_nasch(pos, vel, L, vmax, p, rng, steps):
    """Single lane, unit length, parallel update, written from the 1992 rules; vehicle i uses
    rng draw i of each step (the order documented in fmus/traffic/ca.py)."""
    pos, vel = pos.copy(), vel.copy()
    out = []
    for _ in range(steps):
        order = np.argsort(pos)
        ahead = np.empty_like(pos)
        ahead[order] = np.roll(pos[order], -1)
        gap = (ahead - pos - 1) % L
        if len(pos) == 1:
            gap[:] = L - 1
        vel = np.minimum(np.minimum(vel + 1, vmax), gap)
        if p > 0:
            u = rng.random(len(pos))
            vel = np.where(u < p, np.maximum(vel - 1, 0), vel)
        pos = (pos + vel) % L
        out.append((pos.copy(), vel.copy()))
    return out


@pytest.mark.parametrize("p", [0.0, 0.3])
def test_lambda2_zero_is_plain_nasch_draw_for_draw(p):
    params = ca.CAParams(
        n_cells=200, n_lanes=1, lengths=(1, 1, 1), p_slow=p, lambda2=0.0, lane_change=False
    )
    rng = np.random.default_rng(11)
    state = ca.init_ring(params, 0.2, rng)
    ref = reference_nasch(state.pos, state.vel, 200, 5, p, np.random.default_rng(5), 300)
    rng = np.random.default_rng(5)
    for pos, vel in ref:
        ca.step(state, params, rng)
        assert np.array_equal(state.pos, pos) and np.array_equal(state.vel, vel)


def _single_lane_ring(
    n_cells: int, lam2: float, rho: float, seed: int, steps: int
) -> tuple[ca.CAParams, ca.CAState, np.random.Generator]:
    """A single-lane ring of cars of one cell at density rho, stepped ``steps`` times from a
    start drawn with ``seed``: (params, state, the generator it goes on with)."""
    params = ca.CAParams(n_cells=n_cells, n_lanes=1, lengths=(1, 1, 1), lambda2=lam2)
    rng = np.random.default_rng(seed)
    state = ca.init_ring(params, rho, rng)
    for _ in range(steps):
        ca.step(state, params, rng)
    return params, state, rng


def test_lambda2_changes_the_dynamics():
    """The same start and seed with lambda2 > 0 must not give the NaSch trajectory."""
    runs = [_single_lane_ring(300, lam2, 0.2, 2, 200)[1].pos.copy() for lam2 in (0.0, 0.05)]
    assert not np.array_equal(*runs)


# ------------------------------------------------------------------ next-nearest rule


def _three_cars(v_follower, v_second, lam1=0.2, lam2=0.05, scale="ratio"):
    """Follower at cell 0, its leader far ahead at speed 5, the vehicle two ahead at v_second."""
    params = ca.CAParams(
        n_cells=400,
        n_lanes=1,
        lengths=(1, 1, 1),
        p_slow=0.0,
        lambda1=lam1,
        lambda2=lam2,
        nnn_scale=scale,
        lane_change=False,
    )
    pos = np.array([0, 30, 60])
    vel = np.array([v_follower, 5, v_second])
    return params, ca.make_state(params, pos, np.zeros(3, int), np.full(3, 3), vel)


@pytest.mark.parametrize(
    "v_follower, v_second, scale, expected_drop",
    [
        (4, 0, "ratio", 1.0),  # kappa = 0.25: stimulus -1 exactly
        (3, 0, "ratio", 0.75),  # -0.75: one cell/s less with probability 0.75
        (5, 3, "ratio", 0.5),
        (5, 0, "absolute", 0.25),  # kappa = lambda2 = 0.05: 0.05 * 5
        (3, 5, "ratio", 0.0),  # faster vehicle two ahead: no stimulus
    ],
)
def test_next_nearest_braking_has_the_mean_of_eq21(v_follower, v_second, scale, expected_drop):
    """Eq. 21's next-nearest term, T2 = one step, in CA units: E[dv] = kappa (v_n+2 - v_n)."""
    params, start = _three_cars(v_follower, v_second, scale=scale)
    rng = np.random.default_rng(0)
    n = 4000
    new_v = np.empty(n)
    for i in range(n):
        state = start.copy()
        ca.step(state, params, rng)
        new_v[i] = state.vel[0]
    nasch = min(v_follower + 1, 5)  # the gap of 29 cells does not bind
    drop = nasch - new_v
    sigma = max(np.sqrt(expected_drop % 1 * (1 - expected_drop % 1) / n), 1e-12)
    assert drop.mean() == pytest.approx(expected_drop, abs=4 * sigma + 1e-12)
    assert set(np.unique(drop)) <= {np.floor(expected_drop), np.ceil(expected_drop)}


def test_next_nearest_braking_lowers_mean_speed_in_dense_traffic():
    speeds = []
    for lam2 in (0.0, 0.1):
        params, state, rng = _single_lane_ring(500, lam2, 0.25, 4, 500)
        v = 0.0
        for _ in range(1000):
            ca.step(state, params, rng)
            v += state.vel.mean()
        speeds.append(v / 1000)
    assert speeds[1] < speeds[0] - 0.02


# ------------------------------------------------------------------ lane changes


def _two_lane(pos, lane, vel, p_change=1.0, lengths=(1, 1, 1)):
    params = ca.CAParams(
        n_cells=100,
        n_lanes=2,
        lengths=lengths,
        p_slow=0.0,
        lambda2=0.0,
        p_change=p_change,
    )
    n = len(pos)
    return params, ca.make_state(params, np.array(pos), np.array(lane), np.full(n, 3), vel)


def test_hindered_vehicle_changes_to_a_free_lane():
    # car at 10 in lane 0 stuck behind a car at 12; lane 1 empty
    params, state = _two_lane([10, 12], [0, 0], np.array([3, 0]))
    ca.step(state, params, np.random.default_rng(0))
    assert state.lane[0] == 1 and state.lane[1] == 0
    assert state.n_lane_changes == 1


def test_no_change_when_the_follower_in_the_target_lane_is_too_close():
    # same, but a car in lane 1 two cells behind: back gap 1 < vmax = 5
    params, state = _two_lane([10, 12, 8], [0, 0, 1], np.array([3, 0, 0]))
    ca.step(state, params, np.random.default_rng(0))
    assert state.lane[0] == 0


def test_no_change_when_the_cells_beside_are_taken():
    # a 3-cell truck in lane 1 covering cells 9..11 sits beside the car at 10
    params = ca.CAParams(n_cells=100, n_lanes=2, lengths=(3, 1, 1), p_slow=0.0, lambda2=0.0)
    state = ca.make_state(
        params, np.array([10, 12, 11]), np.array([0, 0, 1]), np.array([3, 3, 1]), [3, 0, 0]
    )
    ca.step(state, params, np.random.default_rng(0))
    assert state.lane[0] == 0


def test_no_change_without_incentive():
    params, state = _two_lane([10, 40], [0, 0], np.array([3, 0]))
    ca.step(state, params, np.random.default_rng(0))
    assert state.lane[0] == 0


def test_lane_change_probability():
    params, start = _two_lane([10, 12], [0, 0], np.array([3, 0]), p_change=0.3)
    rng = np.random.default_rng(9)
    changes = 0
    for _ in range(2000):
        state = start.copy()
        ca.step(state, params, rng)
        changes += int(state.lane[0] == 1)
    assert changes / 2000 == pytest.approx(0.3, abs=4 * np.sqrt(0.21 / 2000))


# ------------------------------------------------------------------ initial state, seeds


@pytest.mark.parametrize("rho", [0.07, 0.15, 0.3])
def test_initial_occupancy(rho):
    params = ca.CAParams()
    state = ca.init_ring(params, rho, np.random.default_rng(1))
    covered = ca.occupied_cells(state, params).sum()
    assert covered == state.length.sum()  # no overlap
    assert abs(covered / (2 * params.n_cells) - rho) <= 3 / (2 * params.n_cells)
    mix = np.bincount(state.vtype, minlength=4)[1:] / state.n
    assert mix == pytest.approx([0.2, 0.3, 0.5], abs=0.15)


def test_same_seed_same_run_other_seed_other_run():
    def run(seed):
        params = ca.CAParams()
        rng = np.random.default_rng(seed)
        state = ca.init_ring(params, 0.15, rng)
        for _ in range(300):
            ca.step(state, params, rng)
        return np.concatenate([state.pos, state.vel, state.lane])

    assert np.array_equal(run(8), run(8))
    assert not np.array_equal(run(8), run(9))


def test_bad_parameters_name_themselves():
    with pytest.raises(ValueError, match=r"p_slow = 1.5"):
        ca.CAParams(p_slow=1.5)
    with pytest.raises(ValueError, match=r"n_lanes = 3"):
        ca.CAParams(n_lanes=3)
    with pytest.raises(ValueError, match=r"mix"):
        ca.CAParams(mix=(0.5, 0.5, 0.5))
    with pytest.raises(ValueError, match=r"occupancy = 1.2"):
        ca.init_ring(ca.CAParams(), 1.2, np.random.default_rng(0))


# ------------------------------------------------------------------ open road


def test_open_road_inflow_matches_the_arrival_rate_in_free_flow():
    params = ca.CAParams(n_cells=300, boundary="open", arrival_prob=0.1, p_slow=0.0)
    rng = np.random.default_rng(3)
    state = ca.init_ring(params, 0.0, rng)
    for _ in range(400):
        ca.step(state, params, rng)
    first = state.next_vid
    steps = 3000
    for _ in range(steps):
        ca.step(state, params, rng)
        assert not ca.overlaps(state, params)
    arrivals = (state.next_vid - first) / (steps * 2)
    assert arrivals == pytest.approx(0.1, abs=4 * np.sqrt(0.09 / (2 * steps)))


# ------------------------------------------------------------------ safety, property based


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    rho=st.floats(0.0, 0.9),
    n_lanes=st.sampled_from([1, 2]),
    lane_change=st.booleans(),
    lam2=st.sampled_from([0.0, 0.05, 0.2]),
    p=st.sampled_from([0.0, 0.25, 0.5]),
    lengths=st.sampled_from([(1, 1, 1), (3, 2, 1), (4, 2, 2)]),
    boundary=st.sampled_from(["ring", "open"]),
)
def test_vehicles_never_overlap_and_are_conserved(
    seed, rho, n_lanes, lane_change, lam2, p, lengths, boundary
):
    params = ca.CAParams(
        n_cells=120,
        n_lanes=n_lanes,
        lengths=lengths,
        p_slow=p,
        lambda2=lam2,
        lane_change=lane_change,
        boundary=boundary,
        arrival_prob=0.5,
    )
    rng = np.random.default_rng(seed)
    state = ca.init_ring(params, rho, rng)
    n0 = state.n
    assert not ca.overlaps(state, params)
    for _ in range(150):
        before = state.copy()
        ca.step(state, params, rng)
        assert not ca.overlaps(state, params)
        assert np.all((state.vel >= 0) & (state.vel <= state.vmax))
        if boundary == "ring":
            assert state.n == n0
            assert np.array_equal(state.vid, before.vid)
            assert np.array_equal(state.odo - before.odo, state.vel)
        else:
            assert np.all(np.diff(state.vid) > 0)
