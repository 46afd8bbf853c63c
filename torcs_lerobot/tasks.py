"""Driving tasks: task name -> seeded `Scenario`, plus the labels and texts a dataset stores.

A task is a short manoeuvre (InfoGAIL's *pass* and *turn*, Li, Song, Ermon 2017; 60 frames at 10 fps),
a sequence of them (`mixed`, for the causal Directed-InfoGAIL model of Sharma et al. 2019), a lap, or a
long drive through slower traffic (`traffic`, InfoGAIL's distance setting). `make_scenario(task, seed)` places the cars
close to the action on the task's track, with seeded variation (start speeds, gaps, lateral
offsets, traffic speed) so that the episodes of a setting differ. Training uses `TRAIN_SEEDS`;
evaluation uses the disjoint held-out `EVAL_SEEDS`.

Labels are InfoGAIL's 2-way latent codes, for evaluation only: a label is the index of the one-hot code
(pass left = [0, 1] -> 1, pass right = [1, 0] -> 0; turn inside = [0, 1] -> 1, outside = [1, 0] -> 0).
`mixed` labels every frame with the id of the sub-task being driven (`SUBTASKS`). A policy is only
ever told the family (`family_of`, `family_text`): `pass` and `turn` are tasks of their own whose
scenarios are the ones both sides share (same seed, same start), for training and evaluating latent
policies on the family.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from torcs_lerobot.sim import CarSpawn, OpponentPlan, Scenario
from torcs_lerobot.tracks import Corner, TrackGeometry, find_corners, load_track, longest_straight, straight_before

TASKS = ("pass_left", "pass_right", "pass", "turn_inside", "turn_outside", "turn", "mixed", "lap", "traffic")
# Tasks that state the side or lane too: what the scripted expert drives and a dataset records.
STATED_TASKS = ("pass_left", "pass_right", "turn_inside", "turn_outside", "mixed", "lap", "traffic")
# A family is what a policy is told (the env's `task`, a dataset's per-frame `task` text); the side or
# lane within it is the latent code, for evaluation only.
FAMILIES = ("pass", "turn", "mixed", "lap", "traffic")

# Sub-task id = 2 * kind + the 2-way label (kind 0 = pass, 1 = turn); `mixed` labels frames with it.
SUBTASKS = ("pass_right", "pass_left", "turn_outside", "turn_inside")

TRAIN_SEEDS = range(0, 10_000)
EVAL_SEEDS = range(10_000, 10_100)  # held out: never used to record training demonstrations

LANE_OFFSET = 3.0  # m, centre of the left (+) / right (-) lane on our 12 m, two-lane tracks
PASS_OFFSET = 3.2  # m, lateral distance from the slower car's line at which the ego overtakes

FAMILY_TEXTS = {
    "pass": "pass the car ahead",
    "turn": "take the corner ahead",
    "mixed": "pass the car ahead, then take the corner ahead",
    "lap": "drive a lap of the track",
    "traffic": "drive on through the traffic ahead",
}
# What a person is told (the human driver's instruction, dataset cards): names the side.
TASK_TEXTS = {
    "pass_left": "pass the car ahead on the left",
    "pass_right": "pass the car ahead on the right",
    "turn_inside": "take the corner in the inside lane",
    "turn_outside": "take the corner in the outside lane",
} | FAMILY_TEXTS


@dataclass(frozen=True)
class TaskSpec:
    """What a recorder needs to know about a task besides its scenario."""

    name: str
    track: str
    labels: tuple[str, ...]  # label id -> meaning
    fps: int = 10
    frames: int = 60  # default episode length; the manoeuvre fits in it at `fps`
    description: str = ""


PASS_LABELS = ("pass right", "pass left")
TURN_LABELS = ("outside lane", "inside lane")
TASK_SPECS = {
    **{
        task: TaskSpec(task, "tl-street", PASS_LABELS, description=TASK_TEXTS[task])
        for task in ("pass_left", "pass_right", "pass")
    },
    **{
        task: TaskSpec(task, "tl-corners", TURN_LABELS, description=TASK_TEXTS[task])
        for task in ("turn_inside", "turn_outside", "turn")
    },
    # A pass, the run to the corner and 1.5 s or more in it: 14 s.
    "mixed": TaskSpec(
        "mixed",
        "tl-dirt",
        SUBTASKS,
        frames=140,
        description="pass the car ahead, then take the corner in the stated lane",
    ),
    # About one lap of tl-corners (2.3 km) for the scripted expert.
    "lap": TaskSpec("lap", "tl-corners", ("free driving",), frames=1200, description=TASK_TEXTS["lap"]),
    # InfoGAIL's distance setting (Li, Song, Ermon 2017, Table 2): 500 frames among slower traffic.
    "traffic": TaskSpec("traffic", "tl-street", ("free driving",), frames=500, description=TASK_TEXTS["traffic"]),
}
TRAFFIC_CARS = 6  # slower cars spread ahead of the ego in the traffic task


def check_task(task: str) -> str:
    """`task` itself if it is one of TASKS, else a ValueError listing them (the one task check)."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; choose one of {', '.join(TASKS)}")
    return task


