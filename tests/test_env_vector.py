"""Our vector env: the same trajectories as single envs, gymnasium's autoreset and info merging,
`info["state"]` from every share (the caller's and the workers'), frames rendered by any process
as each env would render them, errors surfaced, and no process left after close()."""

from __future__ import annotations

import multiprocessing
import subprocess
import sys

import numpy as np
import pytest
from _hub_fixtures import subprocess_env
from gymnasium.vector import AutoresetMode, VectorEnv

from torcs_lerobot.driving import DrivingView
from torcs_lerobot.envs.frames import MAX_CARS, SharedFrames
from torcs_lerobot.envs.torcs_env import TorcsEnv
from torcs_lerobot.envs.vector import TorcsVectorEnv, make_vector_env, merge_infos
from torcs_lerobot.render.camera import CameraRenderer
from torcs_lerobot.tracks import available_tracks, load_track

NUM_ENVS = 3
SEED = 11
STEPS = 40
# Small frames keep it quick; 10 Hz env steps as the online loop takes them.
ENV_KWARGS = {"task": "pass_left", "image_size": (24, 40), "control_steps_per_step": 5}


def _actions(steps: int, num_envs: int) -> np.ndarray:
    """Hard steering for some envs so that episodes end (off track) and autoreset is exercised."""
    rng = np.random.default_rng(0)
    actions = np.zeros((steps, num_envs, 3), dtype=np.float32)
    actions[..., 0] = rng.uniform(-1.0, 1.0, (steps, num_envs)) * np.array([0.05, 1.0, 0.6])[:num_envs]
    actions[..., 1] = 0.6
    return actions


def _single_env_rollout(actions: np.ndarray) -> list[dict]:
    """What gymnasium's next-step autoreset gives, written out with plain TorcsEnvs in this process."""
    records = []
    for i in range(actions.shape[1]):
        env = TorcsEnv(**ENV_KWARGS)
        observation, info = env.reset(seed=SEED + i)
        steps, ended = [(observation, 0.0, False, False, info)], False
        for action in actions[:, i]:
            if ended:
                observation, info = env.reset()
                steps.append((observation, 0.0, False, False, info))
                ended = False
            else:
                steps.append(env.step(action))
                ended = steps[-1][2] or steps[-1][3]
        records.append(steps)
        env.close()
    return records


class _GymnasiumMerge(VectorEnv):
    """gymnasium's own info merging, as its sync and async vector envs apply it."""

    def __init__(self, num_envs: int) -> None:
        self.num_envs = num_envs


def _assert_same_infos(got: dict, want: dict, where: str = "info") -> None:
    assert list(got) == list(want), where  # the same keys, in the same order (masks right behind)
    for key, value in want.items():
        if isinstance(value, dict):
            _assert_same_infos(got[key], value, f"{where}[{key!r}]")
            continue
        assert got[key].dtype == value.dtype and got[key].shape == value.shape, f"{where}[{key!r}]"
        assert repr(got[key].tolist()) == repr(value.tolist()), f"{where}[{key!r}]"


@pytest.fixture(scope="module")
def vector_rollout():
    actions = _actions(STEPS, NUM_ENVS)
    envs = make_vector_env(NUM_ENVS, num_workers=2, **ENV_KWARGS)
    observation, info = envs.reset(seed=SEED)
    steps = [(observation, np.zeros(NUM_ENVS), np.zeros(NUM_ENVS, bool), np.zeros(NUM_ENVS, bool), info)]
    for action in actions:
        steps.append(envs.step(action))
    tasks = envs.call("task")
    envs.close()
    return envs, steps, tasks, actions


