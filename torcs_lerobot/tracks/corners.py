"""Corners and straights of a track, found from its sampled curvature.

The tasks place cars before corners and on the longest straight, and the scripted expert, the
judge and the speed planner look up the corner ahead; all of them use these functions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from torcs_lerobot.tracks.geometry import TrackGeometry


@dataclass(frozen=True)
class Corner:
    """A run of same-direction curvature: [start, end) along the track (end may exceed the length)."""

    start: float
    end: float
    direction: int  # +1 left-hand corner, -1 right-hand
    min_radius: float

    @property
    def length(self) -> float:
        return self.end - self.start


def find_corners(
    track: TrackGeometry, min_curvature: float = 1 / 400, min_angle: float = np.radians(25)
) -> list[Corner]:
    """Corners of a track: runs of |curvature| > `min_curvature` turning more than `min_angle`.

    Runs of one direction separated by less than 10 m of straighter track are merged.
    """
    kappa = np.asarray(track.curvature, dtype=np.float64)
    n = len(kappa)
    direction = np.where(kappa > min_curvature, 1, np.where(kappa < -min_curvature, -1, 0))
    if not direction.any():
        return []
    # Rotate so the loop starts on a straighter sample and no run wraps around the array end.
    first = int(np.flatnonzero(direction == 0)[0]) if (direction == 0).any() else 0
    order = (np.arange(n) + first) % n
    runs: list[list[int]] = []  # [start index, end index (exclusive), direction] in rotated indices
    for i, d in enumerate(direction[order]):
        if d == 0:
            continue
        if runs and runs[-1][2] == d and (i - runs[-1][1]) * track.ds < 10.0:
            runs[-1][1] = i + 1
        else:
            runs.append([i, i + 1, int(d)])
    corners = []
    for start, end, d in runs:
        idx = order[start:end]
        if abs(kappa[idx].sum() * track.ds) < min_angle:
            continue
        s0 = float(first + start) * track.ds % track.length
        corners.append(Corner(s0, s0 + (end - start) * track.ds, d, float(1.0 / np.abs(kappa[idx]).max())))
    return sorted(corners, key=lambda c: c.start)


def next_corner(track: TrackGeometry, s: float) -> Corner:
    """The first corner starting ahead of distance `s`, placed in the same (unwrapped) lap as `s`."""
    corners = find_corners(track)
    if not corners:
        raise ValueError(f"track {track.name!r} has no corner")
    ahead = min(corners, key=lambda c: (c.start - s) % track.length)
    start = s + (ahead.start - s) % track.length
    return Corner(start, start + ahead.length, ahead.direction, ahead.min_radius)


def straight_before(track: TrackGeometry, corner: Corner) -> float:
    """Length of track between the previous corner's end and `corner`'s start."""
    corners = find_corners(track)
    start = corner.start % track.length
    ends = [(start - c.end) % track.length for c in corners if c.start != start]
    return min(ends) if ends else track.length - corner.length


def longest_straight(track: TrackGeometry) -> tuple[float, float]:
    """(start, length) of the longest stretch between corners."""
    corners = find_corners(track)
    if not corners:
        return 0.0, track.length
    gaps = [(c.end, (n.start - c.end) % track.length) for c, n in zip(corners, corners[1:] + corners[:1])]
    return max(gaps, key=lambda g: g[1])
