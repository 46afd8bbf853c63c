"""The `torcs` LeRobot env: `--env.type=torcs --env.task=pass_left` in lerobot-eval (and lerobot-train).

It builds torcs_lerobot's gymnasium env at the datasets' rate (10 fps = 5 control steps of 20 ms),
maps its `pixels` / `agent_pos` / `sensors` to the dataset keys, and LeRobot reads success from
`info["is_success"]` and video frames from `render()`. LeRobot asks every env for `task_description`
(an async worker that lacks it shuts down), so the env is built through `make_torcs_env`, which adds
the family's text (never the side; our preprocessors drop it anyway).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from torcs_lerobot.envs.torcs_env import ACTION_NAMES, AUX_NAMES, CONTROL_HZ, TorcsEnv
from torcs_lerobot.sim import SCR_VECTOR_NAMES
from torcs_lerobot.tasks import family_text

from lerobot_policy_torcs.common.config import ACTION_KEY, IMAGE_KEY, SENSORS_KEY, STATE_KEY

GYM_ID = "lerobot_policy_torcs/Torcs-v0"


class TaskDescription(gym.Wrapper):
    """`task_description`: what LeRobot may tell a policy about the task, the family's text."""

    def __init__(self, env: TorcsEnv) -> None:
        super().__init__(env)
        self.task_description = family_text(env.task)


def make_torcs_env(**kwargs) -> gym.Env:
    return TaskDescription(TorcsEnv(**kwargs))


if GYM_ID not in gym.registry:
    gym.register(id=GYM_ID, entry_point="lerobot_policy_torcs.env:make_torcs_env")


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
        if self.fps <= 0 or CONTROL_HZ % self.fps:
            raise ValueError(f"bad --env.fps={self.fps}: the {CONTROL_HZ} Hz control loop needs a divisor, e.g. 10")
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
        return "lerobot_policy_torcs"  # importing it registers GYM_ID

    @property
    def gym_id(self) -> str:
        return GYM_ID

    def create_envs(self, n_envs: int, use_async_envs: bool = False) -> dict[str, dict[int, gym.vector.VectorEnv]]:
        """LeRobot's vector envs, with an integer `render_fps` (PyAV's video writer rejects a float)."""
        envs = super().create_envs(n_envs, use_async_envs)
        for vector_envs in envs.values():
            for vec in vector_envs.values():
                vec.metadata = {**vec.metadata, "render_fps": self.fps}
        return envs

    @property
    def gym_kwargs(self) -> dict:
        return {
            "task": self.task,
            "backend": self.backend,
            "image_size": (self.image_height, self.image_width),
            "control_steps_per_step": CONTROL_HZ // self.fps,
            "render_mode": "rgb_array",
            "max_episode_steps": self.episode_length,
        }
