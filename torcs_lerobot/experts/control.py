"""The scripted driver's building blocks: a lateral path, pure-pursuit steering, a speed controller.

They work on any control rate (the recorder calls the expert at 10 Hz and holds each command for
five 20 ms control steps) because every rate and gain is per second of the view's clock.
"""

from __future__ import annotations

import math

import numpy as np

from torcs_lerobot.tracks import TrackGeometry

G = 9.81
WHEELBASE = 2.6  # m, car1-trb1 (about); pure pursuit is not sensitive to it
STEER_LOCK = math.radians(21.0)


def smootherstep(t: float) -> float:
    """0 -> 1 with zero slope and curvature at both ends: a human-like lane change."""
    t = min(max(t, 0.0), 1.0)
    return t * t * t * (t * (6.0 * t - 15.0) + 10.0)


class LateralPath:
    """The lateral offset the car should follow as a function of distance along the track.

    A lane change blends from the path's current offset to a target over a given distance.
    """

    def __init__(self, lateral: float) -> None:
        self.start_s = 0.0
        self.distance = 1.0
        self.origin = lateral
        self.target = lateral

    def at(self, s: float) -> float:
        return self.origin + (self.target - self.origin) * smootherstep((s - self.start_s) / self.distance)

    def changing(self, s: float) -> bool:
        """Whether a lane change is still under way at `s`."""
        return s < self.start_s + self.distance

    def change(self, s: float, target: float, distance: float) -> None:
        self.origin = self.at(s)
        self.start_s = s
        self.distance = max(distance, 1.0)
        self.target = target


def pure_pursuit(x: float, y: float, yaw: float, goal_x: float, goal_y: float) -> float:
    """Steer command ([-1, 1], + = left) that puts the car on an arc through the goal point."""
    dx, dy = goal_x - x, goal_y - y
    ahead = math.cos(yaw) * dx + math.sin(yaw) * dy
    left = -math.sin(yaw) * dx + math.cos(yaw) * dy
    distance_sq = max(ahead * ahead + left * left, 1.0)
    wheel_angle = math.atan(2.0 * WHEELBASE * left / distance_sq)
    return float(np.clip(wheel_angle / STEER_LOCK, -1.0, 1.0))


def rate_limit(previous: float, target: float, max_rate: float, dt: float) -> float:
    step = max_rate * dt
    return previous + min(max(target - previous, -step), step)


def curve_speed_limit(
    track: TrackGeometry, s: float, path: LateralPath, lateral_accel: float, braking: float, preview: float
) -> float:
    """Highest speed now from which every bend of the path within `preview` m is taken at
    `lateral_accel` after braking at `braking` m/s^2."""
    ahead = np.arange(0.0, preview, 2.0)
    samples = s + ahead
    kappa = np.array([track.curvature_at(float(q % track.length)) for q in samples])
    lateral = np.array([path.at(float(q)) for q in samples])
    path_kappa = np.abs(kappa / np.maximum(1.0 - kappa * lateral, 0.2))  # the lane's own radius
    corner_speed = np.sqrt(lateral_accel / np.maximum(path_kappa, 1e-6))
    return float(np.min(np.sqrt(corner_speed**2 + 2.0 * braking * ahead)))


class SpeedController:
    """PI speed control mapped onto gentle, rate-limited throttle and brake pedals."""

    def __init__(self, kp: float = 0.25, ki: float = 0.08, brake_gain: float = 0.12, pedal_rate: float = 2.5) -> None:
        self.kp, self.ki, self.brake_gain, self.pedal_rate = kp, ki, brake_gain, pedal_rate
        self.integral = 0.0
        self.accel = 0.0
        self.brake = 0.0

    def __call__(self, speed: float, target: float, dt: float) -> tuple[float, float]:
        error = target - speed
        self.integral = float(np.clip(self.integral + error * dt, 0.0, 4.0))  # holds the cruise throttle
        if error < -1.0:  # too fast: lift off and brake in proportion
            self.integral = 0.0
            accel, brake = 0.0, min(self.brake_gain * (-error - 1.0) + 0.05, 1.0)
        else:
            accel, brake = float(np.clip(self.kp * error + self.ki * self.integral, 0.0, 1.0)), 0.0
        self.accel = rate_limit(self.accel, accel, self.pedal_rate, dt)
        self.brake = rate_limit(self.brake, brake, self.pedal_rate * 2.0, dt)
        return self.accel, self.brake
