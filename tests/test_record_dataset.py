"""torcs-record end to end: a real recording loads with stock LeRobot, keeps labels out of policy
inputs, reports discarded episodes, carries its card, and trains a stock policy."""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
from pathlib import Path

import pytest
from _hub_fixtures import subprocess_env

# 40 frames is at the edge of a pass: some seeds complete it, others do not (and are discarded).
RECORD_ARGS = ("--task", "pass_left", "--episodes", "2", "--frames", "40", "--image-size", "48x64", "--seed", "0")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    from torcs_recording.cli import main

    root = tmp_path_factory.mktemp("record") / "pass_left"
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        assert main([*RECORD_ARGS, "--root", str(root), "--repo-id", "local/pass_left"]) == 0
    return root, stdout.getvalue()


def test_recording_keeps_the_requested_episodes_and_reports_the_discarded(recorded):
    from torcs_recording.store import read_episode_sidecar, read_recording_info

    root, stdout = recorded
    episodes = read_episode_sidecar(root)
    discarded = read_recording_info(root)["discarded"]
    assert [record["episode_index"] for record in episodes] == [0, 1]
    assert len(discarded) >= 1, "the 40-frame pass should fail for some seeds"
    kept_seeds = [record["seed"] for record in episodes]
    discarded_seeds = [entry["seed"] for entry in discarded]
    assert sorted(kept_seeds + discarded_seeds) == list(range(len(kept_seeds) + len(discarded_seeds)))
    assert f"kept 2 episodes (80 frames), discarded {len(discarded)}" in stdout
    for seed in discarded_seeds:
        assert f"discarded seed {seed}:" in stdout
    assert f"dataset: {root}" in stdout
    for record in episodes:
        assert (
            record
            | {
                "task": "pass_left",
                "label": 1,
                "track": "tl-street",
                "backend": "embedded",
                "expert": "scripted",
                "frames": 40,
            }
            == record
        )


def test_dataset_loads_with_stock_lerobot_and_both_video_backends(recorded):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from torcs_lerobot.sim import SCR_VECTOR_NAMES

    root, _ = recorded
    frames = {}
    for backend in ("pyav", "torchcodec"):
        dataset = LeRobotDataset("local/pass_left", root=root, video_backend=backend)
        assert (dataset.num_episodes, len(dataset), dataset.fps) == (2, 80, 10)
        frames[backend] = dataset[45]
    item = frames["pyav"]
    assert tuple(item["observation.image"].shape) == (3, 48, 64)
    assert tuple(item["observation.state"].shape) == (10,) and tuple(item["observation.sensors"].shape) == (79,)
    assert int(item["latent_label"]) == 1 and item["task"] == "pass the car ahead"  # the family, never the side
    assert int(item["episode_index"]) == 1 and int(item["frame_index"]) == 5
    assert (frames["pyav"]["observation.image"] - frames["torchcodec"]["observation.image"]).abs().max() < 0.05
    features = dataset.meta.features
    assert features["observation.sensors"]["names"] == list(SCR_VECTOR_NAMES)
    assert features["action"]["names"] == ["steer", "accel", "brake"]
    assert features["observation.image"]["info"]["video.codec"] == "h264"
    assert features["latent_label"]["info"]["labels"] == {"0": "pass right", "1": "pass left"}  # what labels mean
    # What was recorded is what the env gives a policy: speeds in the state match the SCR sensors.
    sensors = item["observation.sensors"].numpy()
    assert item["observation.state"][0].item() == pytest.approx(sensors[SCR_VECTOR_NAMES.index("speedX")])


def test_latent_label_is_no_policy_input(recorded):
    from lerobot.configs.types import FeatureType
    from lerobot.utils.feature_utils import dataset_to_policy_features

    from torcs_recording.schema import dataset_features

    policy_features = dataset_to_policy_features(dataset_features((48, 64)))
    assert "latent_label" not in policy_features
    assert policy_features["observation.image"].type == FeatureType.VISUAL
    assert policy_features["observation.image"].shape == (3, 48, 64)
    assert policy_features["action"].type == FeatureType.ACTION


def test_card_is_rendered_into_the_readme(recorded):
    root, _ = recorded
    card = (root / "README.md").read_text()
    for text in (
        "A **pass** dataset",
        "evaluation only",
        "arXiv:1703.08840",
        "arXiv:1810.01266",
        '| `task` | string | | "pass the car ahead"',
        "Li, Yunzhu and Song, Jiaming and Ermon, Stefano",
        "48 x 64 RGB",
        "`observation.sensors`",
        'LeRobotDataset("local/pass_left")',
        "task_categories:\n- robotics",
    ):
        assert text in card, text
    # The label table ends before its note: markdown would read a note right under it as one more row.
    assert "| 0 | pass right |\n| 1 | pass left |\n\nAs a one-hot latent code" in card
    assert "brief" not in card


