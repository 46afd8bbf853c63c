"""The `torcs` LeRobot env: `--env.type=torcs --env.task=pass_left` in lerobot-eval (and lerobot-train).

It builds torcs_lerobot's gymnasium env at the datasets' rate (10 fps = 5 control steps of 20 ms),
maps its `pixels` / `agent_pos` / `sensors` to the dataset keys, and LeRobot reads success from
`info["is_success"]` (judged when `episode_length` steps end an episode) and video frames from
`render()`. The env id is torcs_lerobot's own `torcs_lerobot/Torcs-v0`; it carries the
`task_description` LeRobot asks every env for (the family's text, never the side).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from torcs_lerobot.driving import control_steps_per_frame
from torcs_lerobot.envs.torcs_env import ACTION_NAMES, AUX_NAMES
from torcs_lerobot.sim import SCR_VECTOR_NAMES

from lerobot_policy_torcs.common.config import ACTION_KEY, IMAGE_KEY, SENSORS_KEY, STATE_KEY

GYM_ID = "torcs_lerobot/Torcs-v0"


@EnvConfig.register_subclass("torcs")
@dataclass
class TorcsEnvConfig(EnvConfig):
    task: str | None = "pass_left"
    fps: int = 10
    backend: str = "embedded"
    # Must match the images the policy was trained on (torcs-record --image-size, 110x200 by default).
    image_height: int = 110
    image_width: int = 200
    # Steps before truncation (the task's own time limit may end an episode sooner).
    episode_length: int = 300
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(
        default_factory=lambda: {
            ACTION_KEY: ACTION_KEY,
            "pixels": IMAGE_KEY,
            "agent_pos": STATE_KEY,
            "sensors": SENSORS_KEY,
        }
    )

    def __post_init__(self) -> None:
        try:
            control_steps_per_frame(self.fps)
        except ValueError as error:
            raise ValueError(f"bad --env.fps={self.fps}: {error}") from None
        if self.episode_length < 1:
            raise ValueError(f"bad --env.episode_length={self.episode_length}: give at least 1 step")
        self.features = {
            ACTION_KEY: PolicyFeature(type=FeatureType.ACTION, shape=(len(ACTION_NAMES),)),
            "pixels": PolicyFeature(type=FeatureType.VISUAL, shape=(self.image_height, self.image_width, 3)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(len(AUX_NAMES),)),
            "sensors": PolicyFeature(type=FeatureType.STATE, shape=(len(SCR_VECTOR_NAMES),)),
        }

    @property
    def package_name(self) -> str:
        return "torcs_lerobot"  # importing it registers GYM_ID

    @property
    def gym_id(self) -> str:
        return GYM_ID

    @property
    def gym_kwargs(self) -> dict:
        return {
            "task": self.task,
            "backend": self.backend,
            "image_size": (self.image_height, self.image_width),
            "control_steps_per_step": control_steps_per_frame(self.fps),
            "render_mode": "rgb_array",
            "episode_steps": self.episode_length,  # judged at its end: is_success
        }
