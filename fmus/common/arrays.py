"""Small array helpers for the per-step hot paths of the physics modules.

Every FMU step calls these a few times on arrays of a handful of values, where numpy's
per-call overhead, not the arithmetic, is the cost: ``np.clip`` checks its bounds against the
dtype's limits on each call and costs about ten ufunc calls.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def clip(a: Any, lo: Any, hi: Any) -> np.ndarray:
    """``np.clip(a, lo, hi)`` as two ufuncs (same values, NaN propagates the same way)."""
    return np.minimum(np.maximum(a, lo), hi)
