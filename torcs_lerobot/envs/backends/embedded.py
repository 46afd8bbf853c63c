"""The embedded simulator as a backend: no install, deterministic, fast."""

from __future__ import annotations

import numpy as np

from torcs_lerobot.driving import DrivingView, no_events
from torcs_lerobot.envs.backends.lazy import LazyView
from torcs_lerobot.sim import CarControl, Scenario, Simulator, StepEvents
from torcs_lerobot.tracks import TrackGeometry, load_track


class EmbeddedBackend:
    """Drives `torcs_lerobot.sim.Simulator` in-process; one simulator is kept per track."""

    def __init__(self) -> None:
        self.simulator: Simulator | None = None

    @property
    def track(self) -> TrackGeometry:
        if self.simulator is None:
            raise RuntimeError("EmbeddedBackend has no track before the first reset(scenario)")
        return self.simulator.track

    def reset(self, scenario: Scenario, seed: int | None) -> DrivingView:
        track = load_track(scenario.track)
        if self.simulator is None or self.simulator.track is not track:
            self.simulator = Simulator(track)
        self.simulator.reset(scenario, seed=seed)
        return self._view(no_events())

    def step(self, control: CarControl) -> DrivingView:
        if self.simulator is None:
            raise RuntimeError("call reset(scenario) before step()")
        return self._view(self.simulator.step(control))

    def close(self) -> None:
        self.simulator = None

    def _view(self, events: StepEvents) -> DrivingView:
        """The sensors are cast only if read (`Simulator.sensors_later`): see `LazyView`."""
        sim = self.simulator
        later = sim.sensors_later()
        return LazyView(sim.track, lambda: later().astype(np.float32), sim.car_poses(), sim.car_dims, sim.time, events)
