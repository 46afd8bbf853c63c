"""The latent label never reaches a policy: pass_left and pass_right recordings (through the real
recorder) and envs differ in nothing LeRobot routes to a policy or a processor but the trajectories."""

from __future__ import annotations

import contextlib
import io

import pytest

from torcs_lerobot.envs.torcs_env import TorcsEnv
from torcs_lerobot.tasks import family_text

# Per-trajectory data differ by nature; `latent_label` is the label itself (no policy feature).
TRAJECTORY_KEYS = {"observation.image", "observation.state", "observation.sensors", "action", "timestamp"}
LABEL_KEYS = {"latent_label"}


def _record(root, task: str):
    from torcs_recording.cli import main

    with contextlib.redirect_stdout(io.StringIO()):
        assert (
            main(
                [
                    "--task",
                    task,
                    "--episodes",
                    "1",
                    "--image-size",
                    "32x48",
                    "--seed",
                    "0",
                    "--root",
                    str(root),
                    "--repo-id",
                    f"local/{task}",
                ]
            )
            == 0
        )


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    loaded = {}
    for task in ("pass_left", "pass_right"):
        root = tmp_path_factory.mktemp("family") / task
        _record(root, task)
        loaded[task] = LeRobotDataset(f"local/{task}", root=root, video_backend="pyav")
    return loaded


def test_nothing_a_policy_reads_names_the_side(datasets):
    from lerobot.utils.feature_utils import dataset_to_policy_features

    left, right = datasets["pass_left"], datasets["pass_right"]
    assert left.meta.features.keys() == right.meta.features.keys()
    policy_features = dataset_to_policy_features(left.meta.features)
    assert policy_features.keys() == dataset_to_policy_features(right.meta.features).keys()
    assert LABEL_KEYS.isdisjoint(policy_features)
    assert list(left.meta.tasks.index) == list(right.meta.tasks.index) == [family_text("pass_left")]
    for index in (0, len(left) // 2, len(left) - 1):
        a, b = left[index], right[index]
        assert a.keys() == b.keys()
        assert a["task"] == b["task"] == "pass the car ahead"
        for key in a.keys() - TRAJECTORY_KEYS - LABEL_KEYS:
            assert str(a[key]) == str(b[key]), key
    assert int(left[0]["latent_label"]) == 1 and int(right[0]["latent_label"]) == 0  # the label is still there


def test_the_env_task_names_no_side():
    for side in ("pass_left", "pass_right"):
        assert TorcsEnv(task=side, observe_image=False, render_mode=None).task == "pass"