def family_of(task: str) -> str:
    """The family a task belongs to: "pass", "turn", "mixed", "lap" or "traffic" (never the side)."""
    return check_task(task).split("_")[0]


def shows_behaviour(task: str) -> bool:
    """Whether the judge names the behaviour an episode of the task showed (the side passed on, the lane
    held): pass and turn. Code -> behaviour is measured on these only; traffic's codes pick no behaviour."""
    return family_of(task) in ("pass", "turn")


def family_tasks(family: str) -> tuple[str, ...]:
    """The stated tasks an expert drives for a family (pass: pass_left, pass_right; lap: lap)."""
    return tuple(task for task in STATED_TASKS if family_of(task) == family_of(family))


def family_text(task: str) -> str:
    """What a policy may be told about `task` (LeRobot's per-frame `task`): the family, never the side."""
    return FAMILY_TEXTS[family_of(task)]


def task_spec(task: str) -> TaskSpec:
    return TASK_SPECS[check_task(task)]


def task_labels(task: str) -> tuple[str, ...]:
    """Label id -> meaning, e.g. ("pass right", "pass left") for pass_left/pass_right."""
    return task_spec(task).labels


def task_label(task: str) -> int:
    """The constant label of an atomic task (mixed has per-frame labels: see `subtask_id`)."""
    if check_task(task) == "mixed":
        raise ValueError("task 'mixed' has per-frame sub-task labels; use subtask_id(name) per frame")
    if task in ("pass", "turn"):
        raise ValueError(f"task {task!r} states no side: its label is the one an episode showed (behaviour_of)")
    if task in ("lap", "traffic"):
        return 0
    return SUBTASKS.index(task) % 2


def subtask_id(subtask: str) -> int:
    if subtask not in SUBTASKS:
        raise ValueError(f"unknown sub-task {subtask!r}; choose one of {', '.join(SUBTASKS)}")
    return SUBTASKS.index(subtask)


def label_text(task: str, label: int) -> str:
    """What a frame's label means in words, for people (the human driver's instruction); names the side,
    so it never goes where a policy reads it (that is `family_text`)."""
    if check_task(task) == "mixed":
        return TASK_TEXTS[SUBTASKS[label]]
    return TASK_TEXTS[task]


def one_hot(label: int, n: int = 2) -> np.ndarray:
    """The one-hot latent code of a label (float32), as InfoGAIL's code c."""
    return np.eye(n, dtype=np.float32)[label]


def corner_lane(corner: Corner, inside: bool) -> float:
    """Lateral centre of the inside or outside lane of a corner (+ = left)."""
    return corner.direction * LANE_OFFSET * (1 if inside else -1)


def task_subtasks(task: str, scenario: Scenario) -> tuple[str, ...]:
    """What `task` asks for on `scenario`: the task itself ("pass": either side), mixed's sequence, or
    nothing (lap, traffic: drive on without incident)."""
    if check_task(task) == "mixed":
        return scenario.subtasks
    return () if task in ("lap", "traffic") else (task,)


def make_scenario(task: str, seed: int) -> Scenario:
    """A seeded scenario of `task` (see TASKS); the same (task, seed) always gives the same scenario."""
    check_task(task)
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    # Seeded per family, so pass, pass_left and pass_right (turn, turn_inside and turn_outside) with the
    # same seed start from the same situation: only the stated behaviour differs.
    family = family_of(task)
    rng = np.random.default_rng([seed, FAMILIES.index(family)])
    track = load_track(TASK_SPECS[task].track)
    if family == "pass":
        return _pass_scenario(task, seed, track, rng)
    if family == "turn":
        return _turn_scenario(task, seed, track, rng)
    if family == "mixed":
        return _mixed_scenario(seed, track, rng)
    if family == "traffic":
        return _traffic_scenario(seed, track, rng)
    ego = CarSpawn(s=float(rng.uniform(0.0, 20.0)), lateral=float(rng.uniform(-0.5, 0.5)), speed=0.0)
    # TORCS's own lap-time limit (84.5 s + length / 10), so that slow test drivers finish a lap too.
    max_time = 84.5 + track.length / 10
    return Scenario(track=track.name, ego=ego, opponents=[], max_time=max_time, name=f"lap:seed={seed}")


