"""Verification cases through the real FMUs and the master, against closed forms.

- Frýba (1972): a constant force crossing a simply supported beam; max mid-span deflection
  while the force is on the span over PL³/48EI, benchmarks.md table (100-mode series).
- A force crawling over the 5-span bridge: the dynamic mid-span deflections equal the exact
  static solution (the bridge's own full-stiffness solve, itself checked against pycba in
  tests/unit/test_bridge_continuous.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.simulate import simulate
from orchestrator.studies.catalogue import ssv
from orchestrator.studies.systems import FRYBA_LOAD, crawl_system, fryba_system

FRYBA_DAF = {0.1: 1.097, 0.2: 1.065, 0.5: 1.705, 0.62: 1.732, 1.0: 1.548}


@pytest.mark.parametrize("alpha", sorted(FRYBA_DAF))
def test_fryba_moving_force_daf(alpha):
    p = ssv("bridge_single_25m")
    static = FRYBA_LOAD * 25.0**3 / (48 * p["E"] * p["Iy"])
    data = simulate(fryba_system(alpha), ["bridge.span[1].w_mid"])
    daf = np.max(-data["bridge.span[1].w_mid"]) / static
    print(f"alpha {alpha}: DAF {daf:.4f} vs {FRYBA_DAF[alpha]}")
    assert daf == pytest.approx(FRYBA_DAF[alpha], rel=5e-3)


@pytest.mark.slow
def test_crawling_force_reproduces_static_solution_on_five_spans():
    names = [f"bridge.span[{j}].w_mid" for j in range(1, 6)]
    data = simulate(crawl_system(), names + [n + "_static" for n in names])
    for name in names:
        dynamic, static = data[name], data[name + "_static"]
        error = np.max(np.abs(dynamic - static)) / np.max(np.abs(static))
        print(f"{name}: max |w - w_static| / max |w_static| = {error:.2e}")
        assert error < 5e-3
