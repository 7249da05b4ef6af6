"""Study metrics: smoothness as jerk, as in the paper (the second derivative of velocity, averaged over fixed
windows), and the log dimensionless jerk of the end effector's speed profile, a measure without units."""
from __future__ import annotations

import math

import numpy as np


def mean_jerk(signal: np.ndarray, dt: float, order: int, window_s: float = 1.0) -> float:
    """The ``order``-th time derivative's norm, averaged within windows of ``window_s`` and then over windows
    (0 for a signal too short to tell).

    Input axes are velocity commands, so their jerk is the second derivative (order 2); end-effector
    positions need the third (order 3).
    """
    x = np.asarray(signal, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if len(x) <= order:
        return 0.0
    d = np.linalg.norm(np.diff(x, n=order, axis=0) / dt**order, axis=1)
    n = max(1, int(round(window_s / dt)))
    return float(np.mean([w.mean() for w in np.array_split(d, max(1, math.ceil(len(d) / n)))]))


def log_dimensionless_jerk(positions: np.ndarray, dt: float) -> float:
    """−ln(T³ / v_peak² · ∫|d²v/dt²|² dt) of a T×3 path (Hogan & Sternad 2009); NaN for a path that never moves."""
    p = np.asarray(positions, dtype=float)
    if len(p) < 4:
        return math.nan
    v = np.diff(p, axis=0) / dt
    peak = float(np.max(np.linalg.norm(v, axis=1)))
    if peak < 1e-6:
        return math.nan
    jerk = np.diff(v, n=2, axis=0) / dt**2
    duration = len(p) * dt
    integral = float(np.sum(np.linalg.norm(jerk, axis=1) ** 2) * dt)
    return -math.log(max(duration**3 / peak**2 * integral, 1e-12))


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate (sound at 0 and n successes, unlike the normal one)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def holm(pvalues: list[float | None]) -> list[float | None]:
    """Holm's step-down correction of a family of p-values (None stays None: no test was possible)."""
    given = sorted((p, i) for i, p in enumerate(pvalues) if p is not None)
    out: list[float | None] = [None] * len(pvalues)
    running = 0.0
    for rank, (p, i) in enumerate(given):
        running = max(running, min(1.0, (len(given) - rank) * p))
        out[i] = running
    return out


def rank_biserial(a: np.ndarray, b: np.ndarray) -> float:
    """The matched-pairs rank-biserial correlation of a − b (Kerby 2014): the effect size of a signed-rank
    test, from −1 (b always larger) to 1 (a always larger); 0 when nothing differs."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d = d[d != 0]
    if len(d) == 0:
        return 0.0
    from scipy.stats import rankdata

    ranks = rankdata(np.abs(d))
    return float((ranks[d > 0].sum() - ranks[d < 0].sum()) / ranks.sum())
