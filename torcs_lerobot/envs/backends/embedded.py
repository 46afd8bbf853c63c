"""The embedded simulator as a backend: no install, deterministic, fast."""

from __future__ import annotations

import numpy as np

from torcs_lerobot.driving import DrivingView, merge_events, no_events
from torcs_lerobot.envs.backends.lazy import LazyView
from torcs_lerobot.sim import CarControl, Scenario, Simulator, StepEvents
from torcs_lerobot.tracks import TrackGeometry, load_track


class EmbeddedBackend:
    """Drives `torcs_lerobot.sim.Simulator` in-process; one simulator is kept per track."""

    def __init__(self) -> None:
        self.simulator: Simulator | None = None
        self._last: LazyView | None = None  # the newest view, whose sensors are read live

    @property
    def track(self) -> TrackGeometry:
        if self.simulator is None:
            raise RuntimeError("EmbeddedBackend has no track before the first reset(scenario)")
        return self.simulator.track

    def reset(self, scenario: Scenario, seed: int | None) -> DrivingView:
        self._freeze_last_view()
        track = load_track(scenario.track)
        if self.simulator is None or self.simulator.track is not track:
            self.simulator = Simulator(track)
        self.simulator.reset(scenario, seed=seed)
        return self._view(no_events())

    def step(self, control: CarControl) -> DrivingView:
        return self.hold(control, 1)

    def hold(self, control: CarControl, steps: int) -> DrivingView:
        """`steps` control steps of `control` as one view with their events merged; the steps in
        between build no view (a 10 Hz env step reads only the last one)."""
        sim = self.simulator
        if sim is None:
            raise RuntimeError("call reset(scenario) before step()")
        self._freeze_last_view()
        return self._view(merge_events(*[sim.step(control) for _ in range(steps)]))

    def close(self) -> None:
        self._freeze_last_view()
        self.simulator = None

    def _view(self, events: StepEvents) -> DrivingView:
        """The newest view reads its sensors live from the simulator, computed only if read (`LazyView`)."""
        sim = self.simulator
        self._last = LazyView(
            sim.track, lambda: sim.sensor_values().astype(np.float32), sim.car_poses(), sim.car_dims, sim.time, events
        )
        return self._last

    def _freeze_last_view(self) -> None:
        """Before the simulator moves on: a view nobody has read yet gets a snapshot of its step
        (`Simulator.sensors_later`), so it still gives that step's sensors if read later; a view
        whose sensors were read copies nothing."""
        view, self._last = self._last, None
        if view is not None and view.pending("sensors"):
            later = self.simulator.sensors_later()
            view.sensors = lambda: later().astype(np.float32)
