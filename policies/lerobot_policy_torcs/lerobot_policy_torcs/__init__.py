"""LeRobot plugins for TORCS: policy types torcs_bc, gail, infogail, causal_infogail, ddpg, and the
`torcs` env. LeRobot's `register_third_party_plugins()` imports this package (the distribution's name
starts with `lerobot_policy_`), which registers every config, the env and the processor step.
"""

from lerobot_policy_torcs.causal_infogail.configuration_causal_infogail import CausalInfoGAILConfig
from lerobot_policy_torcs.common.processor import KeepDeclaredInputsStep
from lerobot_policy_torcs.ddpg.configuration_ddpg import DDPGConfig
from lerobot_policy_torcs.env import TorcsEnvConfig
from lerobot_policy_torcs.gail.configuration_gail import GAILConfig
from lerobot_policy_torcs.infogail.configuration_infogail import InfoGAILConfig
from lerobot_policy_torcs.torcs_bc.configuration_torcs_bc import TorcsBCConfig

POLICY_TYPES = ("torcs_bc", "gail", "infogail", "causal_infogail", "ddpg")

__all__ = [
    "POLICY_TYPES", "CausalInfoGAILConfig", "DDPGConfig", "GAILConfig", "InfoGAILConfig", "KeepDeclaredInputsStep",
    "TorcsBCConfig", "TorcsEnvConfig",
]  # fmt: skip
