"""The contract every backend keeps: one `CarControl` in, the next `DrivingView` out."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from torcs_lerobot.driving import DrivingView, merge_events
from torcs_lerobot.sim import CarControl, Scenario
from torcs_lerobot.tracks import TrackGeometry


class Backend(Protocol):
    """A source of driving: the embedded simulator, any SCR server, or real TORCS."""

    track: TrackGeometry

    def reset(self, scenario: Scenario, seed: int | None) -> DrivingView: ...

    def step(self, control: CarControl) -> DrivingView: ...

    def hold(self, control: CarControl, steps: int) -> DrivingView:
        """`steps` control steps of `control`: the last one's view, with the events of all merged."""
        ...

    def close(self) -> None: ...


def hold_by_stepping(step: Callable[[CarControl], DrivingView], control: CarControl, steps: int) -> DrivingView:
    """`Backend.hold` for backends whose every control step is a round trip anyway (SCR servers)."""
    view = step(control)
    events = view.events
    for _ in range(steps - 1):
        view = step(control)
        events = merge_events(events, view.events)
    view.events = events
    return view
