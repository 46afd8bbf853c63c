"""Drive one episode with an expert on any backend, at a frame rate below the 50 Hz control rate."""

from __future__ import annotations

from dataclasses import dataclass, field

from torcs_lerobot.driving import DrivingView, control_steps_per_frame, merge_events
from torcs_lerobot.envs.backends import Backend
from torcs_lerobot.sim import CarControl, Scenario


@dataclass
class Rollout:
    """One frame per entry; `views[0]` is the reset view, `controls[i]` led from views[i] to views[i + 1]."""

    views: list[DrivingView] = field(default_factory=list)
    controls: list[CarControl] = field(default_factory=list)
    labels: list[int] = field(default_factory=list)  # label of each view


def drive_episode(expert, backend: Backend, scenario: Scenario, frames: int, fps: float = 10.0,
                  seed: int | None = None) -> Rollout:
    """Reset `backend` to `scenario`, then let `expert` act once per frame for `frames` frames.

    Each command is held for the control steps of one frame (5 at 10 fps); the view recorded for a
    frame carries the events of all of them.
    """
    steps_per_frame = control_steps_per_frame(fps)
    view = backend.reset(scenario, seed)
    expert.reset(scenario, view)
    rollout = Rollout(views=[view], labels=[expert.label(view)])
    for _ in range(frames):
        control = expert.act(view)
        view = backend.step(control)
        events = view.events
        for _ in range(steps_per_frame - 1):
            view = backend.step(control)
            events = merge_events(events, view.events)
        view.events = events
        rollout.controls.append(control)
        rollout.views.append(view)
        rollout.labels.append(expert.label(view))
    return rollout
