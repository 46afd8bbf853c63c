"""Stock LeRobot console scripts with our plugins: multi-dataset merge, lerobot-train of torcs_bc,
lerobot-eval of the checkpoint (and of an infogail policy with a fixed code) in the `torcs` env."""

from __future__ import annotations

import json

import lerobot_policy_torcs  # noqa: F401  (registers the policy types and the torcs env)
import pytest
import torch
from _policy_fixtures import IMAGE_SIZE, MERGED_REPO, pass_datasets, run_console  # noqa: F401

EVAL_ARGS = (
    "--env.type=torcs", "--env.task=pass_left", f"--env.image_height={IMAGE_SIZE[0]}",
    f"--env.image_width={IMAGE_SIZE[1]}", "--env.episode_length=8", "--eval.n_episodes=2", "--eval.batch_size=2",
    "--eval.use_async_envs=false", "--policy.device=cpu",
)  # fmt: skip


def test_merged_dataset_holds_both_sides(pass_datasets):  # noqa: F811
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    meta = LeRobotDatasetMetadata(MERGED_REPO, root=pass_datasets["merged"])
    assert meta.total_episodes == 4 and meta.total_frames == 240
    assert "latent_label" in meta.features and "observation.image" in meta.features


@pytest.fixture(scope="module")
def bc_checkpoint(pass_datasets, tmp_path_factory):  # noqa: F811
    out = tmp_path_factory.mktemp("train") / "bc"
    run_console(
        "lerobot-train", f"--dataset.repo_id={MERGED_REPO}", f"--dataset.root={pass_datasets['merged']}",
        "--dataset.video_backend=pyav", "--policy.type=torcs_bc", "--policy.device=cpu", "--policy.push_to_hub=false",
        f"--output_dir={out}", "--steps=3", "--batch_size=4", "--num_workers=0", "--env_eval_freq=0",
        "--save_freq=3", "--log_freq=1",
    )  # fmt: skip
    return out / "checkpoints" / "last" / "pretrained_model"


def test_lerobot_train_writes_a_torcs_bc_checkpoint(bc_checkpoint):
    config = json.loads((bc_checkpoint / "config.json").read_text())
    assert config["type"] == "torcs_bc"
    assert sorted(config["input_features"]) == ["observation.image", "observation.state"]
    steps = json.loads((bc_checkpoint / "policy_preprocessor.json").read_text())["steps"]
    assert any(step.get("registry_name") == "torcs_keep_declared_inputs" for step in steps)


def check_eval_output(out, episodes: int) -> dict:
    info = json.loads((out / "eval_info.json").read_text())
    overall = info["overall"]
    assert overall["n_episodes"] == episodes
    assert len(overall["video_paths"]) == episodes and all(
        (out / "videos").rglob("*.mp4") for _ in overall["video_paths"]
    )
    return overall


def test_lerobot_eval_runs_the_trained_checkpoint_in_the_torcs_env(bc_checkpoint, tmp_path):
    run_console("lerobot-eval", f"--policy.path={bc_checkpoint}", *EVAL_ARGS, f"--output_dir={tmp_path}")
    check_eval_output(tmp_path, 2)
    assert sorted(p.name for p in (tmp_path / "videos").rglob("*.mp4")) == ["eval_episode_0.mp4", "eval_episode_1.mp4"]


def test_lerobot_eval_runs_infogail_with_a_fixed_code(pass_datasets, tmp_path):  # noqa: F811
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
    from lerobot.policies.factory import make_policy, make_policy_config, make_pre_post_processors

    meta = LeRobotDatasetMetadata(MERGED_REPO, root=pass_datasets["merged"])
    torch.manual_seed(0)
    config = make_policy_config("infogail", device="cpu", push_to_hub=False)
    policy = make_policy(config, ds_meta=meta)
    preprocessor, postprocessor = make_pre_post_processors(config, dataset_stats=meta.stats)
    folder = tmp_path / "infogail"
    for part in (policy, preprocessor, postprocessor):
        part.save_pretrained(folder)
    run_console(
        "lerobot-eval",
        f"--policy.path={folder}",
        "--policy.latent_code=1",
        *EVAL_ARGS,
        "--eval.n_episodes=1",
        "--eval.batch_size=1",
        f"--output_dir={tmp_path / 'eval'}",
    )
    check_eval_output(tmp_path / "eval", 1)


def test_torcs_env_config():
    from lerobot.envs.configs import EnvConfig

    from torcs_lerobot.tasks import family_text

    config = EnvConfig.get_choice_class("torcs")(task="pass", fps=10)
    assert config.gym_kwargs["control_steps_per_step"] == 5 and config.gym_id == "torcs_lerobot/Torcs-v0"
    assert config.features["pixels"].shape == (110, 200, 3) and config.features_map["agent_pos"] == "observation.state"
    with pytest.raises(ValueError, match="env.fps=7"):
        EnvConfig.get_choice_class("torcs")(fps=7)
    envs = EnvConfig.get_choice_class("torcs")(task="pass_left", image_height=32, image_width=48).create_envs(1)
    vec = envs["torcs"][0]
    try:
        observation, _ = vec.reset(seed=0)
        assert observation["pixels"].shape == (1, 32, 48, 3) and observation["agent_pos"].shape == (1, 10)
        assert vec.metadata["render_fps"] == 10 and vec.call("_max_episode_steps") == (300,)
        assert vec.call("episode_steps") == (300,)  # the env itself ends (and judges) the episode
        # What LeRobot may pass to a policy about the task names the family, never the side; an async
        # worker asked for a missing `task_description` would shut down.
        assert vec.call("task") == ("pass",) and vec.call("task_description") == (family_text("pass_left"),)
        assert "left" not in family_text("pass_left")
    finally:
        vec.close()
