"""`torcs-train`: online training of gail / infogail / causal_infogail (adversarial loop) and ddpg."""

# no `from __future__ import annotations`: parser.wrap reads the annotation as a class

import logging
import sys
from pathlib import Path

from lerobot.configs import parser
from lerobot.utils.import_utils import register_third_party_plugins

from torcs_lerobot.training.config import ADVERSARIAL_TYPES, TorcsTrainConfig


@parser.wrap()
def train(cfg: TorcsTrainConfig):
    cfg.validate()
    if cfg.policy.type in ADVERSARIAL_TYPES:
        from torcs_lerobot.training.adversarial import train_adversarial

        return train_adversarial(cfg)
    from torcs_lerobot.training.ddpg import train_ddpg

    return train_ddpg(cfg)


def main() -> None:
    # force: importing lerobot already gave the root logger a WARNING handler, which hid our INFO lines
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s", force=True)
    register_third_party_plugins()  # our policy types register themselves on import
    try:
        train()
    except ValueError as error:  # bad input: one line naming it and the fix, no traceback
        raise SystemExit(f"{Path(sys.argv[0]).name}: error: {error}") from None


if __name__ == "__main__":
    main()
