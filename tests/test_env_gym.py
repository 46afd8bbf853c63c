"""The gymnasium env on the embedded backend: spaces, rewards, termination, vector envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import torcs_lerobot  # noqa: F401
from torcs_lerobot.envs import ENV_ID
from torcs_lerobot.envs.torcs_env import AUX_NAMES, FAILURE_REWARD, TorcsEnv
from torcs_lerobot.render import CameraRenderer
from torcs_lerobot.sim import SCR_VECTOR_NAMES, CarSpawn, Scenario
from torcs_lerobot.tracks import available_tracks

CRUISE = np.array([0.0, 0.3, 0.0], dtype=np.float32)


def test_make_by_id_and_spaces_hold_observations():
    env = gym.make(ENV_ID, task="pass_left", backend="embedded")
    observation, info = env.reset(seed=3)
    assert env.observation_space.contains(observation)
    assert observation["pixels"].shape == (110, 200, 3) and observation["pixels"].dtype == np.uint8
    assert observation["agent_pos"].shape == (len(AUX_NAMES),) == (10,)
    assert observation["sensors"].shape == (len(SCR_VECTOR_NAMES),)
    assert env.action_space.shape == (3,)
    assert info["dist_raced"] == pytest.approx(0.0, abs=0.5)
    observation, reward, terminated, truncated, info = env.step(CRUISE)
    assert env.observation_space.contains(observation)
    assert not terminated and not truncated
    env.close()


def test_driving_raises_distance_and_reward_and_remembers_actions():
    env = TorcsEnv(task="lap", observe_image=False)
    env.reset(seed=0)
    total = 0.0
    for step in range(250):
        observation, reward, terminated, _, info = env.step(CRUISE if step else np.array([0.1, 0.3, 0.0]))
        assert not terminated, info["failures"]
        total += reward
    assert info["dist_raced"] > 10.0
    assert total == pytest.approx(info["dist_raced"], rel=0.05)
    speed_kmh = observation["sensors"][SCR_VECTOR_NAMES.index("speedX")]
    assert observation["agent_pos"][0] == pytest.approx(speed_kmh)
    np.testing.assert_allclose(observation["agent_pos"][3:9], np.concatenate([CRUISE, CRUISE]))


def test_leaving_the_track_terminates_with_the_failure_reward():
    env = TorcsEnv(task="lap", observe_image=False)
    env.reset(seed=0)
    for _ in range(3000):
        _, reward, terminated, truncated, info = env.step(np.array([1.0, 1.0, 0.0]))
        if terminated or truncated:
            break
    assert terminated
    assert reward <= FAILURE_REWARD + 50.0
    assert set(info["failures"]) & {"off_track", "collision"}


def test_same_seed_same_episode():
    def rollout() -> np.ndarray:
        env = TorcsEnv(task="pass_right", observe_image=False)
        env.reset(seed=11)
        return np.stack([env.step(CRUISE)[0]["sensors"] for _ in range(30)])

    np.testing.assert_array_equal(rollout(), rollout())


def test_render_returns_the_camera_frame():
    env = TorcsEnv(task="turn_inside", image_size=(64, 96))
    observation, _ = env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (64, 96, 3)
    np.testing.assert_array_equal(frame, observation["pixels"])
    assert frame.std() > 5.0  # a scene, not a blank image


def test_bad_arguments_name_the_fix():
    with pytest.raises(ValueError, match="unknown task 'pass_up'"):
        TorcsEnv(task="pass_up")
    with pytest.raises(ValueError, match="unknown backend"):
        TorcsEnv(task="lap", backend="carla")
    with pytest.raises(ValueError, match="image_size"):
        TorcsEnv(task="lap", image_size=(2, 2))


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_envs(mode):
    # async workers are spawned, not forked: the env id must resolve in a fresh interpreter
    options = {"vector_kwargs": {"context": "spawn"}} if mode == "async" else {}
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, task="pass_left", image_size=(32, 48), **options)
    observations, _ = envs.reset(seed=[0, 1])
    assert observations["pixels"].shape == (2, 32, 48, 3)
    for _ in range(5):
        observations, rewards, terminated, truncated, _ = envs.step(np.tile(CRUISE, (2, 1)))
    assert rewards.shape == (2,) and not terminated.any()
    assert not np.array_equal(observations["sensors"][0], observations["sensors"][1])
    envs.close()


def test_a_reset_frame_does_not_depend_on_the_last_episode():
    """dirt-2 passes within 40 m of its start 711 m on: a camera still holding the track positions of
    its warm-up frame (at the start) or of the last episode once drew a race starting there from the
    first leg."""
    if "dirt/dirt-2" not in available_tracks():
        pytest.skip("TORCS track data (torcs-data) is not installed")

    def scenario(s: float) -> dict:
        return {"scenario": Scenario(track="dirt/dirt-2", ego=CarSpawn(s, 0.0, 10.0), name=f"dirt-2 at {s} m")}

    env = TorcsEnv(task="lap", image_size=(24, 40))
    for previous in (None, 0.0):  # a new env (its camera warmed up at the start), then after an episode
        if previous is not None:
            env.reset(seed=0, options=scenario(previous))
            env.step(np.array([0.0, 0.5, 0.0], dtype=np.float32))
        observation, _ = env.reset(seed=0, options=scenario(711.0))
        camera = CameraRenderer(env.view.track, height=24, width=40)  # knows nothing of earlier frames
        np.testing.assert_array_equal(observation["pixels"], camera.render(env.view.poses, env.view.dims, 0))
