"""The scripted expert, driving the env on the embedded backend at 10 fps, does every task as stated."""

import numpy as np
import pytest

from torcs_lerobot.episodes import behaviour_of, judge_episode
from torcs_lerobot.episodes.progress import PASSED_CAR, SETTLE_TOLERANCE
from torcs_lerobot.episodes.traffic import TrafficTracker
from torcs_lerobot.experts import make_expert
from torcs_lerobot.experts.rollout import drive_episode, frame_env
from torcs_lerobot.tasks import STATED_TASKS, SUBTASKS, make_scenario, task_label, task_spec


def scripted_episode(task, seed, frames=None):
    scenario = make_scenario(task, seed)
    frames = frames or task_spec(task).frames
    expert = make_expert("scripted", task)
    return scenario, drive_episode(expert, frame_env(task), scenario, frames, seed=seed)


@pytest.mark.parametrize("task", ["pass_left", "pass_right", "turn_inside", "turn_outside", "mixed"])
@pytest.mark.parametrize("seed", range(10))
def test_every_task_succeeds_for_the_ten_training_seeds(task, seed):
    scenario, rollout = scripted_episode(task, seed)
    outcome = judge_episode(task, scenario, rollout.views)
    assert outcome.success, outcome.reason
    assert not any(v.events.car_collision or v.events.wall_collision for v in rollout.views)
    assert all(v.field("damage") == 0.0 for v in rollout.views)
    if task != "mixed":
        assert behaviour_of(task, rollout.views) == task_label(task)
        assert set(rollout.labels) == {task_label(task)}


def test_mixed_labels_change_within_the_episode():
    scenario, rollout = scripted_episode("mixed", 3)
    pass_id, turn_id = SUBTASKS.index("pass_left"), SUBTASKS.index("turn_inside")
    labels = np.array(rollout.labels)
    switch = int(np.argmax(labels != pass_id))
    assert labels[0] == pass_id and switch > 10
    assert (labels[switch:] == turn_id).all()
    assert behaviour_of("pass_left", rollout.views) == 1 and behaviour_of("turn_inside", rollout.views) == 1


@pytest.mark.parametrize("seed", range(4))  # the four pass side / corner lane combinations
def test_mixed_merges_back_onto_the_slower_cars_line_well_inside_the_tolerance(seed):
    """The pass counts within SETTLE_TOLERANCE of the slower car's line; the expert drives its merge to
    the end before it heads for the corner lane, so the demonstrations show the merge, not a graze."""
    _, rollout = scripted_episode("mixed", seed)
    tracker = TrafficTracker(rollout.views[0].track)
    offsets = [abs(t.lateral[0] - t.lateral[PASSED_CAR]) for t in map(tracker.update, rollout.views)
               if 5.0 <= -t.gap(PASSED_CAR) <= 40.0]  # fmt: skip
    assert offsets and min(offsets) < SETTLE_TOLERANCE / 2


def test_lap_drives_a_whole_lap_without_incident():
    scenario, rollout = scripted_episode("lap", 0)
    outcome = judge_episode("lap", scenario, rollout.views)
    assert outcome.success, outcome.reason
    assert rollout.views[-1].field("distRaced") > rollout.views[0].track.length


def test_controls_are_smooth_and_in_range():
    _, rollout = scripted_episode("pass_right", 4)
    steer = np.array([c.steer for c in rollout.controls])
    accel = np.array([c.accel for c in rollout.controls])
    brake = np.array([c.brake for c in rollout.controls])
    assert np.abs(steer).max() <= 1.0 and accel.min() >= 0.0 and brake.max() <= 1.0
    assert np.abs(np.diff(steer)).max() <= 0.2 + 1e-9  # at most 2 steer units per second at 10 fps
    assert np.abs(steer).max() > 0.02  # it did steer out and back


def test_each_task_has_a_scripted_expert():
    for task in STATED_TASKS:
        assert hasattr(make_expert("scripted", task), "act")
    with pytest.raises(ValueError, match="needs a side: use pass_left or pass_right"):
        make_expert("scripted", "pass")
    with pytest.raises(ValueError, match="scripted"):
        make_expert("autopilot", "lap")


@pytest.mark.parametrize("seed", [0, 10_000])
def test_traffic_is_driven_through_without_incident(seed):
    scenario, rollout = scripted_episode("traffic", seed)
    outcome = judge_episode("traffic", scenario, rollout.views)
    assert outcome.success, outcome.reason
    assert len(rollout.views) == 501
    assert outcome.distance > 700.0 and "passing" in outcome.reason
    assert int(outcome.reason.split("passing ")[1].split()[0]) >= 3
