"""Numba kernels for track queries: locate, to_world, headings and edge ray casts.

Every kernel takes the track's sampled arrays as its trailing arguments, in the order
`TrackGeometry.arrays()` returns them (see `ARRAY_NAMES`), so callers write
`kernels.locate(x, y, hint, *track.arrays())`.

Model: between samples i and i+1 the centreline is the circular arc that starts at sample i with
its heading and turns by the heading difference to sample i+1 (curvature k_i). TORCS tracks are
made of straights and arcs, so inside a sub-segment this model is exact; `to_world` and `locate`
are exact inverses of each other. Edges for ray casts are the polylines through the sampled edge
points (chord error below 1 mm for ds <= 1 m and radii >= 20 m).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

ARRAY_NAMES = ("s", "x", "y", "z", "heading", "curvature", "left_x", "left_y", "right_x", "right_y")
HINT_RADIUS = 50.0  # a hint whose sample is farther than this from the point is ignored, m
MAX_WALK = 64  # iterations of the local search before falling back to the global one


@njit(cache=True)
def wrap_angle(angle: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return angle - 2.0 * math.pi * math.ceil((angle - math.pi) / (2.0 * math.pi))


@njit(cache=True)
def _interval_curvature(i, s, heading):
    n = heading.shape[0]
    j = i + 1 if i + 1 < n else 0
    return wrap_angle(heading[j] - heading[i]) / (s[1] - s[0])


@njit(cache=True)
def _sample_index(s_query, s):
    """Sample index and offset past it for a distance from start, wrapped to the lap."""
    n = s.shape[0]
    ds = s[1] - s[0]
    length = n * ds
    s_query = s_query % length
    i = int(s_query / ds)
    if i >= n:
        i = n - 1
    return i, s_query - i * ds


@njit(cache=True)
def to_world(s_query, lateral, s, x, y, z, heading, curvature, left_x, left_y, right_x, right_y):
    """(x, y, heading) of the point at distance `s_query` from start and `lateral` (+left)."""
    i, t = _sample_index(s_query, s)
    k = _interval_curvature(i, s, heading)
    kt = k * t
    if abs(kt) < 1e-6:
        along = t * (1.0 - kt * kt / 6.0)
        across = t * kt / 2.0
    else:
        along = math.sin(kt) / k
        across = (1.0 - math.cos(kt)) / k
    c = math.cos(heading[i])
    sn = math.sin(heading[i])
    theta = heading[i] + kt
    px = x[i] + along * c - across * sn - lateral * math.sin(theta)
    py = y[i] + along * sn + across * c + lateral * math.cos(theta)
    return px, py, wrap_angle(theta)


@njit(cache=True)
def heading_at(s_query, s, x, y, z, heading, curvature, left_x, left_y, right_x, right_y):
    i, t = _sample_index(s_query, s)
    return wrap_angle(heading[i] + _interval_curvature(i, s, heading) * t)


@njit(cache=True)
def curvature_at(s_query, s, x, y, z, heading, curvature, left_x, left_y, right_x, right_y):
    """Curvature (1/m, + left) of the sample interval holding `s_query`."""
    i, _ = _sample_index(s_query, s)
    return _interval_curvature(i, s, heading)


@njit(cache=True)
def z_at(s_query, s, x, y, z, heading, curvature, left_x, left_y, right_x, right_y):
    """Centreline elevation, linear between samples."""
    i, t = _sample_index(s_query, s)
    j = i + 1 if i + 1 < z.shape[0] else 0
    return z[i] + (z[j] - z[i]) * t / (s[1] - s[0])


@njit(cache=True)
def _project(i, px, py, s, x, y, heading):
    """Offset along interval i's arc and lateral offset of a point, from sample i."""
    k = _interval_curvature(i, s, heading)
    dx = px - x[i]
    dy = py - y[i]
    c = math.cos(heading[i])
    sn = math.sin(heading[i])
    a = dx * c + dy * sn
    b = -dx * sn + dy * c
    if k == 0.0:
        return a, b
    q = math.hypot(a * k, 1.0 - b * k)
    t = math.atan2(a * k, 1.0 - b * k) / k
    lateral = (2.0 * b - k * (a * a + b * b)) / (1.0 + q)
    return t, lateral


@njit(cache=True)
def nearest_sample(px, py, x, y):
    """Index of the centreline sample closest to a point (global search)."""
    best = 0
    best_d2 = np.inf
    for i in range(x.shape[0]):
        d2 = (px - x[i]) ** 2 + (py - y[i]) ** 2
        if d2 < best_d2:
            best_d2 = d2
            best = i
    return best


