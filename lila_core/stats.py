"""Small timing statistics for the loop's self-measurement and the benchmarks."""
from __future__ import annotations

import numpy as np


def percentile_ms(seconds: list[float], q: float) -> float:
    """The q-th percentile of a list of durations, in milliseconds (0 for an empty list)."""
    return float(np.percentile(np.asarray(seconds), q) * 1000.0) if seconds else 0.0