def test_lerobot_dataset_viz_saves_a_recording_headless(recorded, tmp_path):
    from rerun.experimental import RrdReader

    root, _ = recorded
    command = [
        str(Path(sys.executable).with_name("lerobot-dataset-viz")),
        "--repo-id",
        "local/pass_left",
        "--root",
        str(root),
        "--episode-index",
        "1",
        "--save",
        "1",
        "--output-dir",
        str(tmp_path),
        "--num-workers",
        "0",
    ]
    result = subprocess.run(
        command, env=subprocess_env(HF_HUB_OFFLINE="1"), capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr[-3000:]
    recording = tmp_path / "local_pass_left_episode_1.rrd"
    assert {"/observation.image", "/action"} <= set(RrdReader(str(recording)).store().schema().entity_paths())


def test_stock_lerobot_train_runs_on_the_recording(recorded, tmp_path):
    root, _ = recorded
    output = tmp_path / "train"
    command = [
        str(Path(sys.executable).with_name("lerobot-train")),
        "--dataset.repo_id=local/pass_left",
        f"--dataset.root={root}",
        "--dataset.video_backend=pyav",
        "--policy.type=act",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--policy.pretrained_backbone_weights=null",
        "--policy.chunk_size=4",
        "--policy.n_action_steps=4",
        "--policy.dim_model=32",
        "--policy.dim_feedforward=64",
        "--policy.n_encoder_layers=1",
        "--policy.n_decoder_layers=1",
        "--policy.n_heads=2",
        "--policy.latent_dim=8",
        f"--output_dir={output}",
        "--steps=2",
        "--batch_size=2",
        "--num_workers=0",
        "--env_eval_freq=0",
        "--save_freq=2",
        "--wandb.enable=false",
    ]
    result = subprocess.run(
        command, env=subprocess_env(HF_HUB_OFFLINE="1"), capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr[-3000:]
    config = json.loads((output / "checkpoints" / "last" / "pretrained_model" / "config.json").read_text())
    assert set(config["input_features"]) == {"observation.image", "observation.state", "observation.sensors"}
    assert set(config["output_features"]) == {"action"}


def test_perturbed_recording_drives_noisy_steering_and_stores_the_intended_action(tmp_path):
    """--perturb-steer (DART): the steering driven (the next frame's steer_t-1) is the stored action plus
    noise of about that std; the stored action is the expert's; the setting is written down."""
    import numpy as np
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from torcs_lerobot.envs.torcs_env import AUX_NAMES
    from torcs_recording.cli import main
    from torcs_recording.store import read_recording_info

    root = tmp_path / "pass_left"
    args = ["--task", "pass_left", "--episodes", "1", "--image-size", "32x48", "--perturb-steer", "0.05"]
    assert main([*args, "--root", str(root), "--repo-id", "local/perturbed"]) == 0
    assert read_recording_info(root)["perturb_steer"] == 0.05
    frames = LeRobotDataset("local/perturbed", root=root).hf_dataset.with_format("numpy")
    state, action = np.stack(frames["observation.state"]), np.stack(frames["action"])
    driven = state[1:, AUX_NAMES.index("steer_t-1")]
    offset = driven - action[:-1, 0]
    assert 0.02 < offset.std() < 0.08 and abs(offset.mean()) < 0.03  # the noise, around the intended action
    np.testing.assert_allclose(state[1:, AUX_NAMES.index("accel_t-1")], action[:-1, 1], atol=1e-6)  # accel as is
    assert main([*args[:-2], "--perturb-steer", "2", "--root", str(tmp_path / "x")]) == 2  # out of range: refused


def test_lane_perturbed_recording_stores_the_on_time_lane_change_while_driving_it_late(tmp_path):
    """--perturb-lane (DART on the traffic lane change): the expert driven pulls out late, so for a stretch
    of frames before its own lane change the stored steering (the expert deciding on time) already leads
    it towards the lane it then moves to; elsewhere the stored action is the one driven. Refused off traffic."""
    import numpy as np
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from torcs_lerobot.envs.torcs_env import AUX_NAMES
    from torcs_recording.cli import main
    from torcs_recording.store import read_recording_info

    root = tmp_path / "traffic"
    args = ["--task", "traffic", "--episodes", "1", "--frames", "200", "--image-size", "32x48", "--seed", "0"]
    assert main([*args, "--perturb-lane", "25", "--root", str(root), "--repo-id", "local/lane"]) == 0
    assert read_recording_info(root)["perturb_lane"] == 25
    frames = LeRobotDataset("local/lane", root=root).hf_dataset.with_format("numpy")
    state, action = np.stack(frames["observation.state"]), np.stack(frames["action"])
    driven = state[1:, AUX_NAMES.index("steer_t-1")]  # no --perturb-steer: the driven expert's own steering
    lead = action[:-1, 0] - driven
    early = np.flatnonzero(np.abs(lead) > 1e-3)
    assert len(early) >= 5, "seed 0 meets a slower car within 200 frames: the on-time expert pulls out first"
    side = np.sign(lead[early[0]])
    gaps = np.flatnonzero(np.diff(early) > 1)
    block = early[: gaps[0] + 1] if len(gaps) else early
    assert (np.sign(lead[block]) == side).all()  # one stretch, leading to one side
    later = driven[block[-1] + 1 : block[-1] + 20]
    assert (np.sign(later) == side).any() and np.abs(later).max() > 0.1  # the late expert then moves over too
    refused = ["--episodes", "1", "--image-size", "32x48", "--root", str(tmp_path / "x")]
    assert main(["--task", "pass_left", *refused, "--perturb-lane", "25"]) == 2  # traffic's decision only
    assert main(["--task", "traffic", *refused, "--perturb-lane", "60"]) == 2  # beyond the expert's 45 m


@pytest.mark.parametrize(
    ("option", "value", "beyond"),
    [("--perturb-headway", 0.8, 1.0), ("--perturb-reaction", 55.0, 56.0)],
    ids=["headway", "reaction"],
)
def test_following_perturbed_recording_stores_the_expert_slowing_more_than_the_one_driven(
    tmp_path, option, value, beyond
):
    """DART on following: with --perturb-headway the expert driven follows the car ahead closer than its own
    1 s; with --perturb-reaction it takes no notice of one until it is within 5 m (60 m less 55), coming up
    on it at speed. Either way each stored action is the unperturbed expert's, which keeps its headway and
    began following long before: on the frames where they differ it slows down more than the one driven
    (less throttle or more brake, never the other way), and it steers as driven. Refused off traffic and
    beyond the expert's own headway or reach."""
    import numpy as np
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from torcs_lerobot.envs.torcs_env import AUX_NAMES
    from torcs_recording.cli import main
    from torcs_recording.store import read_recording_info

    root = tmp_path / "traffic"
    args = ["--task", "traffic", "--episodes", "1", "--image-size", "32x48", "--seed", "0", option, str(value)]
    assert main([*args, "--root", str(root), "--repo-id", "local/following"]) == 0
    assert read_recording_info(root)[option[2:].replace("-", "_")] == value
    frames = LeRobotDataset("local/following", root=root).hf_dataset.with_format("numpy")
    state, action = np.stack(frames["observation.state"]), np.stack(frames["action"])
    driven = {name: state[1:, AUX_NAMES.index(f"{name}_t-1")] for name in ("steer", "accel", "brake")}
    more_brake = action[:-1, 2] - driven["brake"]
    less_accel = driven["accel"] - action[:-1, 1]
    assert (more_brake > 0.05).sum() >= 10, "seed 0 comes up behind a slower car"
    assert (more_brake > -1e-3).all() and (less_accel > -1e-3).all()  # the stored action only ever slows more
    np.testing.assert_allclose(action[:-1, 0], driven["steer"], atol=1e-6)
    refused = ["--episodes", "1", "--image-size", "32x48", "--root", str(tmp_path / "x")]
    assert main(["--task", "pass_left", *refused, option, str(value)]) == 2  # traffic's following only
    assert main(["--task", "traffic", *refused, option, str(beyond)]) == 2


def test_exact_video_decodes_to_the_rendered_pixels(tmp_path):
    """--video exact: every stored frame decodes, with both of LeRobot's video backends, to the very pixels
    the env rendered (replayed from the stored actions); compact is a few levels off; the mode is written
    down, a resume keeps it, and an unknown one is refused."""
    import numpy as np
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from torcs_lerobot.envs.torcs_env import TorcsEnv
    from torcs_lerobot.tasks import make_scenario
    from torcs_recording.cli import main
    from torcs_recording.store import read_episode_sidecar, read_recording_info

    args = ["--task", "pass_left", "--episodes", "1", "--image-size", "32x48"]
    errors = {}
    for video in ("exact", "compact"):
        root = tmp_path / video
        assert main([*args, "--video", video, "--root", str(root), "--repo-id", f"local/{video}"]) == 0
        assert read_recording_info(root)["video"] == video
        (episode,) = read_episode_sidecar(root)
        env = TorcsEnv(task="pass_left", image_size=(32, 48), control_steps_per_step=5)
        for backend in ("pyav", "torchcodec"):
            dataset = LeRobotDataset(f"local/{video}", root=root, video_backend=backend)
            rendered, decoded = [], []
            env.reset(seed=episode["seed"], options={"scenario": make_scenario("pass_left", episode["seed"])})
            for index in range(len(dataset)):
                item = dataset[index]
                rendered.append(env.render().astype(int))
                decoded.append((item["observation.image"] * 255).round().permute(1, 2, 0).numpy().astype(int))
                env.step(item["action"].numpy())
            errors[video, backend] = np.abs(np.stack(rendered) - np.stack(decoded))
    for backend in ("pyav", "torchcodec"):
        assert errors["exact", backend].max() == 0
        assert errors["compact", backend].mean() > 0.5
    assert main([*args, "--video", "exact", "--resume", "--root", str(tmp_path / "compact")]) == 2
    assert main([*args, "--video", "raw", "--root", str(tmp_path / "x")]) == 2
