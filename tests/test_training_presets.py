"""Every shipped torcs-train preset parses as torcs-train parses it, and `--preset` resolves to it."""

# no `from __future__ import annotations`: parser.wrap reads the annotation as a class

import sys

import draccus
import lerobot_policy_torcs  # noqa: F401  (registers the policy types draccus decodes)
import pytest
from lerobot.configs import parser

from torcs_lerobot.tasks import EVAL_SEEDS, TRAIN_SEEDS, family_of
from torcs_lerobot.training.config import TYPES, TorcsTrainConfig
from torcs_lerobot.training.presets import PRESETS_DIR, available_presets, expand_preset, preset_path


@parser.wrap()
def parse(cfg: TorcsTrainConfig) -> TorcsTrainConfig:
    return cfg


def parsed(monkeypatch, *args: str) -> TorcsTrainConfig:
    monkeypatch.setattr(sys, "argv", ["torcs-train", *expand_preset(list(args))])
    return parse()


def test_the_benchmarks_presets_are_shipped():
    names = set(available_presets())
    assert {"infogail_pass", "infogail_turn", "infogail_traffic", "gail_traffic", "causal_infogail_mixed"} <= names
    assert all((PRESETS_DIR / f"{name}.json").is_file() for name in names)


@pytest.mark.parametrize("name", available_presets())
def test_a_preset_parses_and_the_command_line_overrides_it(monkeypatch, tmp_path, name):
    cfg = parsed(monkeypatch, f"--preset={name}", f"--output_dir={tmp_path}", "--seed=7")
    assert cfg.policy.type in TYPES and cfg.seed == 7 and cfg.output_dir == str(tmp_path)
    assert family_of(cfg.env.task) == cfg.env.task  # presets train a family, never a stated side
    assert tuple(cfg.env.image_size) == (56, 100) and cfg.time_limit_min is not None
    assert cfg.time_limit_min <= 30  # the learning benchmark's per-run budget on a 2-core machine
    held_back = cfg.loop.select.reserved_seeds()  # checkpoint selection's seeds, where it selects
    assert all(seed in TRAIN_SEEDS and seed not in EVAL_SEEDS for seed in held_back)


def test_the_mixed_preset_hands_on_the_checkpoint_that_drove_best_on_held_back_training_seeds(monkeypatch, tmp_path):
    cfg = parsed(monkeypatch, "--preset=causal_infogail_mixed", f"--output_dir={tmp_path}")
    assert cfg.loop.select.every > 0 and len(cfg.loop.select.reserved_seeds()) == cfg.loop.select.episodes
    assert cfg.loop.bc.steps == 4000  # the BC start the selection can keep (docs/training.md, "Mixed")


def test_the_pass_preset_reads_the_opponents_and_regularises_with_bc(monkeypatch, tmp_path):
    cfg = parsed(monkeypatch, "--preset", "infogail_pass", f"--output_dir={tmp_path}", "--loop.bc_weight=5")
    assert {"trackPos", "angle", "opponents_0", "opponents_35"} <= set(cfg.policy.state_sensors)
    assert cfg.loop.bc_weight == 5  # overridden on the command line
    assert draccus.parse(TorcsTrainConfig, preset_path("infogail_pass"), args=[]).loop.bc_weight == 1000


@pytest.mark.parametrize(
    "name",
    [
        "infogail_pass",
        "infogail_pass_camera",
        "infogail_turn",
        "infogail_turn_camera",
        "infogail_traffic",
        "gail_traffic",
        "causal_infogail_mixed",
    ],
)
def test_the_presets_measured_on_dart_demonstrations_say_so(monkeypatch, tmp_path, name):
    cfg = parsed(monkeypatch, f"--preset={name}", f"--output_dir={tmp_path}", "--dataset.root=a,b")
    assert cfg.dataset.perturb_steer == 0.1 and cfg.dataset.root == "a,b"  # the file's and the command line's


def test_a_bad_preset_names_the_ones_there_are():
    with pytest.raises(ValueError, match="--preset=nope: no such preset; choose one of .*infogail_pass"):
        expand_preset(["--preset=nope"])
    with pytest.raises(ValueError, match="not both"):
        expand_preset(["--preset=infogail_pass", "--config_path=x.json"])


def test_the_learning_benchmark_checks_every_run_it_is_asked_for_before_any_work():
    from benchmarks.bench_learning import parse_runs

    assert parse_runs("infogail_pass:1, bc_traffic:2") == [("infogail_pass", "1"), ("bc_traffic", "2")]
    for bad in ("infogail_pass:1,infogail_pas:2", "infogail_pass", "infogail_pass:x"):
        with pytest.raises(ValueError, match=r"LEARNING_RUNS=.*: bad item .*NAME one of .*causal_infogail_mixed"):
            parse_runs(bad)
