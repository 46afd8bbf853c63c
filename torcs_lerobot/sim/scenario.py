"""A scripted situation to reset the simulator to: track, ego spawn and the traffic's plans."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class CarSpawn:
    s: float  # m along the track from the start line
    lateral: float  # m from the centreline, + = left
    speed: float  # m/s along the track heading


@dataclass
class LaneChange:
    """From the trigger on, the opponent drives at `lateral` (and `speed`, if given).

    Triggers when the opponent's travelled position ``spawn.s + distance raced`` reaches `at_s`
    (m, not wrapped at the lap), or the race clock reaches `at_time` (s), whichever comes first.
    """

    at_s: float | None = None
    at_time: float | None = None
    lateral: float = 0.0
    speed: float | None = None


@dataclass
class OpponentPlan:
    spawn: CarSpawn
    target_speed: float  # m/s
    lateral: float  # m, lane offset to keep (+ = left)
    changes: list[LaneChange] = field(default_factory=list)


@dataclass
class Scenario:
    track: str  # a name for torcs_lerobot.tracks.load_track
    ego: CarSpawn
    opponents: list[OpponentPlan] = field(default_factory=list)
    max_time: float = 120.0  # s, for the env's time limit
    fuel: float = 94.0  # l in every car at the start
    damage_factor: float = 1.0  # scales all damage (0 = TORCS's "damage factor 0")
    subtasks: tuple[str, ...] = ()  # what the ego is asked to do, in order (torcs_lerobot.tasks.SUBTASKS)
    name: str = ""  # for people and logs, e.g. "pass_left:seed=3"
