"""Configuration of `ddpg`: actor and critic MLPs on the low-dimensional SCR state."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig

from lerobot_policy_torcs.common.config import SENSORS_KEY, TorcsPolicyConfig

# The 29 variables of the usual DDPG-on-TORCS set-up, by their names in torcs_lerobot.sim.SCR_VECTOR_NAMES,
# with the fixed scales that bring each to about [-1, 1] (angle rad, track m, speeds km/h, wheel spin rad/s).
STATE_SCALES: dict[str, float] = {
    "angle": 3.1416,
    **{f"track_{i}": 200.0 for i in range(19)},
    "trackPos": 1.0,
    "speedX": 300.0, "speedY": 300.0, "speedZ": 300.0,
    **{f"wheelSpinVel_{i}": 100.0 for i in range(4)},
    "rpm": 10000.0,
}  # fmt: skip


@PreTrainedConfig.register_subclass("ddpg")
@dataclass
class DDPGConfig(TorcsPolicyConfig):
    # The sensors are scaled by STATE_SCALES, not by dataset statistics: several SCR values are constant
    # in demonstrations (opponents, focus) and would blow up under a standard deviation of zero.
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {"STATE": NormalizationMode.IDENTITY, "ACTION": NormalizationMode.IDENTITY}
    )
    state_variables: tuple[str, ...] = tuple(STATE_SCALES)
    hidden_dims: tuple[int, ...] = (300, 600)
    actor_lr: float = 1e-4
    critic_lr: float = 1e-3
    gamma: float = 0.99
    tau: float = 1e-3  # soft target update rate

    def __post_init__(self) -> None:
        super().__post_init__()
        unknown = [name for name in self.state_variables if name not in STATE_SCALES]
        if unknown:
            raise ValueError(f"bad --policy.state_variables: {unknown} are not among {list(STATE_SCALES)}")

    def input_keys(self) -> tuple[str, ...]:
        return (SENSORS_KEY,)
