"""The embedded simulator as a backend: no install, deterministic, fast."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from torcs_lerobot.driving import DrivingView, no_events
from torcs_lerobot.sim import CarControl, Scenario, Simulator, StepEvents
from torcs_lerobot.tracks import TrackGeometry, load_track


class SimulatorView(DrivingView):
    """A `DrivingView` whose sensors are computed on first read, from a snapshot of the race taken at
    its control step (`Simulator.sensors_later`). A 10 Hz env step holds its command for 5 control
    steps and reads only the last one's sensors: the other four never cast their rangefinders.

    `sensors` may be given as an array or as the function that computes it; reading it gives the
    (79,) float32 array either way, so the view behaves as a plain `DrivingView`."""

    def __init__(
        self,
        track: TrackGeometry,
        sensors: np.ndarray | Callable[[], np.ndarray],
        poses: np.ndarray,
        dims: np.ndarray,
        time: float,
        events: StepEvents,
        frame: np.ndarray | None = None,
    ) -> None:
        super().__init__(track, sensors, poses, dims, time, events, frame)

    @property
    def sensors(self) -> np.ndarray:
        if self._sensors is None:
            self._sensors = self._compute_sensors().astype(np.float32)
            self._compute_sensors = None
        return self._sensors

    @sensors.setter
    def sensors(self, value: np.ndarray | Callable[[], np.ndarray]) -> None:
        if callable(value):
            self._sensors, self._compute_sensors = None, value
        else:
            self._sensors, self._compute_sensors = np.asarray(value, dtype=np.float32), None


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
        sim = self.simulator
        return SimulatorView(sim.track, sim.sensors_later(), sim.car_poses(), sim.car_dims, sim.time, events)
