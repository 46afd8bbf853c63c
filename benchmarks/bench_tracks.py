"""Track queries and parsing: the simulator locates every car each 2 ms physics step, the SCR
track sensor casts 19 rays per control step, and load_track parses TORCS's largest tracks."""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from torcs_lerobot.tracks import kernels, load_track, parse_track_xml
from torcs_lerobot.tracks.loading import torcs_tracks, track_path

TARGET_LOCATE_METHOD_US = 10.0  # Python-level call with a hint
TARGET_LOCATE_KERNEL_US = 1.0  # from inside other numba code
TARGET_RAYS_19_US = 100.0  # one SCR track sensor reading
TARGET_PARSE_ALL_TORCS_S = 10.0  # all 38 tracks, uncached


@njit(cache=True)
def _follow_path(xs, ys, arrays):
    """Locate each point of a driven path with the previous answer as hint (the simulator's loop)."""
    s, x, y, z, heading, curvature, left_x, left_y, right_x, right_y = arrays
    hint = -1
    total = 0.0
    for k in range(xs.shape[0]):
        dist, lateral, hint = kernels.locate(
            xs[k], ys[k], hint, s, x, y, z, heading, curvature, left_x, left_y, right_x, right_y
        )
        total += lateral
    return total


def _per_call_us(fn, calls: int) -> float:
    fn()  # warm-up / compile
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - start) / calls * 1e6


def run() -> dict:
    track = load_track("tl-street")
    # A car path: 0.05 m apart (25 m/s at 2 ms), weaving between the lanes.
    path_s = np.arange(0.0, track.length, 0.05)
    path = np.array([track.to_world(s, 3.0 * math.sin(s / 50.0))[:2] for s in path_s])
    xs, ys = np.ascontiguousarray(path[:, 0]), np.ascontiguousarray(path[:, 1])
    arrays = track.arrays()
    _follow_path(xs[:10], ys[:10], arrays)
    start = time.perf_counter()
    _follow_path(xs, ys, arrays)
    locate_kernel_us = (time.perf_counter() - start) / len(xs) * 1e6

    x, y = xs[1000], ys[1000]
    hint = track.locate(x, y)[2]
    locate_method_us = _per_call_us(lambda: track.locate(x, y, hint), 20_000)
    locate_global_us = _per_call_us(lambda: track.locate(x, y), 2_000)
    to_world_us = _per_call_us(lambda: track.to_world(500.0, 1.5), 20_000)
    angles = np.radians(np.linspace(-90, 90, 19))
    rays_us = _per_call_us(lambda: track.ray_distances(x, y, angles, hint=hint), 2_000)

    names = torcs_tracks()
    start = time.perf_counter()
    for name in names:
        parse_track_xml(track_path(name))
    parse_all_s = time.perf_counter() - start
    spring_s = None
    if "road/spring" in names:
        start = time.perf_counter()
        parse_track_xml(track_path("road/spring"))
        spring_s = time.perf_counter() - start

    return {
        "track": track.name,
        "samples": track.n,
        "locate_kernel_us": locate_kernel_us,
        "locate_method_us": locate_method_us,
        "locate_global_us": locate_global_us,
        "to_world_method_us": to_world_us,
        "ray_distances_19_us": rays_us,
        "parse_all_torcs_tracks_s": parse_all_s,
        "torcs_tracks_parsed": len(names),
        "parse_spring_s": spring_s,
        "targets": {
            "locate_kernel_us": TARGET_LOCATE_KERNEL_US,
            "locate_method_us": TARGET_LOCATE_METHOD_US,
            "ray_distances_19_us": TARGET_RAYS_19_US,
            "parse_all_torcs_tracks_s": TARGET_PARSE_ALL_TORCS_S,
        },
        "how": "tl-street; path 0.05 m steps weaving between lanes, hint = previous answer; "
        "rays: 19 SCR angles from a lane centre; parse: every installed TORCS track, uncached",
    }