def test_same_trajectories_as_single_envs_with_autoreset(vector_rollout):
    _, steps, _, actions = vector_rollout
    expected = _single_env_rollout(actions)
    for i in range(NUM_ENVS):
        for t, (observation, reward, terminated, truncated, info) in enumerate(steps):
            want_observation, want_reward, want_terminated, want_truncated, want_info = expected[i][t]
            for key in ("pixels", "agent_pos", "sensors"):
                np.testing.assert_array_equal(observation[key][i], want_observation[key], err_msg=f"env {i}, step {t}")
            assert reward[i] == pytest.approx(want_reward) and terminated[i] == want_terminated
            assert truncated[i] == want_truncated
            np.testing.assert_array_equal(info["state"]["poses"][i], want_info["state"]["poses"])
            assert info["failures"][i] == want_info["failures"]
    merge = _GymnasiumMerge(NUM_ENVS)
    for t, step in enumerate(steps):  # infos merged exactly as gymnasium's vector envs merge them
        want: dict = {}
        for i in range(NUM_ENVS):
            want = merge._add_info(want, expected[i][t][4], i)
        _assert_same_infos(step[4], want, f"step {t} info")
    ended = [t for t, step in enumerate(steps) if step[2][1] or step[3][1]]
    assert ended, "env 1 steers hard and must leave the track within the test"
    after = steps[ended[0] + 1]  # the next step resets env 1: reset observation, reward 0, not ended
    assert after[1][1] == 0.0 and not after[2][1] and not after[3][1]
    assert after[4]["state"]["time"][1] == 0.0


def test_infos_merged_like_gymnasium_and_state_rebuilds_a_view(vector_rollout):
    envs, steps, tasks, _ = vector_rollout
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    info = steps[-1][4]
    assert info["_state"].tolist() == [True] * NUM_ENVS and info["state"]["_poses"].all()
    assert info["state"]["sensors"].shape == (NUM_ENVS, 79)
    assert info["state"]["events"]["off_track"].shape == (NUM_ENVS,)
    state = {key: info["state"][key][1] for key in ("poses", "dims", "sensors", "time", "track")}
    state["events"] = {name: values[1] for name, values in info["state"]["events"].items() if not name.startswith("_")}
    view = DrivingView.from_state(state)
    assert view.poses.shape == (2, 4) and view.track.name == state["track"]
    assert tasks == ("pass",) * NUM_ENVS  # `call` reaches every env, in order


def test_observations_fit_the_batched_space(vector_rollout):
    envs, steps, _, _ = vector_rollout
    assert envs.observation_space.contains(steps[-1][0])
    assert envs.action_space.shape == (NUM_ENVS, 3)


def test_close_leaves_no_process(vector_rollout):
    envs = vector_rollout[0]
    assert envs.closed
    ours = [child for child in multiprocessing.active_children() if child.name.startswith("TorcsVectorEnv")]
    assert ours == []


@pytest.mark.parametrize("step_in_caller", [True, False])
def test_share_error_is_raised_with_its_traceback_and_ends_the_workers(step_in_caller):
    envs = TorcsVectorEnv(2, num_workers=1, step_in_caller=step_in_caller, task="lap", observe_image=False,
                          render_mode=None)  # fmt: skip
    with pytest.raises(RuntimeError, match="no_such_attribute") as error:
        envs.call("no_such_attribute")
    assert ("the caller's envs 0..0" in str(error.value)) == step_in_caller  # which share failed
    assert envs.closed
    assert not [child for child in multiprocessing.active_children() if child.name.startswith("TorcsVectorEnv")]


def test_workers_alone_and_the_caller_alone_drive_the_same_trajectories():
    """Stepping in the caller or only in workers (here, workers that never poll), and rendering the
    frames in any process or where each env steps, changes where the work runs, not what it gives."""
    actions = _actions(12, 2)
    runs = []
    for options in ({"num_workers": 2, "step_in_caller": False, "worker_poll_s": 0.0},
                    {"num_workers": 0, "step_in_caller": True},
                    {"num_workers": 1, "share_frames": False}):  # fmt: skip
        envs = make_vector_env(2, **options, **ENV_KWARGS)
        envs.reset(seed=SEED)
        steps = [envs.step(action)[0] for action in actions]
        runs.append({key: np.array([step[key] for step in steps]) for key in ("agent_pos", "pixels")})
        assert (
            len([c for c in multiprocessing.active_children() if c.name.startswith("TorcsVectorEnv")])
            == (options["num_workers"])
        )
        envs.close()
    for run in runs[1:]:
        for key, values in run.items():
            np.testing.assert_array_equal(values, runs[0][key], err_msg=key)


