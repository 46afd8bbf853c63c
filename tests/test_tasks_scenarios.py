"""Tasks: every task's scenario is valid for its track, seeded, and labelled with InfoGAIL's one-hot codes."""

import numpy as np
import pytest

from torcs_lerobot.tasks import (
    EVAL_SEEDS,
    FAMILIES,
    SUBTASKS,
    TASKS,
    TRAIN_SEEDS,
    family_of,
    family_text,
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
        if family_of(task) in ("pass", "mixed"):
            (opponent,) = scenario.opponents
            gap = (opponent.spawn.s - scenario.ego.s) % track.length
            assert CAR_LENGTH * 2 < gap < 40.0, "the slower car starts just ahead of the ego"
            assert opponent.target_speed < scenario.ego.speed - 5.0
            assert abs(opponent.lateral - scenario.ego.lateral) < 1.0, "the ego starts right behind it"
        assert all(subtask in SUBTASKS + FAMILIES for subtask in scenario.subtasks)
        assert len(scenario.subtasks) == {"mixed": 2, "lap": 0, "traffic": 0}.get(task, 1)


def test_traffic_spreads_slower_cars_ahead_in_both_lanes():
    for seed in range(10):
        scenario = make_scenario("traffic", seed)
        track = load_track(scenario.track)
        assert len(scenario.opponents) >= 5
        gaps = sorted((o.spawn.s - scenario.ego.s) % track.length for o in scenario.opponents)
        assert gaps[0] > 30.0 and gaps[-1] > 200.0 and min(np.diff(gaps)) > 10.0
        assert all(o.target_speed < scenario.ego.speed - 5.0 for o in scenario.opponents)
        lanes = {np.sign(o.lateral) for o in scenario.opponents}
        assert lanes == {-1.0, 1.0} or seed > 0  # seed 0 shows both lanes
        for lane in (-1.0, 1.0):  # in each lane the traffic never catches up with itself
            in_lane = sorted((o for o in scenario.opponents if np.sign(o.lateral) == lane), key=lambda o: o.spawn.s)
            assert all(a.target_speed <= b.target_speed for a, b in zip(in_lane, in_lane[1:]))
    assert task_spec("traffic").frames == 500 and task_spec("traffic").fps == 10


def test_families_name_no_side():
    for task in TASKS:
        family = family_of(task)
        assert family in FAMILIES and family_text(task) == family_text(family)
        for side in ("left", "right", "inside", "outside"):
            assert side not in family and side not in family_text(task)
    assert family_of("pass_left") == family_of("pass_right") == "pass"
    assert family_of("turn_inside") == "turn" and family_of("traffic") == "traffic"
    with pytest.raises(ValueError, match="side"):
        task_label("pass")


@pytest.mark.parametrize("task", TASKS)
def test_seeds_differ_and_repeat(task):
    starts = {
        (round(s.ego.s, 3), round(s.ego.speed, 3), round(s.ego.lateral, 3))
        for s in (make_scenario(task, seed) for seed in range(10))
    }
    assert len(starts) == 10
    assert make_scenario(task, 7) == make_scenario(task, 7)


def test_both_behaviours_of_a_family_start_from_the_same_situation():
    for family, sides in (("pass", ("pass_left", "pass_right")), ("turn", ("turn_inside", "turn_outside"))):
        for seed in (3, 10_005):
            shared = make_scenario(family, seed)
            for side in sides:
                scenario = make_scenario(side, seed)
                assert scenario.ego == shared.ego and scenario.opponents == shared.opponents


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


def test_labels_are_infogails_one_hot_codes():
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
