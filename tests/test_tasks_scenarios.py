"""Tasks: every task's scenario is valid for its track, seeded, and labelled as the brief says."""

import numpy as np
import pytest

from torcs_lerobot.tasks import (
    EVAL_SEEDS,
    SUBTASKS,
    TASKS,
    TRAIN_SEEDS,
    label_text,
    make_scenario,
    one_hot,
    task_label,
    task_labels,
    task_spec,
)
from torcs_lerobot.tracks import find_corners, load_track, next_corner

CAR_LENGTH = 4.8


@pytest.mark.parametrize("task", TASKS)
def test_scenario_is_valid_on_its_track(task):
    spec = task_spec(task)
    for seed in range(10):
        scenario = make_scenario(task, seed)
        track = load_track(scenario.track)
        assert scenario.track == spec.track
        for spawn in [scenario.ego] + [o.spawn for o in scenario.opponents]:
            assert 0.0 <= spawn.s < track.length
            assert abs(spawn.lateral) < track.width / 2 - 1.5
            assert spawn.speed >= 0.0
        for opponent in scenario.opponents:
            gap = (opponent.spawn.s - scenario.ego.s) % track.length
            assert CAR_LENGTH * 2 < gap < 40.0, "the slower car starts just ahead of the ego"
            assert opponent.target_speed < scenario.ego.speed - 5.0
            assert abs(opponent.lateral - scenario.ego.lateral) < 1.0, "the ego starts right behind it"
        assert all(subtask in SUBTASKS for subtask in scenario.subtasks)
        assert len(scenario.subtasks) == {"mixed": 2, "lap": 0}.get(task, 1)


@pytest.mark.parametrize("task", TASKS)
def test_seeds_differ_and_repeat(task):
    starts = {(round(s.ego.s, 3), round(s.ego.speed, 3), round(s.ego.lateral, 3))
              for s in (make_scenario(task, seed) for seed in range(10))}
    assert len(starts) == 10
    assert make_scenario(task, 7) == make_scenario(task, 7)


def test_both_behaviours_of_a_family_start_from_the_same_situation():
    assert make_scenario("pass_left", 3).ego == make_scenario("pass_right", 3).ego
    assert make_scenario("turn_inside", 3).ego == make_scenario("turn_outside", 3).ego


def test_turn_scenarios_start_before_left_and_right_corners():
    track = load_track(task_spec("turn_inside").track)
    directions = set()
    for seed in range(10):
        scenario = make_scenario("turn_inside", seed)
        corner = next_corner(track, scenario.ego.s)
        assert 20.0 < corner.start - scenario.ego.s < 40.0
        directions.add(corner.direction)
    assert directions == {-1, 1}


def test_mixed_sequences_a_pass_then_a_turn_with_every_side_combination():
    sequences = {make_scenario("mixed", seed).subtasks for seed in range(4)}
    assert len(sequences) == 4
    for first, second in sequences:
        assert first.startswith("pass") and second.startswith("turn")
    assert task_spec("mixed").frames > task_spec("pass_left").frames


def test_corners_of_a_known_track():
    corners = find_corners(load_track("tl-street"))
    assert len(corners) == 4 and all(c.direction == 1 for c in corners)
    assert corners[0].start == pytest.approx(800.0, abs=2.0)
    assert corners[0].min_radius == pytest.approx(50.0, rel=0.05)


def test_unknown_task_lists_the_tasks():
    with pytest.raises(ValueError, match="pass_left.*lap"):
        make_scenario("drift", 0)
    with pytest.raises(ValueError, match="seed"):
        make_scenario("lap", -1)


def test_labels_follow_the_brief():
    assert task_label("pass_left") == 1 and task_label("pass_right") == 0
    assert task_label("turn_inside") == 1 and task_label("turn_outside") == 0
    np.testing.assert_array_equal(one_hot(task_label("pass_left")), [0.0, 1.0])
    np.testing.assert_array_equal(one_hot(task_label("turn_outside")), [1.0, 0.0])
    assert task_labels("pass_left")[1] == "pass left"
    assert label_text("pass_right", 0) == "pass the car ahead on the right"
    assert label_text("mixed", SUBTASKS.index("turn_inside")) == "take the corner in the inside lane"
    with pytest.raises(ValueError, match="per-frame"):
        task_label("mixed")


def test_training_and_evaluation_seeds_are_disjoint():
    assert not set(TRAIN_SEEDS) & set(EVAL_SEEDS)
    assert len(EVAL_SEEDS) >= 10
    assert all(task_spec(task).fps == 10 for task in TASKS)
