"""Did an episode do what its task asked? And which behaviour did it actually show?

`judge_episode` is what the recorder uses to discard and re-record failed demonstrations, and what
evaluation uses to score a policy; `behaviour_of` says which side or lane a driver used (the
latent code it showed), whatever it was asked to do. Both look only at `DrivingView`s, so they
judge the embedded simulator, SCR servers and real TORCS alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from torcs_lerobot.driving import DrivingView
from torcs_lerobot.episodes.progress import PASSED_CAR, SubtaskProgress
from torcs_lerobot.episodes.traffic import Traffic, TrafficTracker
from torcs_lerobot.sim import Scenario
from torcs_lerobot.tasks import corner_lane, family_of, shows_behaviour, task_subtasks
from torcs_lerobot.tracks import next_corner

MIN_CORNER_TIME = 1.5  # s the ego must spend in the corner (or leave it) for a turn to count
MIN_LAP_SPEED = 3.0  # m/s average progress for free driving to count


@dataclass(frozen=True)
class EpisodeOutcome:
    success: bool
    reason: str
    distance: float = 0.0  # m the ego progressed along the track before the first incident (or the end)
    behaviour: int = -1  # the side or lane shown in a pass or turn (behaviour_of), -1 for other tasks


def _track_views(views: list[DrivingView]) -> list[Traffic]:
    if not views:
        raise ValueError("views is empty: pass every DrivingView of the episode, the reset view first")
    return TrafficTracker(views[0].track).update_many(views)


def _incident(views: list[DrivingView]) -> tuple[int, str] | None:
    """(index of the view, what happened) of the first collision, damage or off-track, if any."""
    damage = views[0].field("damage")
    for index, view in enumerate(views):
        events = view.events
        if events.car_collision:
            return index, f"collided with a car at t={view.time:.1f} s"
        if events.wall_collision or events.damage_delta > 0.0 or view.field("damage") > damage:
            return index, f"hit something at t={view.time:.1f} s (damage {view.field('damage'):.0f})"
        if events.off_track or abs(view.field("trackPos")) > 1.0:
            return index, f"left the track at t={view.time:.1f} s"
    return None


def judge_episode(
    task: str, scenario: Scenario, views: list[DrivingView], *, stated_sides: bool = True
) -> EpisodeOutcome:
    """Success when no collision, damage or off-track happened and every sub-task was done as stated.

    A family task ("pass", "turn") accepts either side; `behaviour` says which one the episode showed.
    `stated_sides=False` judges each sub-task of a sequence (`mixed`) the same way, on the side or
    lane the episode itself chose: what a policy can be held to when nothing it sees states the sides.
    """
    family = family_of(task)
    traffic = _track_views(views)
    behaviour = _behaviour(family, traffic, views[0].track) if shows_behaviour(family) else -1
    incident = _incident(views)
    if incident is not None:
        index, reason = incident
        return EpisodeOutcome(False, reason, float(traffic[index].s[0] - traffic[0].s[0]), behaviour)
    distance = float(traffic[-1].s[0] - traffic[0].s[0])
    subtasks = task_subtasks(task, scenario)
    if not stated_sides:
        subtasks = tuple(family_of(subtask) for subtask in subtasks)
    if not subtasks:
        needed = MIN_LAP_SPEED * (traffic[-1].time - traffic[0].time)
        if distance < needed:
            return EpisodeOutcome(False, f"covered {distance:.0f} m, expected at least {needed:.0f} m", distance)
        passed = _cars_passed(traffic)
        overtakes = f", passing {passed} car{'s' * (passed != 1)}" if len(traffic[0].s) > 1 else ""
        return EpisodeOutcome(True, f"drove {distance:.0f} m without incident{overtakes}", distance)

    progress = SubtaskProgress(subtasks, views[0].track)
    frames: dict[int, list[Traffic]] = {}  # sub-task index -> the states driven in it
    corners = {}
    for state in traffic:
        progress.update(state)
        index = min(progress.index, len(subtasks) - 1)
        frames.setdefault(index, []).append(state)
        if subtasks[index].startswith("turn"):
            corners[index] = progress.corner
    for index, subtask in enumerate(subtasks):
        states = frames.get(index, [])
        if subtask.startswith("pass"):
            verdict = _judge_pass(subtask, states)
            if verdict is None and progress.index <= index:
                verdict = "not back in front of the slower car by the end"
        else:
            verdict = _judge_turn(subtask, states, corners.get(index))
        if verdict is not None:
            return EpisodeOutcome(False, f"{subtask}: {verdict}", distance, behaviour)
    return EpisodeOutcome(True, "completed " + " then ".join(subtasks), distance, behaviour)


def _cars_passed(traffic: list[Traffic]) -> int:
    """Cars ahead of the ego at the start and behind it at the end."""
    first, last = traffic[0], traffic[-1]
    return sum(first.gap(car) > 0 >= last.gap(car) for car in range(1, len(first.s)))


def _judge_pass(subtask: str, states: list[Traffic]) -> str | None:
    if not states:
        return "never started"
    side = _pass_side(states)
    if side is None:
        return "never drew level with the slower car"
    wanted = {"pass_left": 1, "pass_right": 0}.get(subtask, side)  # "pass": either side
    if side != wanted:
        return f"passed on the {'left' if side else 'right'}"
    return None


def _judge_turn(subtask: str, states: list[Traffic], corner) -> str | None:
    if corner is None or not states:
        return "never reached the corner"
    in_corner = [t for t in states if corner.start <= t.s[0] <= corner.end]
    left_corner = states[-1].s[0] > corner.end
    if not in_corner or (not left_corner and in_corner[-1].time - in_corner[0].time < MIN_CORNER_TIME):
        return "did not drive far enough into the corner"
    inside = {"turn_inside": True, "turn_outside": False}.get(subtask)
    if inside is None:  # "turn": either lane, held through the corner
        inside = _corner_lane_shown(in_corner, corner) == 1
    lane = corner_lane(corner, inside=inside)
    for state in in_corner:
        into_lane = state.lateral[0] * np.sign(lane)
        if into_lane < state.width[0] / 2:
            lane_name = "inside" if inside else "outside"
            return f"out of the {lane_name} lane at t={state.time:.1f} s (lateral {state.lateral[0]:+.1f} m)"
    return None


def _corner_lane_shown(in_corner: list[Traffic], corner) -> int:
    """1 = the ego held the inside lane of `corner` on average, 0 = the outside one."""
    return int(np.mean([t.lateral[0] for t in in_corner]) * corner.direction > 0)


def _pass_side(states: list[Traffic]) -> int | None:
    """1 = the ego drew level with the slower car on its left, 0 = on its right, None = never level."""
    gaps = np.array([t.gap(PASSED_CAR) for t in states])
    level = np.flatnonzero(np.abs(gaps) < (states[0].length[0] + states[0].length[PASSED_CAR]) / 2)
    crossings = np.flatnonzero((gaps[:-1] > 0) & (gaps[1:] <= 0))
    frames = level if len(level) else crossings
    if not len(frames):
        return None
    offset = np.mean([states[f].lateral[0] - states[f].lateral[PASSED_CAR] for f in frames])
    return int(offset > 0)


def behaviour_of(task: str, views: list[DrivingView]) -> int:
    """The label of the behaviour shown: pass side (1 left, 0 right) or corner lane (1 inside, 0 outside).

    `task` names the kind of manoeuvre to look for (a pass or turn task, the family or either side);
    it works on any episode that holds one, mixed ones included. -1 when the episode never shows it.
    """
    family = family_of(task)
    if not shows_behaviour(family):
        raise ValueError(f"behaviour_of needs a pass or turn task, got {task!r}; for a mixed episode ask for each")
    return _behaviour(family, _track_views(views), views[0].track)


def _behaviour(family: str, traffic: list[Traffic], track) -> int:
    if family == "pass":
        side = _pass_side(traffic)
        return -1 if side is None else side
    corner = next_corner(track, float(traffic[0].s[0]))
    in_corner = [t for t in traffic if corner.start <= t.s[0] <= corner.end]
    return _corner_lane_shown(in_corner, corner) if in_corner else -1
