"""Every car's position along the track, from the poses a `DrivingView` holds.

Distances are unwrapped (they keep growing past the start line) and measured in the ego car's
lap, so `s[i] - s[0]` is the along-track gap from the ego to car i. Speeds are estimated from
successive poses, which is all a remote backend (SCR, real TORCS) gives us about the traffic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from torcs_lerobot.driving import DrivingView
from torcs_lerobot.tracks import TrackGeometry

KMH = 1 / 3.6


def wrap_distance(delta: float, length: float) -> float:
    """A distance difference on a closed loop, folded into [-length/2, length/2)."""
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
    """Turns successive views into `Traffic`; call `update` once per view, in order."""

    def __init__(self, track: TrackGeometry) -> None:
        self.track = track
        self._hints: np.ndarray | None = None
        self._raw: np.ndarray | None = None
        self.last: Traffic | None = None

    def update(self, view: DrivingView) -> Traffic:
        if self.last is not None and view.time == self.last.time:
            return self.last  # the same view again (act and label both look at it)
        n = len(view.poses)
        if self._hints is None or len(self._hints) != n:
            self._hints = np.full(n, -1, dtype=np.int64)
        raw = np.empty(n)
        lateral = np.empty(n)
        for i, (x, y, _, _) in enumerate(view.poses):
            raw[i], lateral[i], self._hints[i] = self.track.locate(float(x), float(y), int(self._hints[i]))
        length = self.track.length
        if self.last is None or self._raw is None or len(self._raw) != n:
            s = raw[0] + np.array([wrap_distance(r - raw[0], length) for r in raw])
            speed = np.full(n, np.nan)
        else:
            moved = np.array([wrap_distance(r - p, length) for r, p in zip(raw, self._raw)])
            s = self.last.s + moved
            dt = view.time - self.last.time
            speed = moved / dt if dt > 0 else self.last.speed
        speed[0] = view.field("speedX") * KMH
        self._raw = raw
        self.last = Traffic(
            time=view.time, s=s, lateral=lateral, speed=speed, angle=view.field("angle"),
            length=np.asarray(view.dims[:, 0], dtype=np.float64), width=np.asarray(view.dims[:, 1], dtype=np.float64),
        )
        return self.last
