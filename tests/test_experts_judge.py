"""judge_episode rejects drivers that crash, dawdle or use the wrong side; behaviour_of names the side used."""

import dataclasses

import pytest

from torcs_lerobot.episodes import behaviour_of, judge_episode
from torcs_lerobot.experts import make_expert
from torcs_lerobot.experts.control import pure_pursuit
from torcs_lerobot.experts.rollout import drive_episode, frame_env
from torcs_lerobot.sim import CarControl
from torcs_lerobot.tasks import make_scenario, task_label, task_spec


class Rammer:
    """A bad driver: full throttle, aimed at the slower car."""

    def reset(self, scenario, view):
        pass

    def act(self, view):
        x, y, _, yaw = view.poses[0]
        target_x, target_y = view.poses[1, :2]
        return CarControl(steer=pure_pursuit(x, y, yaw, target_x, target_y), accel=1.0)

    def label(self, view):
        return 0


class Spinner:
    """A bad driver: full throttle and full left lock."""

    def reset(self, scenario, view):
        pass

    def act(self, view):
        return CarControl(steer=1.0, accel=1.0)

    def label(self, view):
        return 0


def drive(expert, task, seed=0):
    scenario = make_scenario(task, seed)
    rollout = drive_episode(expert, frame_env(task), scenario, task_spec(task).frames, seed=seed)
    return scenario, rollout.views


def test_ramming_the_slower_car_is_a_collision():
    scenario, views = drive(Rammer(), "pass_left")
    outcome = judge_episode("pass_left", scenario, views)
    assert not outcome.success
    assert "collided" in outcome.reason or "hit" in outcome.reason


def test_leaving_the_track_fails():
    scenario, views = drive(Spinner(), "turn_inside")
    outcome = judge_episode("turn_inside", scenario, views)
    assert not outcome.success
    assert "left the track" in outcome.reason or "hit" in outcome.reason


def test_never_changing_lanes_is_no_pass():
    scenario, views = drive(make_expert("scripted", "lap"), "pass_left")  # keeps to the centre line
    outcome = judge_episode("pass_left", scenario, views)
    assert not outcome.success
    assert "never drew level" in outcome.reason
    assert behaviour_of("pass_left", views) == -1


@pytest.mark.parametrize("asked,driven", [("pass_left", "pass_right"), ("turn_inside", "turn_outside")])
def test_the_wrong_side_fails_and_is_reported(asked, driven):
    scenario, views = drive(make_expert("scripted", driven), asked, seed=1)
    outcome = judge_episode(asked, scenario, views)
    assert not outcome.success
    assert behaviour_of(asked, views) == task_label(driven) != task_label(asked)
    assert judge_episode(driven, scenario, views).success


def test_judge_needs_views():
    with pytest.raises(ValueError, match="views"):
        judge_episode("pass_left", make_scenario("pass_left", 0), [])


def test_mixed_judged_on_the_sides_the_driver_chose():
    """A mixed run done on other sides than its scenario states fails as asked, and succeeds judged on
    the sides it chose; a crash fails both ways."""
    scenario, views = drive(make_expert("scripted", "mixed"), "mixed", seed=0)
    assert judge_episode("mixed", scenario, views).success
    flipped = {"pass_left": "pass_right", "pass_right": "pass_left", "turn_inside": "turn_outside",
               "turn_outside": "turn_inside"}  # fmt: skip
    other = dataclasses.replace(scenario, subtasks=tuple(flipped[s] for s in scenario.subtasks))
    stated = judge_episode("mixed", other, views)
    assert not stated.success and "passed on the" in stated.reason
    assert judge_episode("mixed", other, views, stated_sides=False).success
    scenario, views = drive(Rammer(), "mixed")
    assert not judge_episode("mixed", scenario, views, stated_sides=False).success
