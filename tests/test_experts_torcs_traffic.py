"""The traffic task on real TORCS: our robot's scripted cars are the traffic, the scripted expert drives through."""

from __future__ import annotations

import pytest

from torcs_lerobot.episodes import judge_episode
from torcs_lerobot.experts import drive_episode, frame_env, make_expert
from torcs_lerobot.tasks import make_scenario, task_spec
from torcs_lerobot.torcs import torcs_missing_reason

pytestmark = pytest.mark.skipif(torcs_missing_reason() is not None, reason=str(torcs_missing_reason()))


def test_scripted_expert_drives_the_traffic_task_on_real_torcs():
    scenario, frames = make_scenario("traffic", 1), task_spec("traffic").frames
    env = frame_env("traffic", backend="torcs", episode_steps=frames)  # the env judges the episode's end too
    try:
        rollout = drive_episode(make_expert("scripted", "traffic"), env, scenario, frames, seed=1)
    finally:
        env.close()
    assert rollout.views[-1].poses.shape == (len(scenario.opponents) + 1, 4)  # every scripted car reported
    outcome = judge_episode("traffic", scenario, rollout.views)
    assert outcome.success, outcome.reason
    assert outcome.distance > 700.0 and "passing" in outcome.reason
    assert rollout.info["is_success"] is True and rollout.info["dist_raced"] > 700.0
