"""The scripted expert: drives each sub-task of a scenario smoothly and safely.

It is privileged (it reads every car's pose and the track geometry) but uses only what a
`DrivingView` holds, so it drives the embedded simulator, any SCR server and real TORCS alike.

Per frame it (1) works out the sub-task (`SubtaskProgress`) and the lateral offset that sub-task
wants: beside the slower car while passing, back on its line once clear ahead, the stated lane
of a corner; (2) blends towards that offset with a smooth lane change (`LateralPath`) and steers
onto the path with pure pursuit, rate-limited; (3) picks a speed no faster than the cruise speed,
the bends ahead allow and the car ahead in its path allows, and holds it with a PI controller.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from torcs_lerobot.driving import DrivingView
from torcs_lerobot.episodes.progress import PASSED_CAR, SubtaskProgress, frame_label, pass_clearance
from torcs_lerobot.episodes.traffic import Traffic, TrafficTracker
from torcs_lerobot.experts.control import (
    G,
    LateralPath,
    SpeedController,
    curve_speed_limit,
    pure_pursuit,
    rate_limit,
)
from torcs_lerobot.sim import CarControl, Scenario
from torcs_lerobot.tasks import LANE_OFFSET, PASS_OFFSET, check_task, corner_lane, task_subtasks

LANE_CHANGE_TIME = 1.3  # s for a full lane change
LOOKAHEAD_TIME = 0.7  # s of travel to the pure-pursuit goal point
STEER_RATE = 2.0  # steer units per second (full lock to centre in 0.5 s)
LATERAL_ACCEL = 0.45  # share of the surface's grip used in bends
BRAKING = 3.5  # m/s^2 planned braking before a bend
RETURN_MARGIN = 0.8  # m beyond the pass clearance before turning back in
FREE_DRIVING_SPEED = 25.0  # m/s cruise when the scenario starts from rest (lap)
FOLLOW_HEADWAY = 1.0  # s kept to a car ahead in the ego's path
FOLLOW_REACH = 60.0  # m nose to tail within which a car ahead in the ego's path sets its speed
TRAFFIC_LOOKAHEAD = 45.0  # m ahead in its lane at which a slower car makes the ego change lanes (traffic task)
TRAFFIC_BEHIND = 12.0  # m behind the ego that the other lane must be free for it to move over


class ScriptedExpert:
    """Expert protocol: `reset(scenario, view)`, then `act(view)` and `label(view)` each frame."""

    def __init__(
        self,
        task: str,
        lane_lookahead: float = TRAFFIC_LOOKAHEAD,
        follow_headway: float = FOLLOW_HEADWAY,
        follow_reach: float = FOLLOW_REACH,
    ) -> None:
        if check_task(task) in ("pass", "turn"):
            first, second = ("pass_left", "pass_right") if task == "pass" else ("turn_inside", "turn_outside")
            raise ValueError(
                f"the scripted expert needs a side: use {first} or {second} (the env's task may still be {task!r})"
            )
        self.task = task
        self.lane_lookahead = lane_lookahead  # m: where a slower car ahead in its lane makes it move over
        self.follow_headway = follow_headway  # s: kept to a car ahead in its path
        self.follow_reach = follow_reach  # m nose to tail: a car ahead farther than this is not followed yet

    def unperturbed(self) -> ScriptedExpert:
        """A copy of this expert as it is now, but with its own lane-change lookahead, headway and reach:
        what it would do from this very state (torcs-record --perturb-lane, --perturb-headway and
        --perturb-reaction drive one that pulls out late, follows close or reacts late to a car ahead,
        and store this copy's action)."""
        track = self.traffic.track
        twin = copy.deepcopy(self, memo={id(track): track})  # the track is read-only: shared, not copied
        twin.lane_lookahead, twin.follow_headway, twin.follow_reach = TRAFFIC_LOOKAHEAD, FOLLOW_HEADWAY, FOLLOW_REACH
        return twin

    def reset(self, scenario: Scenario, view: DrivingView) -> None:
        self.traffic = TrafficTracker(view.track)
        self.progress = SubtaskProgress(task_subtasks(self.task, scenario), view.track)
        traffic = self.traffic.update(view)
        self.progress.update(traffic)
        self.path = LateralPath(float(traffic.lateral[0]))
        self.cruise = scenario.ego.speed if scenario.ego.speed > 5.0 else FREE_DRIVING_SPEED
        self.speed_control = SpeedController()
        self.steer = 0.0
        self.time = view.time

    def act(self, view: DrivingView) -> CarControl:
        traffic = self.traffic.update(view)
        self.progress.update(traffic)
        dt = max(view.time - self.time, 1e-3) if view.time > self.time else 0.1
        self.time = view.time
        speed = max(traffic.speed[0], 0.0)
        s = float(traffic.s[0])

        target = self._target_lateral(traffic)
        if target is not None and abs(target - self.path.target) > 0.25 and not self._merging_back(s):
            # In traffic the ego often pulls out from behind a slow car and speeds up during the change:
            # plan its length at the cruise speed, or it would be over in a fraction of LANE_CHANGE_TIME.
            change_speed = max(speed, self.cruise) if self.task == "traffic" else speed
            self.path.change(s, target, max(change_speed * LANE_CHANGE_TIME, 12.0))

        track = view.track
        goal_s = s + max(LOOKAHEAD_TIME * speed, 5.0)
        goal_x, goal_y, _ = track.to_world(goal_s % track.length, self.path.at(goal_s))
        x, y, _, yaw = (float(v) for v in view.poses[0])
        self.steer = rate_limit(self.steer, pure_pursuit(x, y, yaw, goal_x, goal_y), STEER_RATE, dt)

        accel, brake = self.speed_control(speed, self._target_speed(track, traffic, s, speed), dt)
        return CarControl(steer=self.steer, accel=accel, brake=brake)

    def label(self, view: DrivingView) -> int:
        self.progress.update(self.traffic.update(view))
        return frame_label(self.task, self.progress)

    def _merging_back(self, s: float) -> bool:
        """After a pass, the lane change back onto the slower car's line is driven to its end before the
        next sub-task's: the pass counts once the ego is within SETTLE_TOLERANCE of that line, and an
        expert that turned away there would show a merge that only grazes it (mixed)."""
        index = self.progress.index
        return index > 0 and self.progress.subtasks[index - 1].startswith("pass") and self.path.changing(s)

    def _target_lateral(self, traffic: Traffic) -> float | None:
        """The offset the current sub-task wants; None keeps the current path."""
        subtask = self.progress.current
        if self.task == "traffic":
            return self._traffic_lane(traffic)
        if subtask is None:
            return 0.0 if self.task == "lap" else None
        if subtask.startswith("turn"):
            return corner_lane(self.progress.corner, inside=subtask == "turn_inside")
        slow_line = float(traffic.lateral[PASSED_CAR])
        if -traffic.gap(PASSED_CAR) >= pass_clearance(traffic) + RETURN_MARGIN:
            return slow_line  # clear ahead: back in front of it
        side = 1.0 if subtask == "pass_left" else -1.0
        return slow_line + side * PASS_OFFSET

    def _traffic_lane(self, traffic: Traffic) -> float:
        """Keep the lane unless a slower car is close ahead in it and the other lane is free around the ego."""
        lane = math.copysign(LANE_OFFSET, self.path.target)
        if self._lane_clear(traffic, lane, behind=0.0, ahead=self.lane_lookahead):
            return lane
        other_free = self._lane_clear(traffic, -lane, behind=TRAFFIC_BEHIND, ahead=self.lane_lookahead + 20.0)
        return -lane if other_free else lane

    def _lane_clear(self, traffic: Traffic, lane: float, behind: float, ahead: float) -> bool:
        """No car in `lane` from `behind` m behind the ego to `ahead` m ahead (centre to centre)."""
        for car in range(1, len(traffic.s)):
            if abs(traffic.lateral[car] - lane) < LANE_OFFSET - 0.5 and -behind <= traffic.gap(car) <= ahead:
                return False
        return True

    def _target_speed(self, track, traffic: Traffic, s: float, speed: float) -> float:
        lateral_accel = LATERAL_ACCEL * G * track.surface_friction
        preview = speed * speed / (2 * BRAKING) + 30.0
        target = min(self.cruise, curve_speed_limit(track, s, self.path, lateral_accel, BRAKING, preview))
        return min(target, self._follow_speed(traffic, speed))

    def _follow_speed(self, traffic: Traffic, speed: float) -> float:
        """Speed that keeps a headway to any car the ego's planned path would run into."""
        limit = math.inf
        for car in range(1, len(traffic.s)):
            gap = traffic.gap(car) - (traffic.length[0] + traffic.length[car]) / 2  # nose to tail
            if gap < -traffic.length[0] or gap > self.follow_reach:
                continue
            car_speed = traffic.speed[car] if np.isfinite(traffic.speed[car]) else speed
            closing = max(speed - car_speed, 0.1)
            meet_s = traffic.s[0] + max(gap, 0.0) * speed / closing  # where the ego would reach it
            clearance = (traffic.width[0] + traffic.width[car]) / 2 + 0.4
            if abs(self.path.at(float(meet_s)) - traffic.lateral[car]) >= clearance:
                continue  # the planned path goes round it
            limit = min(limit, car_speed + (gap - self.follow_headway * car_speed - 2.0) / 1.5)
        return max(limit, 0.0)