def test_bad_arguments_fail_before_any_worker_starts():
    with pytest.raises(ValueError, match="num_workers"):
        make_vector_env(2, num_workers=3, task="lap")
    with pytest.raises(ValueError, match="num_workers=2 plus the caller"):
        make_vector_env(2, num_workers=2, task="lap")  # 3 shares of 2 envs
    with pytest.raises(ValueError, match="unknown task"):
        make_vector_env(2, task="no_such_task")
    with pytest.raises(ValueError, match="worker_poll_s must be >= 0"):
        make_vector_env(2, worker_poll_s=-0.001, task="lap")


NO_MAIN_GUARD = """
from torcs_lerobot.envs.vector import make_vector_env
make_vector_env(2, num_workers=1, task="lap", observe_image=False).close()
"""


def test_a_script_without_main_guard_fails_with_the_fix_instead_of_hanging(tmp_path):
    """Spawned workers run the script again and cannot start; the parent once blocked for ever."""
    script = tmp_path / "no_main_guard.py"
    script.write_text(NO_MAIN_GUARD)
    ran = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=120, env=subprocess_env()
    )
    assert ran.returncode != 0
    assert 'needs `if __name__ == "__main__":`' in ran.stderr, ran.stderr[-2000:]


def test_batched_merge_matches_gymnasium():
    """Infos merged key by key: exactly gymnasium's env-by-env `_add_info`, also with envs that gave
    no info (a masked reset) or lack a key."""
    rng = np.random.default_rng(3)

    def info(i: int) -> dict:
        record = {
            "dist_raced": float(rng.uniform()),
            "behaviour": int(i),
            "task": "pass",
            "failures": ["x"] * i,
            "state": {"poses": rng.uniform(size=(2, 4)), "events": {"off_track": bool(i % 2)}},
        }
        if i % 3 == 0:
            record["extra"] = np.float32(i)
        return record

    infos = [info(i) if i != 2 else None for i in range(6)]
    want: dict = {}
    for i, record in enumerate(infos):
        if record is not None:
            want = _GymnasiumMerge(len(infos))._add_info(want, record, i)
    _assert_same_infos(merge_infos(infos), want)


def test_a_masked_reset_renders_only_the_envs_it_resets():
    """Frames are rendered by whichever process is free: a masked reset changes only its envs' frames,
    each the one a single env shows after the same reset."""
    envs = make_vector_env(3, num_workers=1, **ENV_KWARGS)
    before, _ = envs.reset(seed=SEED)
    envs.step(np.tile([0.0, 1.0, 0.0], (3, 1)))  # every env moves on
    moved = envs.step(np.tile([0.0, 1.0, 0.0], (3, 1)))[0]
    after, info = envs.reset(seed=[None, SEED + 7, None], options={"reset_mask": np.array([False, True, False])})
    envs.close()
    assert info["_dist_raced"].tolist() == [False, True, False]
    single = TorcsEnv(**ENV_KWARGS)
    np.testing.assert_array_equal(after["pixels"][1], single.reset(seed=SEED + 7)[0]["pixels"])
    for i in (0, 2):  # not reset: the frame of the last step, in the caller's share and in the worker's
        np.testing.assert_array_equal(after["pixels"][i], moved["pixels"][i])
        assert not np.array_equal(after["pixels"][i], before["pixels"][i])


def test_render_gives_each_envs_frame():
    envs = make_vector_env(2, num_workers=1, render_mode="rgb_array", **ENV_KWARGS)
    assert envs.render() == (None, None)  # no race yet, as a single env
    envs.reset(seed=SEED)
    single = TorcsEnv(render_mode="rgb_array", **ENV_KWARGS)
    single.reset(seed=SEED + 1)
    for action in _actions(5, 2):
        observation = envs.step(action)[0]
        single.step(action[1])
        frames = envs.render()
        np.testing.assert_array_equal(frames[1], single.render())
        np.testing.assert_array_equal(np.array(frames), observation["pixels"])
    envs.close()


