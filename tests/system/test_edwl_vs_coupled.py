"""EDWL against fully coupled on one CA traffic realisation, both through the real master.

The comparison of issue 7 as a test. The database is the session's one-speed database of the
5-span bridge (every vehicle's single-vehicle run at 37.5 m/s: the truck's coupled with the
bridge, the quarter cars' over a rigid deck). With the automaton's
random slowing off (p_slow = 0), free traffic (ρ = 0.07) drives mostly at that speed, so a
vehicle's EDWL loads are mostly its own database run's; what is left between the two paths is
what EDWL neglects by construction (the vehicles' coupling through the deck, lane changes) and,
for vehicles held below 37.5 m/s by a leader, the one-speed database's crude speed
interpolation (loads scaled linearly to zero at rest). The coupled run is the independent
reference; measured here: -0.95, +3.22, -2.69, +3.55, +1.53 % on spans 1-5 (-0.9, +3.2,
-2.7, +3.5, +1.5 % when the quarter cars' runs crossed the bridge). On the quick database
(15-37.5 m/s) the same comparison gives at most 0.18 % (scripts/compare_edwl.py --jitter,
docs/traffic_on_bridge.md §7); with the CA's default slowing the error of one realisation is
larger, and the script states it. The tolerance, 5 %, catches wiring faults (a lost or doubled
vehicle, a wrong lane or position: tens of percent), not the method's own error.
"""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.simulate import simulate
from orchestrator.studies.catalogue import FIVE_SPANS
from orchestrator.studies.systems import (
    traffic_parameters,
    traffic_record_patterns,
    traffic_slots,
    traffic_system,
)

pytestmark = pytest.mark.slow

STOP = 16.0  # s: the vehicles on the deck at t = 0 (static start in the coupled path) have left
T_FROM = 8.0  # s: maxima after the start
TOLERANCE = 0.05  # of each span's max deflection (module docstring)


def run(path: str, database, road) -> dict[str, np.ndarray]:
    overrides = {"p_slow": 0.0}
    # every vehicle's speed limit 37.5 m/s, the database's speed (the calibrated set has 30)
    rules = "traffic_uncalibrated"
    slots = traffic_slots({**traffic_parameters(0.07, 3, traffic_set=rules), **overrides}, STOP)
    step = 1e-3 if path == "coupled" else 5e-3
    builder = traffic_system(f"free_{path}", rho=0.07, seed=3, path=path, road=road,
                             database=database, stop=STOP, step=step, n_slots=slots,
                             traffic_overrides=overrides, traffic_set=rules)  # fmt: skip
    run = simulate(builder, traffic_record_patterns())
    return {k: v[run.times >= T_FROM - 1e-12] for k, v in run.data.items()}


def test_edwl_max_deflections_match_coupled_free_traffic(one_speed_database):
    database, road = one_speed_database
    coupled, edwl = run("coupled", database, road), run("edwl", database, road)
    errors = {}
    for j in range(1, len(FIVE_SPANS) + 1):
        rs_c = np.max(np.abs(coupled[f"bridge_static.span[{j}].w_mid_static"]))
        rs_e = np.max(np.abs(edwl[f"bridge_static.span[{j}].w_mid_static"]))
        # the same traffic through the same static chain (sampled at 1 and 5 ms)
        assert rs_e == pytest.approx(rs_c, rel=2e-3)
        rd_c = np.max(np.abs(coupled[f"bridge.span[{j}].w_mid"]))
        rd_e = np.max(np.abs(edwl[f"bridge.span[{j}].w_mid"]))
        assert rd_c > 1e-4, f"span {j}: no traffic on it"
        errors[j] = rd_e / rd_c - 1.0
    shown = ", ".join(f"span {j}: {e:+.2%}" for j, e in errors.items())
    print(f"EDWL against coupled, max deflection: {shown}")
    assert max(abs(e) for e in errors.values()) <= TOLERANCE, shown
