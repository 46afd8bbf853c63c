"""Every car's position along the track, from the poses a `DrivingView` holds.

Distances are unwrapped (they keep growing past the start line) and measured in the ego car's
lap, so `s[i] - s[0]` is the along-track gap from the ego to car i. Speeds are estimated from
successive poses, which is all a remote backend (SCR, real TORCS) gives us about the traffic.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from torcs_lerobot.driving import DrivingView
from torcs_lerobot.tracks import TrackGeometry, kernels

KMH = 1 / 3.6


@njit(cache=True)
def wrap_distance(delta, length):
    """A distance difference (a float, or an array of them) on a closed loop, folded into
    [-length/2, length/2)."""
    return (delta + length / 2) % length - length / 2


@dataclass(frozen=True)
class Traffic:
    """All cars at one instant (index 0 = ego)."""

    time: float
    s: np.ndarray  # (n,) m along the track, unwrapped, in the ego's lap
    lateral: np.ndarray  # (n,) m, + = left of the centreline
    speed: np.ndarray  # (n,) m/s along the track (ego: speedX)
    angle: float  # ego's track heading - yaw, rad
    length: np.ndarray  # (n,) car lengths, m
    width: np.ndarray  # (n,) car widths, m

    def gap(self, car: int) -> float:
        """Along-track distance from the ego's centre to car `car`'s centre (+ = car ahead)."""
        return float(self.s[car] - self.s[0])


class TrafficTracker:
    """Turns successive views into `Traffic`; call `update` once per view, in order (or
    `update_many` with a run of them: the same result, in one pass)."""

    def __init__(self, track: TrackGeometry) -> None:
        self.track = track
        self._hints: np.ndarray | None = None
        self._raw: np.ndarray | None = None
        self.last: Traffic | None = None

    def update(self, view: DrivingView) -> Traffic:
        if self.last is not None and view.time == self.last.time:
            return self.last  # the same view again (act and label both look at it)
        return self.update_many([view])[0]

    def update_many(self, views: Sequence[DrivingView]) -> list[Traffic]:
        """`update` of each view in turn, in one numba pass over them (`_follow_cars`): the judge
        tracks whole episodes, which view by view cost 13-38 us a view, most of it Python around
        each `locate` call."""
        traffic: list[Traffic] = []
        for n, run in itertools.groupby(views, key=lambda view: len(view.poses)):
            traffic += self._update_run(list(run), n)
        return traffic

    def _update_run(self, views: list[DrivingView], n: int) -> list[Traffic]:
        """`update_many` of views that all hold `n` cars."""
        times = [view.time for view in views]
        new = [time != before for time, before in zip(times, [None if self.last is None else self.last.time, *times])]
        fresh = [view for view, is_new in zip(views, new) if is_new]  # the others: the same view again
        if not fresh:
            return [self.last] * len(views)
        if self._hints is None or len(self._hints) != n:
            self._hints = np.full(n, -1, dtype=np.int64)
        follows = self.last is not None and self._raw is not None and len(self._raw) == n
        start = (self._raw, self.last.s, self.last.time, self.last.speed) if follows else (_NONE, _NONE, 0.0, _NONE)
        poses = np.array([view.poses for view in fresh])  # (m, n, 4)
        fresh_times = [view.time for view in fresh]
        s, lateral, speed, self._raw = _follow_cars(
            poses[:, :, 0],
            poses[:, :, 1],
            np.array(fresh_times, dtype=np.float64),
            self._hints,
            not follows,
            *start,
            self.track.length,
            *self.track.arrays(),
        )
        made = []
        for i, (view, time) in enumerate(zip(fresh, fresh_times)):
            speed[i, 0] = view.field("speedX") * KMH
            dims = np.asarray(view.dims, dtype=np.float64)
            made.append(
                Traffic(
                    time=time,
                    s=s[i],
                    lateral=lateral[i],
                    speed=speed[i],
                    angle=view.field("angle"),
                    length=dims[:, 0],
                    width=dims[:, 1],
                )
            )
        traffic, index = [], -1
        for is_new in new:
            index += is_new
            traffic.append(made[index] if index >= 0 else self.last)
        self.last = made[-1]
        return traffic


_NONE = np.empty(0)


@njit(cache=True)
def _follow_cars(px, py, times, hints, first, start_raw, start_s, start_time, start_speed, length, *track):
    """Every car's unwrapped distance, lateral offset and speed at each instant of (m, n) paths.

    Distances grow by each step's wrapped difference (`wrap_distance`), speeds are those steps over
    the time between instants (unchanged when none passed). With `first`, the first instant starts
    the count, at an unknown (nan) speed; otherwise it follows the `start_*` instant. `hints` carry
    each car's `locate` chain (updated in place). Returns (s, lateral, speed, last raw distances)."""
    m, n = px.shape
    s = np.empty((m, n))
    lateral = np.empty((m, n))
    speed = np.empty((m, n))
    raw = np.empty(n)
    for t in range(m):
        for car in range(n):
            raw[car], lateral[t, car], hints[car] = kernels.locate(px[t, car], py[t, car], hints[car], *track)
        if t == 0 and first:
            start_raw = raw.copy()
            start_s = raw[0] + wrap_distance(raw - raw[0], length)
            start_time, start_speed = times[0], np.full(n, np.nan)
        dt = times[t] - start_time
        for car in range(n):
            moved = wrap_distance(raw[car] - start_raw[car], length)
            s[t, car] = start_s[car] + moved
            speed[t, car] = moved / dt if dt > 0 else start_speed[car]
        start_raw, start_s, start_time, start_speed = raw.copy(), s[t], times[t], speed[t]
    return s, lateral, speed, raw