def test_shared_frames_render_each_posted_frame_once_as_the_env_does():
    size = ENV_KWARGS["image_size"]
    env = TorcsEnv(task="traffic", image_size=size)
    observation, _ = env.reset(seed=SEED)
    frames = SharedFrames(3, size, multiprocessing.get_context("spawn"))
    pixels = np.zeros((3, *size, 3), dtype=np.uint8)
    frames.attach(pixels)
    frames.expect([0, 2])
    assert not frames.all_done()
    frames.post(2, env.scenario.track, env.view.poses, env.view.dims, new_episode=True)
    assert frames.render_next(slice(0, 1))  # none of its own posted: it takes env 2's
    assert not frames.render_next(slice(0, 1))  # rendered once
    np.testing.assert_array_equal(pixels[2], observation["pixels"])
    assert not pixels[0].any() and not pixels[1].any()

    crowd = np.repeat(env.view.poses, 3, axis=0)[: MAX_CARS + 1]  # more cars than a job holds
    crowd_dims = np.repeat(env.view.dims, 3, axis=0)[: MAX_CARS + 1]
    frames.post(0, env.scenario.track, crowd, crowd_dims, new_episode=True)  # rendered where it was posted
    assert frames.all_done() and frames.finish(slice(0, 1), [])
    camera = CameraRenderer(load_track(env.scenario.track), height=size[0], width=size[1])
    np.testing.assert_array_equal(pixels[0], camera.render(crowd, crowd_dims, 0))


def test_an_envs_hints_carry_over_within_an_episode_and_not_into_the_next():
    """Within an episode an env's frame finds its cars from where its last frame found them, as the
    env's own camera does; a new episode starts afresh (dirt-2 crosses itself: see test_render_camera)."""
    if "dirt/dirt-2" not in available_tracks():
        pytest.skip("TORCS track data (torcs-data) is not installed")
    size = ENV_KWARGS["image_size"]
    track = load_track("dirt/dirt-2")
    dims = np.array([[4.7, 1.9, 1.1]])
    frames = SharedFrames(1, size, multiprocessing.get_context("spawn"))
    pixels = np.zeros((1, *size, 3), dtype=np.uint8)
    frames.attach(pixels)

    def frame(s: float, new_episode: bool) -> np.ndarray:
        x, y, heading = track.to_world(s, 0.0)
        frames.expect([0])
        frames.post(0, "dirt/dirt-2", np.array([[x, y, 0.0, heading]]), dims, new_episode)
        assert frames.finish(slice(0, 1), [])
        return pixels[0].copy()

    x, y, heading = track.to_world(711.0, 0.0)
    fresh = CameraRenderer(track, height=size[0], width=size[1]).render(np.array([[x, y, 0.0, heading]]), dims)
    frame(0.0, new_episode=True)
    assert not np.array_equal(frame(711.0, new_episode=False), fresh)  # a jump within an episode: hints kept
    frame(0.0, new_episode=True)
    np.testing.assert_array_equal(frame(711.0, new_episode=True), fresh)


def test_waiting_for_frames_stops_when_a_worker_has_something_to_say():
    """A worker that failed while rendering sends its error: the caller stops waiting for its frames."""
    frames = SharedFrames(2, ENV_KWARGS["image_size"], multiprocessing.get_context("spawn"))
    frames.attach(np.zeros((2, *ENV_KWARGS["image_size"], 3), dtype=np.uint8))
    frames.expect([1])  # never posted
    ours, theirs = multiprocessing.Pipe()
    theirs.send((False, "the worker's traceback"))
    assert not frames.finish(slice(0, 1), [ours])
    with pytest.raises(ValueError, match="pixels must have shape"):
        frames.attach(np.zeros((2, 8, 8, 3), dtype=np.uint8))
