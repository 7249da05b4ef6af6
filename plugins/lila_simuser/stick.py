"""The inputs a simulated operator chooses among: a stick's directions and deflections, the same for every
operator and every method."""
from __future__ import annotations

import math


def candidates(n: int, directions: int) -> list[tuple[float, ...]]:
    """For a 1-axis input six values both ways; for more, ``directions`` directions × 3 deflections of the first
    two axes, and each further axis on its own, both ways."""
    if n == 1:
        return [(-1.0,), (-0.5,), (-0.2,), (0.2,), (0.5,), (1.0,)]
    out = []
    for k in range(directions):
        a = 2 * math.pi * k / directions
        for r in (0.25, 0.6, 1.0):
            v = [0.0] * n
            v[0], v[1] = r * math.cos(a), r * math.sin(a)
            out.append(tuple(v))
    for axis in range(2, n):
        for r in (-1.0, -0.5, -0.2, 0.2, 0.5, 1.0):
            v = [0.0] * n
            v[axis] = r
            out.append(tuple(v))
    return out
