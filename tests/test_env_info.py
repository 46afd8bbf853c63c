"""What the env reports in `info`: the family as its task, the per-step state, the judged outcome;
enough to judge episodes driven through an async vector env without `env.unwrapped`."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import torcs_lerobot  # noqa: F401
from torcs_lerobot.driving import DrivingView, state_of
from torcs_lerobot.envs import ENV_ID
from torcs_lerobot.envs.torcs_env import TorcsEnv
from torcs_lerobot.episodes import behaviour_of, judge_episode
from torcs_lerobot.experts import make_expert
from torcs_lerobot.sim import SCR_VECTOR_NAMES
from torcs_lerobot.tasks import make_scenario, task_spec
from torcs_lerobot.tracks import load_track


def test_gymnasium_check_env_passes():
    check_env(TorcsEnv(task="pass_left", image_size=(32, 48)), skip_render_check=False)


@pytest.mark.parametrize(
    "task,family",
    [("pass_left", "pass"), ("pass_right", "pass"), ("pass", "pass"), ("turn_outside", "turn"), ("traffic", "traffic")],
)
def test_task_attribute_and_info_name_the_family(task, family):
    env = TorcsEnv(task=task, observe_image=False)
    _, info = env.reset(seed=0)
    assert env.task == info["task"] == family
    _, _, _, _, info = env.step(np.array([0.0, 0.2, 0.0]))
    assert info["task"] == family
    env.close()


def test_state_holds_plain_values_and_rebuilds_the_view():
    env = TorcsEnv(task="pass_left", observe_image=False)
    _, info = env.reset(seed=2)
    for _ in range(3):
        observation, _, _, _, info = env.step(np.array([0.0, 0.5, 0.0]))
    state = info["state"]
    assert state["poses"].shape == (2, 4) and state["poses"].dtype == np.float64
    assert state["dims"].shape == (2, 3) and state["sensors"].shape == (len(SCR_VECTOR_NAMES),)
    assert state["sensors"].dtype == np.float32 and isinstance(state["time"], float)
    assert set(state["events"]) == {"car_collision", "wall_collision", "damage_delta", "off_track"}
    assert state["track"] == "tl-street" and state["scenario"] == "pass_left:seed=2"
    np.testing.assert_array_equal(state["sensors"], observation["sensors"])
    view = DrivingView.from_state(state)
    assert view.track is load_track("tl-street")
    assert view.field("speedX") == pytest.approx(observation["agent_pos"][0])
    before = state["poses"].copy()
    env.step(np.array([0.0, 0.5, 0.0]))
    np.testing.assert_array_equal(state["poses"], before)  # a copy: later steps leave it alone
    assert not info["is_success"] and info["behaviour"] == -1 and info["failures"] == []
    env.close()


def test_async_vector_env_episodes_are_judged_from_info_alone():
    """Two scripted experts drive the same `pass` scenario, one on each side, through async workers."""
    frames = task_spec("pass").frames
    envs = gym.make_vec(
        ENV_ID,
        num_envs=2,
        vectorization_mode="async",
        vector_kwargs={"context": "spawn"},
        task="pass",
        control_steps_per_step=5,
        observe_image=False,
        render_mode=None,
        episode_steps=frames,
    )
    assert envs.call("task") == ("pass", "pass")
    seed = 10_003
    scenario = make_scenario("pass", seed)
    experts = [make_expert("scripted", "pass_left"), make_expert("scripted", "pass_right")]
    _, infos = envs.reset(seed=[seed, seed])
    track = load_track(scenario.track)
    views = [[DrivingView.from_state(state_of(infos["state"], i), track)] for i in range(2)]
    for expert, episode in zip(experts, views):
        expert.reset(scenario, episode[0])
    for _ in range(frames):
        controls = [expert.act(episode[-1]) for expert, episode in zip(experts, views)]
        actions = np.array([[c.steer, c.accel, c.brake] for c in controls], dtype=np.float32)
        _, _, terminated, truncated, infos = envs.step(actions)
        for i, episode in enumerate(views):
            episode.append(DrivingView.from_state(state_of(infos["state"], i), track))
    envs.close()
    assert not terminated.any() and truncated.all()
    assert list(infos["is_success"]) == [True, True]  # the family accepts either side ...
    assert list(infos["behaviour"]) == [1, 0]  # ... and says which one each episode showed
    for side, episode in zip(("pass_left", "pass_right"), views):
        assert judge_episode(side, scenario, episode).success
        assert not judge_episode({"pass_left": "pass_right"}.get(side, "pass_left"), scenario, episode).success
    assert behaviour_of("pass", views[0]) == 1 and behaviour_of("pass", views[1]) == 0
