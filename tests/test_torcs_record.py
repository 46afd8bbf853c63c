"""`torcs-record --backend torcs`: small pass_left datasets recorded from real TORCS, with our camera and
with TORCS's own (`--camera torcs`)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from _hub_fixtures import run_cli

from torcs_lerobot.torcs import torcs_missing_reason

pytestmark = pytest.mark.skipif(torcs_missing_reason() is not None, reason=str(torcs_missing_reason()))


def test_record_pass_left_from_real_torcs(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from torcs_lerobot.sim import SCR_VECTOR_NAMES
    from torcs_recording.store import read_episode_sidecar

    root = tmp_path / "pass_left_torcs"
    result = run_cli(
        "cli",
        "--task",
        "pass_left",
        "--episodes",
        "2",
        "--frames",
        "60",
        "--image-size",
        "48x64",
        "--backend",
        "torcs",
        "--root",
        root,
        "--repo-id",
        "local/pass_left_torcs",
    )
    assert result.returncode == 0, result.stderr[-3000:]
    episodes = read_episode_sidecar(root)
    assert len(episodes) == 2
    assert all(record["backend"] == "torcs" and record["label"] == 1 for record in episodes)
    dataset = LeRobotDataset("local/pass_left_torcs", root=root, video_backend="pyav")
    assert (dataset.num_episodes, len(dataset)) == (2, 120)
    first, last = dataset[0], dataset[59]
    assert tuple(first["observation.image"].shape) == (3, 48, 64)
    assert float(first["observation.image"].std()) > 0.02  # a rendered scene, not a blank frame
    speed = SCR_VECTOR_NAMES.index("speedX")
    assert float(first["observation.sensors"][speed]) > 50.0  # rolling start: at speed from frame 0
    raced = SCR_VECTOR_NAMES.index("distRaced")
    assert float(last["observation.sensors"][raced]) > 80.0
    assert not np.allclose(first["observation.image"].numpy(), last["observation.image"].numpy())


@pytest.mark.skipif(torcs_missing_reason(gui=True) is not None, reason=str(torcs_missing_reason(gui=True)))
def test_record_pass_left_with_torcs_camera(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path / "pass_left_torcs_camera"
    result = run_cli(
        "cli",
        "--task",
        "pass_left",
        "--episodes",
        "1",
        "--frames",
        "60",
        "--backend",
        "torcs",
        "--camera",
        "torcs",
        "--root",
        root,
        "--repo-id",
        "local/pass_left_cam",
    )
    assert result.returncode == 0, result.stderr[-3000:]
    dataset = LeRobotDataset("local/pass_left_cam", root=root, video_backend="pyav")
    assert (dataset.num_episodes, len(dataset)) == (1, 60)
    first, last = dataset[0]["observation.image"], dataset[59]["observation.image"]
    assert tuple(first.shape) == (3, 110, 200) and float(first.std()) > 0.05

    def car_pixels(image: torch.Tensor) -> int:
        """car1-trb1's blue livery below the sky strip."""
        return int((image[2, 20:] - torch.maximum(image[0, 20:], image[1, 20:]) > 0.08).sum())

    assert car_pixels(first) > 30 and car_pixels(last) == 0  # the car ahead, then passed and behind
    assert not torch.allclose(first, last)
