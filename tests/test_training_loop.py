"""torcs-train end to end at tiny size for gail, infogail, causal_infogail and ddpg, through the real
console scripts: the checkpoint it writes loads in torcs-eval and in lerobot-eval, and resume continues."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import lerobot_policy_torcs  # noqa: F401  (registers the policy types and the torcs env)
import pytest
from _policy_fixtures import IMAGE_SIZE, pass_datasets, run_console  # noqa: F401

from torcs_lerobot.evaluation.eval_cli import format_table
from torcs_lerobot.tasks import EVAL_SEEDS, TRAIN_SEEDS
from torcs_lerobot.training.expert import check_demonstrations

BIN = Path(sys.executable).parent

TINY_NETS = (
    "--policy.cnn_channels=[4,4,4,4]", "--policy.trunk_channels=4", "--policy.hidden_dims=[8]",
    "--policy.critic_channels=[4,4]", "--policy.critic_image_size=[16,16]", "--policy.critic_hidden_dims=[8]",
)  # fmt: skip
TINY_LOOP = (
    "--env.num_envs=1", "--env.max_frames=6", f"--env.image_size=[{IMAGE_SIZE[0]},{IMAGE_SIZE[1]}]",
    "--loop.iterations=2", "--loop.first_paths=2", "--loop.paths_per_iteration=2", "--loop.critic_batch=8",
    "--loop.critic_steps_first=2", "--loop.critic_steps=2", "--loop.posterior_steps=2", "--loop.posterior_batch=8",
    "--loop.value_steps=2", "--loop.bc.steps=2", "--loop.bc.batch_size=8", "--loop.bc.posterior_steps=2",
    "--loop.ppo_epochs=1",
    "--loop.vae_steps=2", "--loop.vae_window=4", "--loop.vae_batch=2", "--save_freq=1",
)  # fmt: skip
LEROBOT_EVAL = (
    "--env.type=torcs", "--env.task=pass_left", f"--env.image_height={IMAGE_SIZE[0]}",
    f"--env.image_width={IMAGE_SIZE[1]}", "--env.episode_length=4", "--eval.n_episodes=1", "--eval.batch_size=1",
    "--eval.use_async_envs=false", "--policy.device=cpu",
)  # fmt: skip


def common(policy_type: str, root, out) -> list[str]:
    return [f"--policy.type={policy_type}", "--policy.device=cpu", "--policy.push_to_hub=false",
            f"--dataset.root={root}", f"--output_dir={out}"]  # fmt: skip


@pytest.fixture(scope="module")
def mixed_dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("mixed") / "mixed"
    # one whole mixed run (140 frames: the judge keeps only episodes that did both sub-tasks)
    run_console("torcs-record", "--task", "mixed", "--episodes", "1", "--image-size",
                f"{IMAGE_SIZE[0]}x{IMAGE_SIZE[1]}", "--root", root, "--repo-id", "local/mixed")  # fmt: skip
    return root


def metrics_of(out) -> list[dict]:
    return [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]


def check_checkpoints(out, iterations: int) -> None:
    last = out / "checkpoints" / "last"
    assert last.is_symlink() and last.resolve().name == f"{iterations:06d}"
    for name in ("config.json", "model.safetensors", "train_config.json", "policy_preprocessor.json"):
        assert (last / "pretrained_model" / name).exists(), name
    assert (last / "training_state" / "loop_state.json").exists()


def lerobot_eval(out, tmp_path, *extra) -> None:
    run_console("lerobot-eval", f"--policy.path={out / 'checkpoints/last/pretrained_model'}", *LEROBOT_EVAL, *extra,
                f"--output_dir={tmp_path / 'lerobot_eval'}")  # fmt: skip
    info = json.loads((tmp_path / "lerobot_eval" / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 1


def torcs_eval(out, tmp_path, task: str, *extra) -> dict:
    run_console("torcs-eval", f"--policy.path={out / 'checkpoints/last/pretrained_model'}", f"--task={task}",
                "--episodes=2", "--expert_episodes=1", "--max_frames=6", *extra,
                f"--output_dir={tmp_path / 'eval'}")  # fmt: skip
    report = json.loads((tmp_path / "eval" / "eval.json").read_text())
    assert report["seeds"][0] in EVAL_SEEDS
    assert (tmp_path / "eval" / "trajectories.png").exists()
    return report


def test_infogail_trains_evaluates_and_resumes(pass_datasets, tmp_path):  # noqa: F811
    out = tmp_path / "run"
    root = f"{pass_datasets['pass_left']},{pass_datasets['pass_right']}"
    # The default vectorization (torcs_lerobot.envs.vector), on one env.
    result = run_console("torcs-train", *common("infogail", root, out), "--env.task=pass", *TINY_NETS, *TINY_LOOP)
    # INFO lines reach the terminal (importing lerobot once hid them)
    assert "BC EM from the as_recorded k-means start" in result.stderr
    rows = metrics_of(out)
    assert [r["iteration"] for r in rows] == [1, 2]
    assert rows[0]["episodes"] == 2 and rows[1]["episodes"] == 4
    for key in ("dist_code0", "dist_code1", "code_behaviour_acc", "posterior_acc_demos", "wasserstein", "kl"):
        assert key in rows[-1], key
    assert (out / "metrics.csv").read_text().count("\n") == 3
    episodes = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert [e["code"] for e in episodes] == [0, 1, 0, 1]  # alternated per episode ...
    seeds = [e["seed"] for e in episodes]
    assert seeds[0] == seeds[1] and seeds[2] == seeds[3] == seeds[0] + 1  # ... each seed driven with both codes
    assert all(e["behaviour"] in (-1, 0, 1) and e["seed"] in TRAIN_SEEDS for e in episodes)
    check_checkpoints(out, 2)
    state = json.loads((out / "checkpoints/last/training_state/loop_state.json").read_text())
    # rollouts ran on training seeds above the demonstrations' (recorded from seed 0), never evaluation seeds
    assert state["next_seed"] in TRAIN_SEEDS and state["next_seed"] >= 4
    # the demonstrations' inferred codes, one per frame, kept for the posterior's anchor after a resume
    assert len(state["demo_codes"]) == 4 * 60 and set(state["demo_codes"]) == {0, 1}

    report = torcs_eval(out, tmp_path, "pass", "--videos=1")
    assert set(report["per_code"]) == {"0", "1"}
    # success first, and the distance against the scripted experts' on the same seeds
    assert set(report["experts"]["per_task"]) == {"pass_left", "pass_right"}
    assert report["experts"]["overall"]["episodes"] == 4 and report["experts"]["overall"]["dist_mean"] > 0
    for summary in (report["overall"], *report["per_code"].values()):
        assert 0.0 <= summary["success_rate"] <= 1.0
        ratio = summary["dist_mean"] / report["experts"]["overall"]["dist_mean"]
        assert summary["dist_vs_experts"] == pytest.approx(ratio)
    table = format_table(report)
    assert table.splitlines()[1].split()[:4] == ["code", "episodes", "success", "dist"]
    assert any(line.split()[0] == "experts" for line in table.splitlines())
    assert 0.0 <= report["code_behaviour_accuracy"] <= 1.0
    assert 0.5 <= report["posterior_accuracy_expert_pairs"] <= 1.0  # best assignment of 2 codes
    assert len(list((tmp_path / "eval").glob("video_code*_seed*.mp4"))) == 2
    lerobot_eval(out, tmp_path, "--policy.latent_code=0")

    # Resume: one more iteration from the last checkpoint, with its seed stream and episode count.
    result = run_console("torcs-train", *common("infogail", root, out), "--env.task=pass", *TINY_NETS,
                         *[a for a in TINY_LOOP if not a.startswith("--loop.iterations")], "--loop.iterations=3",
                         "--resume=true")  # fmt: skip
    assert "resumed from" in result.stderr
    rows = metrics_of(out)
    assert [r["iteration"] for r in rows] == [1, 2, 3] and rows[-1]["episodes"] == 6
    check_checkpoints(out, 3)
    resumed = json.loads((out / "checkpoints/last/training_state/loop_state.json").read_text())
    assert resumed["next_seed"] > state["next_seed"]


def test_checkpoint_selection_on_held_back_training_seeds_points_best_at_the_top_scorer(pass_datasets, tmp_path):  # noqa: F811
    out = tmp_path / "run"
    root = f"{pass_datasets['pass_left']},{pass_datasets['pass_right']}"
    # the held-back seed is the rollouts' first one: they must go around it; the demonstrations are
    # also learnt as their mirror images (each pass_left one is a pass_right one too)
    result = run_console(
        "torcs-train", *common("infogail", root, out), "--env.task=pass", "--env.vectorization=sync", *TINY_NETS,
        *TINY_LOOP, "--loop.iterations=3", "--save_freq=10", "--env.first_seed=4", "--loop.select.every=2",
        "--loop.select.episodes=1", "--loop.select.first_seed=4", "--loop.select.versus_experts=true",
        "--dataset.mirror=true",
    )  # fmt: skip
    assert "demonstrations: 480 frames with their mirror images" in result.stdout + result.stderr
    rows = metrics_of(out)
    assert [r["iteration"] for r in rows if "select_score" in r] == [1, 2, 3]  # the first, every 2nd, the last
    assert all(0.0 <= r["select_score"] <= r["select_success"] <= 1.0 and r["seconds_select"] > 0 for r in rows)
    # the distance against the scripted experts' on the held-back seed weighs the score, capped at 1
    for r in rows:
        versus = min(1.0, r["select_dist_vs_experts"])
        assert r["select_score"] == pytest.approx(r["select_success"] * r["select_code_acc"] * versus)
    assert 4 not in {json.loads(line)["seed"] for line in (out / "episodes.jsonl").read_text().splitlines()}
    top = max(rows, key=lambda r: (r["select_score"], r["select_dist"], -r["iteration"]))
    assert [r["iteration"] for r in rows if r["select_best"]][-1] == top["iteration"]
    best = out / "checkpoints" / "best"
    assert best.is_symlink() and best.resolve().name == f"{top['iteration']:06d}"
    assert (best / "pretrained_model" / "model.safetensors").exists()
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["000001", "000002", "000003", "best", "last"]
    state = json.loads((out / "checkpoints/last/training_state/loop_state.json").read_text())
    assert state["best"]["iteration"] == top["iteration"]


def test_gail_with_ppo(pass_datasets, tmp_path):  # noqa: F811
    out = tmp_path / "run"
    run_console("torcs-train", *common("gail", pass_datasets["pass_left"], out), "--env.task=pass_left",
                "--env.vectorization=sync", "--loop.update=ppo", "--loop.bc_weight=1", "--loop.bc_batch=8",
                *TINY_NETS, *TINY_LOOP)  # fmt: skip
    rows = metrics_of(out)
    assert len(rows) == 2 and "ppo_loss" in rows[-1] and "posterior_acc_demos" not in rows[-1]
    assert rows[-1]["bc_error_demos"] >= 0  # the BC-regularised step, without a code
    assert 0.0 <= rows[-1]["success_rate"] <= 1.0 and rows[-1]["seconds_policy"] > 0
    check_checkpoints(out, 2)
    report = torcs_eval(out, tmp_path, "pass")
    assert set(report["per_code"]) == {"-1"} and "posterior_accuracy_expert_pairs" not in report
    lerobot_eval(out, tmp_path)


def test_causal_infogail_on_mixed_runs(mixed_dataset, tmp_path):
    out = tmp_path / "run"
    result = run_console("torcs-train", *common("causal_infogail", mixed_dataset, out), "--env.task=mixed",
                         "--env.vectorization=async", *TINY_NETS, *TINY_LOOP)  # fmt: skip
    assert "sub-task codes by segmental k-means: 2 runs per demonstration" in result.stderr
    assert len(metrics_of(out)) == 2
    check_checkpoints(out, 2)
    # the frames' codes anchor Q for the rest of the run (and after a resume): two runs of 2 codes
    codes = json.loads((out / "checkpoints/last/training_state/loop_state.json").read_text())["demo_codes"]
    assert len(codes) == 140 and sum(a != b for a, b in zip(codes, codes[1:])) == 1
    report = torcs_eval(out, tmp_path, "mixed")
    assert 0.5 <= report["subtask_accuracy_per_frame"] <= 1.0
    assert 0.5 <= report["subtask_accuracy_one_code"] <= 1.0  # the floor: one code for every frame
    lerobot_eval(out, tmp_path)


def test_causal_infogail_with_the_vae_pretraining(mixed_dataset, tmp_path):
    out = tmp_path / "run"
    result = run_console("torcs-train", *common("causal_infogail", mixed_dataset, out), "--env.task=mixed",
                         "--loop.bc.codes=vae", "--env.vectorization=sync", *TINY_NETS, *TINY_LOOP)  # fmt: skip
    assert "VAE pre-training" in result.stderr and "segmental k-means" not in result.stderr
    assert len(metrics_of(out)) == 2
    assert json.loads((out / "checkpoints/last/training_state/loop_state.json").read_text())["demo_codes"] is None


def test_ddpg(pass_datasets, tmp_path):  # noqa: F811
    out = tmp_path / "run"
    run_console("torcs-train", *common("ddpg", pass_datasets["pass_left"], out), "--env.task=pass",
                "--env.vectorization=sync", "--env.num_envs=1", "--env.max_frames=6", "--policy.hidden_dims=[8,8]",
                "--ddpg.steps=16", "--ddpg.warmup_steps=4", "--ddpg.batch_size=4", "--ddpg.log_every=8",
                "--save_freq=1")  # fmt: skip
    rows = metrics_of(out)
    assert [r["env_steps"] for r in rows] == [8, 16] and rows[-1]["critic_loss"] is not None
    check_checkpoints(out, 2)
    report = torcs_eval(out, tmp_path, "pass")
    assert report["overall"]["episodes"] == 2
    lerobot_eval(out, tmp_path)


def start_up_error(script: str, *args: str) -> str:
    """The one line a console script exits with on bad input (no traceback)."""
    result = subprocess.run([str(BIN / script), *map(str, args)], capture_output=True, text=True, timeout=120)
    assert result.returncode != 0
    assert "Traceback" not in result.stderr, result.stderr[-2000:]
    return result.stderr.strip().splitlines()[-1]


def test_bad_input_is_one_clear_line(tmp_path):
    args = ("--policy.type=infogail", "--policy.push_to_hub=false", f"--output_dir={tmp_path / 'o'}")
    assert "is not a LeRobot dataset" in start_up_error("torcs-train", *args, f"--dataset.root={tmp_path}")
    ddpg = ("--policy.type=ddpg", *args[1:], "--dataset.mirror=true")
    assert "--dataset.mirror: DDPG learns from the env" in start_up_error("torcs-train", *ddpg)
    sided = (
        *args,
        f"--dataset.root={tmp_path}",
        "--policy.latent_dim=2",
        "--policy.mirror_symmetric=true",
        "--env.task=pass",
    )
    assert "--policy.mirror_symmetric with codes on --env.task=pass" in start_up_error("torcs-train", *sided)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (("--env.task=pass", "--env.image_size=[110,200]"),
         "holds 32x48 camera frames, but --env.image_size=[110,200]: pass --env.image_size=[32,48]"),
        (("--env.task=turn", f"--env.image_size=[{IMAGE_SIZE[0]},{IMAGE_SIZE[1]}]"),
         "holds pass_left demonstrations, but --env.task=turn: pass --env.task=pass"),
    ],
)  # fmt: skip
def test_demonstrations_that_do_not_fit_are_refused_before_any_work(pass_datasets, tmp_path, extra, message):  # noqa: F811
    out = tmp_path / "run"
    line = start_up_error("torcs-train", *common("infogail", pass_datasets["pass_left"], out), *extra)
    assert line.startswith("torcs-train: error: --dataset.root") and message in line
    assert not out.exists()  # refused at start-up: no BC initialisation, nothing written


def test_demonstrations_recorded_otherwise_than_the_preset_was_measured_get_a_warning(pass_datasets, caplog):  # noqa: F811
    clean = str(pass_datasets["pass_left"])  # recorded without --perturb-steer
    check_demonstrations(clean, "pass", IMAGE_SIZE, 10, {"perturb_steer": 0.1})
    assert "was recorded with --perturb-steer 0, but these settings were measured on demonstrations recorded " \
           "with --perturb-steer 0.1" in caplog.text  # fmt: skip
    caplog.clear()
    check_demonstrations(clean, "pass", IMAGE_SIZE, 10, {"perturb_steer": 0.0})
    check_demonstrations(str(pass_datasets["merged"]), "pass", IMAGE_SIZE, 10, {"perturb_steer": 0.1})  # no info
    assert "perturb-steer" not in caplog.text
    check_demonstrations(clean, "pass", IMAGE_SIZE, 10, {"perturb_steer": 0.0, "perturb_lane": 25.0})
    assert "was recorded with --perturb-lane 0, but these settings were measured on demonstrations recorded " \
           "with --perturb-lane 25" in caplog.text and "perturb-steer" not in caplog.text  # fmt: skip


def test_a_checkpoint_is_evaluated_on_its_own_task_family(pass_datasets, tmp_path):  # noqa: F811
    out = tmp_path / "run"
    run_console("torcs-train", *common("gail", pass_datasets["pass_left"], out), "--env.task=pass",
                "--env.vectorization=sync", *TINY_NETS, *TINY_LOOP, "--loop.iterations=1")  # fmt: skip
    line = start_up_error("torcs-eval", f"--policy.path={out / 'checkpoints/last/pretrained_model'}", "--task=turn",
                          f"--output_dir={tmp_path / 'eval'}")  # fmt: skip
    assert line == (
        f"torcs-eval: error: --policy.path={out / 'checkpoints/last/pretrained_model'} was trained on pass, "
        "not turn: pass --task=pass, or a checkpoint trained on turn"
    )
    assert not (tmp_path / "eval" / "eval.json").exists()