@njit(cache=True)
def _walk(i, px, py, s, x, y, heading):
    """Local search from sample i for the interval whose arc spans the point's projection.

    Returns (converged, index, offset past the sample, lateral).
    """
    n = x.shape[0]
    ds = s[1] - s[0]
    last = 0
    for _ in range(MAX_WALK):
        t, lateral = _project(i, px, py, s, x, y, heading)
        if 0.0 <= t < ds:
            return True, i, t, lateral
        step = int(math.floor(t / ds))
        if last != 0 and (step > 0) != (last > 0):
            if abs(step) == 1 and abs(last) == 1:
                # Between two intervals' normal fans (the outside of a sampled corner): clamp.
                if step > 0:
                    i = i + 1 if i + 1 < n else 0
                t, lateral = _project(i, px, py, s, x, y, heading)
                return True, i, 0.0, lateral
            step = max(1, min(abs(step), abs(last) // 2)) * (1 if step > 0 else -1)
        step = max(-(n // 2), min(n // 2, step))
        i = (i + step) % n
        last = step
    t, lateral = _project(i, px, py, s, x, y, heading)
    return False, i, t, lateral


@njit(cache=True)
def locate(px, py, hint, s, x, y, z, heading, curvature, left_x, left_y, right_x, right_y):
    """(distance from start in [0, length), lateral +left, sample index for the next hint).

    Starts from `hint` (the index a previous call returned; -1 for none) and falls back to the
    nearest sample when the hint is missing, far away or does not converge.
    """
    n = x.shape[0]
    ds = s[1] - s[0]
    converged = False
    i = 0
    t = 0.0
    lateral = 0.0
    if 0 <= hint < n and (px - x[hint]) ** 2 + (py - y[hint]) ** 2 <= HINT_RADIUS**2:
        converged, i, t, lateral = _walk(hint, px, py, s, x, y, heading)
    if not converged:
        converged, i, t, lateral = _walk(nearest_sample(px, py, x, y), px, py, s, x, y, heading)
    dist = i * ds + min(max(t, 0.0), ds)
    if dist >= n * ds:
        dist -= n * ds
    return dist, lateral, i


@njit(cache=True)
def _cross_section_side(j, px, py, left_x, left_y, right_x, right_y):
    """Signed distance-like value: > 0 when the point is ahead of cross-section j."""
    vx = left_x[j] - right_x[j]
    vy = left_y[j] - right_y[j]
    return (px - right_x[j]) * vy - (py - right_y[j]) * vx


@njit(cache=True)
def _ray_segment(px, py, dx, dy, ax, ay, bx, by):
    """Ray parameter t where p + t*d crosses segment a-b, or -1 when it does not."""
    ex = bx - ax
    ey = by - ay
    den = dx * ey - dy * ex
    if abs(den) < 1e-12:
        return -1.0
    wx = ax - px
    wy = ay - py
    t = (wx * ey - wy * ex) / den
    u = (wx * dy - wy * dx) / den
    if u < -1e-9 or u > 1.0 + 1e-9:
        return -1.0
    return t


@njit(cache=True)
def _march(px, py, dx, dy, max_range, quad, left_x, left_y, right_x, right_y):
    """Distance along a ray to the first main-track edge, walking the quads between samples."""
    n = left_x.shape[0]
    entry = -1  # side of the current quad the ray came in through: 2 front, 3 back
    t_in = 0.0
    for _ in range(n):
        j = quad
        k = j + 1 if j + 1 < n else 0
        best_t = np.inf
        best_side = -1
        for side in range(4):
            if side == entry:
                continue
            if side == 0:
                t = _ray_segment(px, py, dx, dy, left_x[j], left_y[j], left_x[k], left_y[k])
            elif side == 1:
                t = _ray_segment(px, py, dx, dy, right_x[j], right_y[j], right_x[k], right_y[k])
            elif side == 2:
                t = _ray_segment(px, py, dx, dy, right_x[k], right_y[k], left_x[k], left_y[k])
            else:
                t = _ray_segment(px, py, dx, dy, right_x[j], right_y[j], left_x[j], left_y[j])
            if t >= t_in - 1e-9 and t < best_t:
                best_t = t
                best_side = side
        if best_side < 0:
            return t_in
        if best_t >= max_range:
            return max_range
        if best_side <= 1:
            return best_t
        if best_side == 2:
            quad = k
            entry = 3
        else:
            quad = j - 1 if j > 0 else n - 1
            entry = 2
        t_in = best_t
    return max_range


@njit(cache=True)
def ray_distances(
    px, py, directions, max_range, hint, s, x, y, z, heading, curvature, left_x, left_y, right_x, right_y
):
    """Distance along each world direction (rad) to the main-track edge, capped at max_range.

    -1 for every ray when the point is off the main track (as SCR's track sensor reports).
    """
    out = np.full(directions.shape[0], -1.0)
    n = x.shape[0]
    _, lateral, i = locate(px, py, hint, s, x, y, z, heading, curvature, left_x, left_y, right_x, right_y)
    half_width = 0.5 * math.hypot(left_x[i] - right_x[i], left_y[i] - right_y[i])
    if abs(lateral) > half_width:
        return out
    # The quad between cross-sections i and i+1 that holds the point.
    for _ in range(8):
        if _cross_section_side(i, px, py, left_x, left_y, right_x, right_y) < 0.0:
            i = i - 1 if i > 0 else n - 1
        elif _cross_section_side(i + 1 if i + 1 < n else 0, px, py, left_x, left_y, right_x, right_y) >= 0.0:
            i = i + 1 if i + 1 < n else 0
        else:
            break
    for r in range(directions.shape[0]):
        out[r] = _march(
            px, py, math.cos(directions[r]), math.sin(directions[r]), max_range, i, left_x, left_y, right_x, right_y
        )
    return out
