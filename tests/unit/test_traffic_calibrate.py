"""The traffic calibration: its ensemble engine, the shipped parameter sets, the fit, a re-run.

References: ``ca.step`` and ``measure.bridge_speed_statistics`` (the automaton the FMU runs)
for the ensemble engine; the paper's table 1 (/work/shared/reference/paper_results.md) and
the FMU's own parameter path (SSV -> ``TrafficConfig.from_parameters``) for the sets.
"""

from __future__ import annotations

import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fmus.traffic import ca, calibrate, ensemble, measure
from fmus.traffic.model import TrafficConfig
from orchestrator.ssp import read_ssv

REPO = Path(__file__).resolve().parents[2]
SSV_DIR = REPO / "ssp" / "params"
PAPER = {0.07: (94.31, 15.58), 0.15: (85.56, 24.42), 0.30: (50.32, 39.76)}  # table 1, km/h


# ------------------------------------------------------------------ the ensemble engine


def _mixed_configs(n_lanes: int) -> list[TrafficConfig]:
    """Replicas that differ in every parameter the engine handles per replica."""
    base = TrafficConfig(n_lanes=n_lanes, warmup_factor=0.0)
    return [
        replace(base, occupancy=0.07, seed=1),
        replace(base, occupancy=0.30, seed=2, vmax=(3, 4, 5), lengths=(4, 2, 1), p_slow=0.45),
        replace(base, occupancy=0.20, seed=3, lambda2=0.0, p_slow=0.0),  # no draws in 3, 4
        replace(base, occupancy=0.15, seed=4, lane_change=False, p_change=1.0),
        replace(base, occupancy=0.25, seed=5, occupancy_definition="vehicles", p_change=0.2),
        replace(base, occupancy=0.40, seed=6, nnn_scale="absolute", lengths=(1, 1, 1)),
        replace(base, occupancy=0.003, seed=7),  # one vehicle: its own leader
    ]


@pytest.mark.parametrize("n_lanes", [2, 1])
def test_ensemble_is_ca_step_draw_for_draw(n_lanes):
    cfgs = _mixed_configs(n_lanes)
    ens = ensemble.Ensemble(cfgs)
    refs = []
    for c in cfgs:
        rng = np.random.default_rng(c.seed)
        refs.append((ca.init_ring(c.ca_params(), c.occupancy, rng), c.ca_params(), rng))
    for t in range(400):  # more than one block of pre-drawn random numbers
        ens.step()
        for r, (state, params, rng) in enumerate(refs):
            ca.step(state, params, rng)
            got = ens.replica_state(r)
            for key in ("pos", "vel", "lane"):
                assert np.array_equal(got[key], getattr(state, key)), (t, r, key)
    changes = sum(state.n_lane_changes for state, _, _ in refs)
    assert (changes > 100) == (n_lanes == 2)  # the lane-change path was exercised


def test_ensemble_statistics_are_measure_s():
    cfgs = [replace(c, warmup_factor=0.5) for c in _mixed_configs(2)[:3]]
    got = ensemble.bridge_speed_statistics(cfgs, 200)
    for c, g in zip(cfgs, got, strict=True):
        ref = measure.bridge_speed_statistics(c, 200)
        assert g["samples"] == ref["samples"] > 0 and g["vehicles"] == ref["vehicles"]
        assert g["mean"] == pytest.approx(ref["mean"], rel=1e-12)
        assert g["std"] == pytest.approx(ref["std"], rel=1e-9)


def test_ensemble_refuses_what_it_does_not_run():
    with pytest.raises(ValueError, match="boundary = 'open' must be 'ring'"):
        ensemble.Ensemble([TrafficConfig(boundary="open")])
    with pytest.raises(ValueError, match="rings differ"):
        ensemble.Ensemble([TrafficConfig(), TrafficConfig(bridge_length=400.0)])


# ------------------------------------------------------------------ the occupancy reading


def test_occupancy_read_as_vehicles_per_cell():
    params = ca.CAParams(occupancy_definition="vehicles")
    state = ca.init_ring(params, 0.30, np.random.default_rng(1))
    assert state.n == round(0.30 * 2 * params.n_cells)
    assert not ca.overlaps(state, params)
    cover = ca.CAParams()  # the default reading: share of the cells covered
    assert ca.init_ring(cover, 0.30, np.random.default_rng(1)).length.sum() == pytest.approx(
        0.30 * 2 * cover.n_cells, abs=3
    )
    with pytest.raises(ValueError, match="occupancy_definition = 'density' must be one of"):
        ca.CAParams(occupancy_definition="density")
    cfg = TrafficConfig.from_parameters({"occupancy_definition": "Vehicles"})
    assert cfg.ca_params().occupancy_definition == "vehicles"


def test_vehicles_that_do_not_fit_are_an_error():
    params = ca.CAParams(occupancy_definition="vehicles", lengths=(4, 4, 4))
    with pytest.raises(ValueError, match="occupancy = 0.3 does not fit"):
        ca.init_ring(params, 0.3, np.random.default_rng(1))


# ------------------------------------------------------------------ the shipped sets


def _config(name: str, **extra) -> TrafficConfig:
    return TrafficConfig.from_parameters({**read_ssv(SSV_DIR / f"{name}.ssv"), **extra})


def test_uncalibrated_set_is_the_fmu_defaults():
    assert _config("traffic_uncalibrated") == TrafficConfig()
    assert (
        read_ssv(SSV_DIR / "traffic_uncalibrated.ssv").keys()
        == read_ssv(SSV_DIR / "traffic_paper.ssv").keys()
    )


