"""`torcs-train`: online training of gail / infogail / causal_infogail (adversarial loop) and ddpg."""

# no `from __future__ import annotations`: parser.wrap reads the annotation as a class

from lerobot.configs import parser

from torcs_lerobot.commands import run_command
from torcs_lerobot.training.adversarial import train_adversarial
from torcs_lerobot.training.config import ADVERSARIAL_TYPES, TorcsTrainConfig
from torcs_lerobot.training.ddpg import train_ddpg


@parser.wrap()
def train(cfg: TorcsTrainConfig):
    cfg.validate()
    if cfg.policy.type in ADVERSARIAL_TYPES:
        return train_adversarial(cfg)
    return train_ddpg(cfg)


def main() -> None:
    run_command(train)


if __name__ == "__main__":
    main()
