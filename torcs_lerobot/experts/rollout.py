"""Drive one episode of the gym env with an expert, one expert action per env step.

The env is the one loop that holds an action for a frame's control steps and merges their events
(`control_steps_per_step = CONTROL_HZ / fps`); this helper only turns `info["state"]` into the
`DrivingView` an expert reads and its `CarControl` into the env's action, so it drives every
backend and works through any env that reports `info["state"]`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from torcs_lerobot.driving import DrivingView, control_steps_per_frame
from torcs_lerobot.envs.torcs_env import TorcsEnv
from torcs_lerobot.sim import CarControl, Scenario
from torcs_lerobot.tasks import task_spec
from torcs_lerobot.tracks import load_track


@dataclass
class Rollout:
    """One frame per entry; `views[0]` is the reset view, `controls[i]` led from views[i] to views[i + 1]."""

    views: list[DrivingView] = field(default_factory=list)
    controls: list[CarControl] = field(default_factory=list)
    labels: list[int] = field(default_factory=list)  # label of each view
    info: dict[str, Any] = field(default_factory=dict)  # the env's info after the last step


def frame_env(task: str, fps: int | None = None, backend: str = "embedded", **kwargs: Any) -> gym.Env:
    """The env stepping once per frame at `fps` (default: the task's, 10), without the camera unless
    asked (`observe_image=True`); kwargs go to `TorcsEnv`."""
    kwargs = {"observe_image": False, "render_mode": None} | kwargs
    steps = control_steps_per_frame(fps or task_spec(task).fps)
    return TorcsEnv(task=task, backend=backend, control_steps_per_step=steps, **kwargs)


def drive_episode(expert, env: gym.Env, scenario: Scenario, frames: int, seed: int | None = None) -> Rollout:
    """Reset `env` to `scenario`, then let `expert` act once per env step for `frames` steps or until
    the episode ends (the env's termination and time limit apply)."""
    _, info = env.reset(seed=seed, options={"scenario": scenario})
    track = load_track(info["state"]["track"])
    view = DrivingView.from_state(info["state"], track)
    expert.reset(scenario, view)
    rollout = Rollout(views=[view], labels=[expert.label(view)], info=info)
    for _ in range(frames):
        control = expert.act(view)
        action = np.array([control.steer, control.accel, control.brake], dtype=np.float32)
        _, _, terminated, truncated, info = env.step(action)
        view = DrivingView.from_state(info["state"], track)
        rollout.controls.append(control)
        rollout.views.append(view)
        rollout.labels.append(expert.label(view))
        rollout.info = info
        if terminated or truncated:
            break
    return rollout
