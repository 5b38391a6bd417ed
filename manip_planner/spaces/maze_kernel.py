"""Compiled (numba) checks of the 2D point robot: state validity, exact segment tests and the APF repulsion.

Circles are rows ``(x, y, radius)``, rectangles rows ``(x_min, y_min, x_max, y_max)``, map units. A
point on an obstacle's boundary counts as inside (as the maze's numpy path does).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def point_free(x, y, width, height, circles, rects):
    """True when ``(x, y)`` is on the map and outside every obstacle."""
    if not (0.0 <= x <= width and 0.0 <= y <= height):
        return False
    for i in range(circles.shape[0]):
        dx, dy = x - circles[i, 0], y - circles[i, 1]
        if dx * dx + dy * dy <= circles[i, 2] * circles[i, 2]:
            return False
    for i in range(rects.shape[0]):
        if rects[i, 0] <= x <= rects[i, 2] and rects[i, 1] <= y <= rects[i, 3]:
            return False
    return True


@njit(cache=True)
def segment_free(ax, ay, bx, by, width, height, circles, rects):
    """Exact test of the segment ``a -> b`` against every obstacle (the map is convex: in-bounds ends suffice)."""
    if not (0.0 <= ax <= width and 0.0 <= bx <= width and 0.0 <= ay <= height and 0.0 <= by <= height):
        return False
    dx, dy = bx - ax, by - ay
    dd = dx * dx + dy * dy
    for i in range(circles.shape[0]):
        cx, cy, r = circles[i, 0], circles[i, 1], circles[i, 2]
        t = ((cx - ax) * dx + (cy - ay) * dy) / dd if dd > 0.0 else 0.0
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        ex, ey = ax + t * dx - cx, ay + t * dy - cy
        if ex * ex + ey * ey <= r * r:
            return False
    for i in range(rects.shape[0]):
        t_in, t_out = 0.0, 1.0
        hit = True
        for axis in range(2):
            a = ax if axis == 0 else ay
            d = dx if axis == 0 else dy
            lo, hi = rects[i, axis], rects[i, axis + 2]
            if d == 0.0:
                if a < lo or a > hi:
                    hit = False
                    break
                continue
            t1, t2 = (lo - a) / d, (hi - a) / d
            if t1 > t2:
                t1, t2 = t2, t1
            if t1 > t_in:
                t_in = t1
            if t2 < t_out:
                t_out = t2
            if t_in > t_out:
                hit = False
                break
        if hit and t_in <= t_out:
            return False
    return True


@njit(cache=True)
def segments_free(a, b, width, height, circles, rects, out):
    """:func:`segment_free` for the rows of ``a`` and ``b`` ``(M, 2)``, into ``out`` ``(M,)``."""
    for k in range(a.shape[0]):
        out[k] = segment_free(a[k, 0], a[k, 1], b[k, 0], b[k, 1], width, height, circles, rects)


@njit(cache=True)
def repulsion(x, y, influence_radius, circles, rects):
    """Khatib repulsion ``sum (1/d - 1/R) / d^2 * n`` over obstacles nearer than R (see :meth:`Maze2D.repulsion`)."""
    fx = fy = 0.0
    inv_r = 1.0 / influence_radius
    for i in range(circles.shape[0]):
        vx, vy = x - circles[i, 0], y - circles[i, 1]
        n = math.sqrt(vx * vx + vy * vy)
        d = n - circles[i, 2]
        if d < influence_radius and n > 1e-9:  # no direction at (or next to) the centre
            d = d if d > 1e-6 else 1e-6
            mag = (1.0 / d - inv_r) / (d * d * n)
            fx += mag * vx
            fy += mag * vy
    for i in range(rects.shape[0]):
        x0, y0, x1, y1 = rects[i, 0], rects[i, 1], rects[i, 2], rects[i, 3]
        vx = x - (x0 if x < x0 else (x1 if x > x1 else x))
        vy = y - (y0 if y < y0 else (y1 if y > y1 else y))
        n = math.sqrt(vx * vx + vy * vy)
        if n < influence_radius and n > 1e-9:  # on the boundary: no direction
            d = n if n > 1e-6 else 1e-6
            mag = (1.0 / d - inv_r) / (d * d * n)
            fx += mag * vx
            fy += mag * vy
    return fx, fy


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel once."""
    c = np.zeros((1, 3))
    r = np.zeros((1, 4))
    point_free(1.0, 1.0, 2.0, 2.0, c, r)
    segment_free(1.0, 1.0, 1.5, 1.5, 2.0, 2.0, c, r)
    segments_free(np.ones((1, 2)), np.ones((1, 2)), 2.0, 2.0, c, r, np.zeros(1, dtype=np.bool_))
    repulsion(1.0, 1.0, 1.0, c, r)


__all__ = ["point_free", "repulsion", "segment_free", "segments_free", "warm_up"]
