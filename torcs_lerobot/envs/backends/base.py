"""The contract every backend keeps: one `CarControl` in, the next `DrivingView` out."""

from __future__ import annotations

from typing import Protocol

from torcs_lerobot.driving import DrivingView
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
