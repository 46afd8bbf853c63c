"""Expert drivers for the tasks.

- `make_expert("scripted", task)`: privileged scripted driver (smooth lane changes, pure pursuit,
  gentle speed control), used to record the demonstration datasets;
- `make_expert("keyboard" | "gamepad", task)`: a human driving in a pygame window;
- `drive_episode(expert, env, scenario, frames)`: one episode of the env (`frame_env(task)` steps at
  the task's frame rate), the expert reading views rebuilt from `info["state"]`.
Every expert follows the `Expert` protocol and sees only `DrivingView`s.
"""

from __future__ import annotations

from typing import Any, Protocol

from torcs_lerobot.driving import DrivingView
from torcs_lerobot.experts.rollout import Rollout, drive_episode, frame_env
from torcs_lerobot.sim import CarControl, Scenario

EXPERT_KINDS = ("scripted", "keyboard", "gamepad")


class Expert(Protocol):
    def reset(self, scenario: Scenario, view: DrivingView) -> None: ...

    def act(self, view: DrivingView) -> CarControl: ...

    def label(self, view: DrivingView) -> int:
        """Latent label of the current frame (evaluation only; see torcs_lerobot.tasks)."""
        ...


def make_expert(kind: str, task: str, **kwargs: Any) -> Expert:
    """An expert of `kind` (see EXPERT_KINDS) for `task`; kwargs go to its constructor."""
    if kind == "scripted":
        from torcs_lerobot.experts.scripted import ScriptedExpert

        return ScriptedExpert(task, **kwargs)
    if kind in ("keyboard", "gamepad"):
        from torcs_lerobot.experts.human import GamepadInput, HumanDriver, KeyboardInput

        if kind == "keyboard":
            source = KeyboardInput()
        else:
            axes = ("joystick", "steer_axis", "throttle_axis", "brake_axis")
            source = GamepadInput(**{name: kwargs.pop(name) for name in axes if name in kwargs})
        return HumanDriver(task, source, **kwargs)
    raise ValueError(f"unknown expert kind {kind!r}: choose one of {', '.join(EXPERT_KINDS)}")


__all__ = ["EXPERT_KINDS", "Expert", "Rollout", "drive_episode", "frame_env", "make_expert"]
