"""How fast a goal can a reactive robot catch?  The pure-pursuit reference (docs/moving-goals.md).

An idealised pursuer moves at speed v straight at the goal's current position from t = 0
(no turning time); the goal moves in a straight line at speed f v, f < 1, at an angle a
to the initial line of sight (a = 0: straight away).  The classical pure-pursuit result
(e.g. Nahin, *Chases and Escapes*, 2007, ch. 1) gives the capture time

    t_c = (d / v) (1 + f cos a) / (1 - f^2),

d the initial gap.  For a direction uniform on the sphere (or the circle, in 2D, where
cos a is not uniform) the fraction of goals caught within T follows from the
distribution of cos a.  For the paper's robots v = v_inf = 1/sqrt(c_d): the drag of a face
is -rho c_d A (u.n) u / 2, so whatever pumps are on, the centre never translates faster than
v_inf (docs/moving-goals.md); the gap is the distance from face 1 to the goal's surface,
d = D - a1/2 - r.
"""
from __future__ import annotations

import math

import numpy as np


def capture_time(gap: float, speed: float, fraction: float, cos_a) -> np.ndarray:
    """Pure-pursuit capture time t_c (s) for gap (cm), pursuer speed (cm/s), goal speed
    ``fraction`` x pursuer speed (< 1) and cos of the goal's heading to the line of sight."""
    if not 0 <= fraction < 1:
        return np.full(np.shape(cos_a), np.inf)
    return gap / speed * (1 + fraction * np.asarray(cos_a, float)) / (1 - fraction**2)


def caught_fraction(gap: float, speed: float, fraction: float, duration: float, dim: int = 3) -> float:
    """Fraction of uniformly random goal directions caught by the pure pursuer within ``duration``."""
    if fraction >= 1:
        return 0.0
    if fraction == 0:
        return 1.0 if gap / speed <= duration else 0.0
    # t_c <= T  <=>  cos a <= c* = ((T v (1 - f^2) / d) - 1) / f
    c = ((duration * speed * (1 - fraction**2) / gap) - 1) / fraction
    c = min(1.0, max(-1.0, c))
    if dim == 3:                     # cos a uniform on [-1, 1]
        return (c + 1) / 2
    return 1 - math.acos(c) / math.pi   # a uniform on [0, pi)


def largest_speed(gap: float, speed: float, duration: float, at_least: float = 0.9, dim: int = 3) -> float:
    """The largest goal speed fraction f at which the pure pursuer catches >= ``at_least`` of the goals."""
    lo, hi = 0.0, 1.0
    if caught_fraction(gap, speed, 0.0, duration, dim) < at_least:
        return 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if caught_fraction(gap, speed, mid, duration, dim) >= at_least:
            lo = mid
        else:
            hi = mid
    return lo
