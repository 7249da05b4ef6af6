"""Study metrics: smoothness as jerk, as in the paper (the second derivative of velocity, averaged)."""
from __future__ import annotations

import numpy as np


def mean_jerk(signal: np.ndarray, dt: float, order: int) -> float:
    """Mean norm of the ``order``-th time derivative of a T×d signal (0 for a signal too short to tell).

    Input axes are velocity commands, so their jerk is the second derivative (order 2); end-effector
    positions need the third (order 3).
    """
    x = np.asarray(signal, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if len(x) <= order:
        return 0.0
    d = np.diff(x, n=order, axis=0) / dt**order
    return float(np.mean(np.linalg.norm(d, axis=1)))