def test_calibrated_set_is_within_the_searched_ranges_and_keeps_the_paper_s_values():
    cfg = _config("traffic_paper")
    cfg.validate()
    assert cfg.vmax[0] in (3, 4) and cfg.vmax[1] in (3, 4, 5) and cfg.vmax[2] in (4, 5)
    assert cfg.vmax[0] <= cfg.vmax[1] <= cfg.vmax[2] <= 5  # never above 135 km/h
    assert cfg.lengths[0] in (2, 3, 4) and cfg.lengths[1] in (1, 2) and cfg.lengths[2] == 1
    assert 0.10 <= cfg.p_slow <= 0.50 and 0.2 <= cfg.p_change <= 1.0
    d = TrafficConfig()
    for name in ("lambda1", "lambda2", "mix", "cell_length", "warmup_factor", "n_cells"):
        assert getattr(cfg, name) == getattr(d, name), name
    text = (SSV_DIR / "traffic_paper.ssv").read_text()
    assert text.count("<!--") == 1 + len(read_ssv(SSV_DIR / "traffic_paper.ssv"))


def test_study_and_cli_use_the_calibrated_set_by_default():
    from orchestrator.studies.systems import TRAFFIC_ZONE, traffic_parameters

    paper = read_ssv(SSV_DIR / "traffic_paper.ssv")
    chosen = traffic_parameters(0.15, 4)
    assert {k: chosen[k] for k in paper} == paper
    assert chosen["occupancy"] == 0.15 and chosen["seed"] == 4
    old = TrafficConfig.from_parameters(
        traffic_parameters(0.15, 4, traffic_set="traffic_uncalibrated")
    )
    zone = dict(zip(("zone_start", "zone_end"), TRAFFIC_ZONE, strict=True))
    assert old == replace(TrafficConfig(), occupancy=0.15, seed=4, **zone)


# ------------------------------------------------------------------ the fit


def _recorded_fit() -> dict[float, tuple[float, float, float, float]]:
    """Per occupancy: mean, its seed spread, std, its seed spread (km/h) from the set's header."""
    header = (SSV_DIR / "traffic_paper.ssv").read_text().split("-->")[0]
    found = re.findall(
        r"rho (\d\.\d\d): ([\d.]+) ± ([\d.]+) \([^)]*\) / ([\d.]+) ± ([\d.]+) \([^)]*\)", header
    )
    assert len(found) == 3, header
    return {float(r): tuple(map(float, v)) for r, *v in found}


@pytest.fixture(scope="module")
def new_seeds():
    """The calibrated set through the FMU's parameter path, on seeds the search never saw,
    measured as the paper measures (its warm-up, one hour): {rho: [(mean, std) per seed]}."""
    rhos = tuple(PAPER)
    seeds = (7, 8, 9)
    cfgs = [_config("traffic_paper", occupancy=r, seed=s) for r in rhos for s in seeds]
    assert all(c.warmup_steps == 6300 for c in cfgs)
    stats = ensemble.bridge_speed_statistics(cfgs, 3600)
    per = np.array([[s["mean"], s["std"]] for s in stats]).reshape(3, 3, 2) * 3.6
    return dict(zip(rhos, per, strict=True))


def test_calibrated_set_reproduces_its_fit_within_the_seed_spread(new_seeds):
    fit = _recorded_fit()
    for rho, per_seed in new_seeds.items():
        mean, mean_sd, std, std_sd = fit[rho]
        for k, (value, sd) in enumerate(((mean, mean_sd), (std, std_sd))):
            new = per_seed[:, k]
            # a 6-seed and a 3-seed mean: their difference has the standard deviation
            # sqrt(sd_fit^2 / 6 + sd_new^2 / 3); allowed: 3 of them (+ 0.2 km/h, since a
            # spread estimated from a few seeds can come out near zero)
            allowed = 3 * np.sqrt(sd**2 / 6 + new.std(ddof=1) ** 2 / 3) + 0.2
            assert abs(new.mean() - value) <= allowed, (rho, k, new, value, allowed)


def test_calibrated_speed_falls_and_spread_grows_with_occupancy(new_seeds):
    means = [v[:, 0].mean() for v in new_seeds.values()]
    stds = [v[:, 1].mean() for v in new_seeds.values()]
    assert means[0] > means[1] > means[2]
    assert stds[0] < stds[1] < stds[2]
    # every seed on its own, too
    assert np.all(np.diff([v[:, 0] for v in new_seeds.values()], axis=0) < 0)
    assert np.all(np.diff([v[:, 1] for v in new_seeds.values()], axis=0) > 0)


def test_objective_is_zero_at_the_paper_and_counts_tolerances():
    pm = np.array([v[0] for v in PAPER.values()])
    ps = np.array([v[1] for v in PAPER.values()])
    z = calibrate.residuals_over_tolerance(pm, ps)
    assert np.all(z == 0.0)
    z = calibrate.residuals_over_tolerance(pm * 1.05, ps * 0.8)
    assert z == pytest.approx([1.0, -1.0] * 3)


@pytest.mark.slow
def test_calibration_rerun_writes_the_shipped_files(tmp_path):
    """``python -m fmus.traffic.calibrate`` from scratch gives the shipped sets byte for byte."""
    done = subprocess.run(
        [sys.executable, "-m", "fmus.traffic.calibrate", "--out", str(tmp_path), "--quiet"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    for name in ("traffic_paper.ssv", "traffic_uncalibrated.ssv"):
        assert (tmp_path / name).read_bytes() == (SSV_DIR / name).read_bytes(), name
    assert "| 0.15 | 85.56 / 24.42 |" in done.stdout
