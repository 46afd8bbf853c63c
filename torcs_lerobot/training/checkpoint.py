"""Checkpoints in lerobot-train's layout, so that lerobot-eval and torcs-eval load them as they are.

    OUT/checkpoints/<step>/pretrained_model/   config.json, model.safetensors, processors, train_config.json
    OUT/checkpoints/<step>/training_state/     optimizers, rng state, training_step.json, loop_state.json
    OUT/checkpoints/last -> <step>
    OUT/checkpoints/best -> <step>      with --loop.select.every: the one that drove best (training/selection.py)

The replay buffer is not saved: a resumed run refills it with its first iteration's rollouts.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import draccus
import torch
from lerobot.common.train_utils import (
    get_step_checkpoint_dir,
    load_training_state,
    save_training_state,
    update_last_checkpoint,
)
from lerobot.utils.constants import PRETRAINED_MODEL_DIR, TRAINING_STATE_DIR

LOOP_STATE = "loop_state.json"
BEST = "best"
TRAIN_CONFIG = "train_config.json"


def save_checkpoint(
    output_dir: Path,
    step: int,
    total_steps: int,
    cfg: Any,
    policy,
    preprocessor,
    postprocessor,
    optimizers: dict[str, torch.optim.Optimizer],
    loop_state: dict,
) -> Path:
    """Write checkpoint `step` and point `last` at it."""
    checkpoint_dir = get_step_checkpoint_dir(output_dir, total_steps, step)
    pretrained = checkpoint_dir / PRETRAINED_MODEL_DIR
    policy.save_pretrained(pretrained)
    preprocessor.save_pretrained(pretrained)
    postprocessor.save_pretrained(pretrained)
    with open(pretrained / TRAIN_CONFIG, "w") as f, draccus.config_type("json"):  # JSON, as lerobot-train's
        draccus.dump(cfg, f, indent=4)
    save_training_state(checkpoint_dir, step, optimizers or None)
    (checkpoint_dir / TRAINING_STATE_DIR / LOOP_STATE).write_text(json.dumps(loop_state, indent=2))
    update_last_checkpoint(checkpoint_dir)
    return checkpoint_dir


def last_checkpoint(output_dir: Path) -> Path:
    return (output_dir / "checkpoints" / "last").resolve()


def update_best_checkpoint(checkpoint_dir: Path) -> None:
    """Point `checkpoints/best` at `checkpoint_dir` (a relative link, as lerobot's `last`)."""
    link = checkpoint_dir.parent / BEST
    if link.is_symlink():
        link.unlink()
    link.symlink_to(os.path.relpath(checkpoint_dir, link.parent))


def chosen_checkpoint(output_dir: Path) -> Path:
    """The checkpoint a run hands on: `best` where the run selected one, else `last`."""
    checkpoints = Path(output_dir) / "checkpoints"
    return (checkpoints / BEST if (checkpoints / BEST).exists() else checkpoints / "last").resolve()


def load_loop_state(checkpoint_dir: Path, optimizers: dict[str, torch.optim.Optimizer]) -> dict:
    """Restore the optimizers and rng state of `checkpoint_dir`; returns its loop state."""
    load_training_state(checkpoint_dir, optimizers or None, None)
    return json.loads((checkpoint_dir / TRAINING_STATE_DIR / LOOP_STATE).read_text())
