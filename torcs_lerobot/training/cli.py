"""`torcs-train`: online training of gail / infogail / causal_infogail (adversarial loop) and ddpg.

torcs-train --preset=infogail_pass --dataset.root=DIR_LEFT,DIR_RIGHT --output_dir=OUT
"""

# no `from __future__ import annotations`: parser.wrap reads the annotation as a class

import sys

from lerobot.configs import parser

from torcs_lerobot.commands import run_command
from torcs_lerobot.training.adversarial import train_adversarial
from torcs_lerobot.training.config import ADVERSARIAL_TYPES, TorcsTrainConfig
from torcs_lerobot.training.ddpg import train_ddpg
from torcs_lerobot.training.presets import expand_preset


@parser.wrap()
def train(cfg: TorcsTrainConfig):
    cfg.validate()
    if cfg.policy.type in ADVERSARIAL_TYPES:
        return train_adversarial(cfg)
    return train_ddpg(cfg)


def train_with_presets():
    """`train`, with `--preset=NAME` read as the preset's config file (training/presets.py)."""
    sys.argv[1:] = expand_preset(sys.argv[1:])
    return train()


def main() -> None:
    run_command(train_with_presets)


if __name__ == "__main__":
    main()
