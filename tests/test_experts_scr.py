"""The scripted expert only needs a DrivingView: it passes as well over SCR as in-process."""

import pytest
from _scr_fixtures import scr_server

from torcs_lerobot.episodes import behaviour_of, judge_episode
from torcs_lerobot.experts import make_expert
from torcs_lerobot.experts.rollout import drive_episode, frame_env
from torcs_lerobot.tasks import make_scenario, task_spec

SEED = 4


@pytest.fixture
def scr_port():
    with scr_server("pass_right", seed=SEED) as port:
        yield port


def test_scripted_pass_over_an_scr_server(scr_port):
    scenario = make_scenario("pass_right", SEED)  # the server builds the same scenario from task and seed
    env = frame_env("pass_right", backend="scr", backend_kwargs={"port": scr_port, "timeout": 30.0})
    rollout = drive_episode(make_expert("scripted", "pass_right"), env, scenario, task_spec("pass_right").frames)
    env.close()
    assert rollout.views[-1].poses.shape[0] == 2
    outcome = judge_episode("pass_right", scenario, rollout.views)
    assert outcome.success, outcome.reason
    assert behaviour_of("pass_right", rollout.views) == 0