def _slow_car_ahead(ego_s: float, rng: np.random.Generator, track: TrackGeometry) -> tuple[CarSpawn, OpponentPlan]:
    """The pass set-up: a slower car on the centre line, the ego right behind it, closing in fast."""
    opponent_lateral = float(rng.uniform(-0.5, 0.5))
    opponent_speed = float(rng.uniform(10.0, 13.0))
    gap = float(rng.uniform(17.0, 22.0))  # centre to centre, m
    ego = CarSpawn(
        s=ego_s % track.length,
        lateral=opponent_lateral + float(rng.uniform(-0.3, 0.3)),
        speed=opponent_speed + float(rng.uniform(8.0, 10.0)),
    )
    spawn = CarSpawn(s=(ego_s + gap) % track.length, lateral=opponent_lateral, speed=opponent_speed)
    return ego, OpponentPlan(spawn=spawn, target_speed=opponent_speed, lateral=opponent_lateral)


def _pass_scenario(task: str, seed: int, track: TrackGeometry, rng: np.random.Generator) -> Scenario:
    start, length = longest_straight(track)
    needed = 200.0  # m the ego covers in 6 s plus margins
    if length < needed:
        raise ValueError(f"track {track.name!r}: longest straight is {length:.0f} m, a pass needs {needed:.0f} m")
    ego, opponent = _slow_car_ahead(start + 10.0 + float(rng.uniform(0.0, min(length - needed, 300.0))), rng, track)
    return Scenario(track=track.name, ego=ego, opponents=[opponent], subtasks=(task,), name=f"{task}:seed={seed}")


def _turn_scenario(task: str, seed: int, track: TrackGeometry, rng: np.random.Generator) -> Scenario:
    corners = [c for c in find_corners(track) if straight_before(track, c) >= 60.0]
    if not corners:
        raise ValueError(f"track {track.name!r} has no corner with 60 m of straight before it")
    direction = (1, -1)[seed % 2]  # alternate left- and right-hand corners across seeds
    same_way = [c for c in corners if c.direction == direction] or corners
    corner = same_way[(seed // 2) % len(same_way)]
    ego = CarSpawn(
        s=(corner.start - float(rng.uniform(25.0, 35.0))) % track.length,
        lateral=float(rng.uniform(-1.0, 1.0)),
        speed=float(rng.uniform(12.0, 15.0)),
    )
    return Scenario(track=track.name, ego=ego, opponents=[], subtasks=(task,), name=f"{task}:seed={seed}")


def _mixed_scenario(seed: int, track: TrackGeometry, rng: np.random.Generator) -> Scenario:
    """Pass on the longest straight, then take the corner that ends it; sides vary with the seed."""
    start, length = longest_straight(track)
    needed = 190.0  # pass (about 110 m) and the approach to the corner
    if length < needed:
        raise ValueError(f"track {track.name!r}: longest straight is {length:.0f} m, mixed needs {needed:.0f} m")
    subtasks = (SUBTASKS[seed % 2], SUBTASKS[2 + (seed // 2) % 2])
    ego, opponent = _slow_car_ahead(start + length - needed - float(rng.uniform(0.0, 20.0)), rng, track)
    return Scenario(track=track.name, ego=ego, opponents=[opponent], subtasks=subtasks, name=f"mixed:seed={seed}")


def _traffic_scenario(seed: int, track: TrackGeometry, rng: np.random.Generator) -> Scenario:
    """A long drive with TRAFFIC_CARS slower cars spread ahead in both lanes (InfoGAIL's distance setting).

    Each car keeps its lane; in a lane the car behind is never faster than the one ahead, so the
    traffic never runs into itself and only the ego has to overtake.
    """
    ego = CarSpawn(
        s=float(rng.uniform(0.0, 100.0)),
        lateral=-LANE_OFFSET + float(rng.uniform(-0.3, 0.3)),
        speed=float(rng.uniform(19.0, 21.0)),
    )
    gaps = rng.uniform(45.0, 75.0, TRAFFIC_CARS)  # m from one car to the next along the track
    ahead = np.cumsum(gaps)
    lanes = rng.choice([-1.0, 1.0], TRAFFIC_CARS) * LANE_OFFSET
    speeds = rng.uniform(9.0, 13.0, TRAFFIC_CARS)
    for lane in (-LANE_OFFSET, LANE_OFFSET):
        in_lane = np.flatnonzero(lanes == lane)  # nearest first
        speeds[in_lane] = np.sort(speeds[in_lane])
    opponents = []
    for distance, lane, speed in zip(ahead, lanes, speeds):
        lateral = float(lane + rng.uniform(-0.3, 0.3))
        spawn = CarSpawn(s=float((ego.s + distance) % track.length), lateral=lateral, speed=float(speed))
        opponents.append(OpponentPlan(spawn=spawn, target_speed=float(speed), lateral=lateral))
    frames = TASK_SPECS["traffic"].frames / TASK_SPECS["traffic"].fps
    return Scenario(track=track.name, ego=ego, opponents=opponents, max_time=frames + 10.0, name=f"traffic:seed={seed}")
