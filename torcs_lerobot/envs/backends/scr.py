"""Any SCR server (ours, patched TORCS, vtorcs) as a backend, through `ScrClient`."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from torcs_lerobot.driving import CAR1_TRB1_DIMS, SCR_FIELD_SLICES, DrivingView, merge_events, no_events
from torcs_lerobot.envs.backends.lazy import LazyView
from torcs_lerobot.scr import ScrClient
from torcs_lerobot.scr.codec import LazyFields
from torcs_lerobot.sim import CarControl, Scenario, StepEvents
from torcs_lerobot.sim.sensors import SNAKEOIL_ANGLES
from torcs_lerobot.tracks import TrackGeometry, load_track

# TORCS calls drivers nominally every 20 ms: without a `raceTime` field (our servers send one)
# a remote backend counts time in control steps.
CONTROL_DT = 0.02
# An opponent this close (m, centre to centre) when damage rises makes it a car-car collision.
CAR_CONTACT_RANGE = 6.0


_FIELD_SIZES = [(name, where.stop - where.start) for name, where in SCR_FIELD_SLICES.items()]  # vector order


def sensor_vector(fields: Mapping[str, list[float]]) -> np.ndarray:
    """Flatten parsed SCR fields into the SCR_VECTOR_NAMES order; missing values read 0.
    One list, one array: a slice assignment per field cost more than the parsing."""
    flat = fields.concatenated(_FIELD_SIZES) if isinstance(fields, LazyFields) else None
    if flat is not None:
        return np.array(flat, dtype=np.float32)
    flat = []
    for name, size in _FIELD_SIZES:
        values = fields.get(name, ())
        flat += values[:size]
        if len(values) < size:
            flat += [0.0] * (size - len(values))
    return np.array(flat, dtype=np.float32)


def _first(fields: Mapping[str, list[float]], name: str) -> float:
    """One field's first value as sent (0 when missing)."""
    values = fields.get(name)
    return values[0] if values else 0.0


def poses_from_fields(fields: Mapping[str, list[float]], track: TrackGeometry) -> np.ndarray:
    """Every car's pose from our `poses` field, else the ego pose rebuilt from its track position."""
    poses = fields.get("poses")
    if poses and len(poses) % 4 == 0:
        return np.asarray(poses, dtype=np.float64).reshape(-1, 4)
    s = fields.get("distFromStart", [0.0])[0]
    lateral = fields.get("trackPos", [0.0])[0] * track.width / 2.0
    x, y, heading = track.to_world(s, lateral)
    yaw = heading - fields.get("angle", [0.0])[0]
    return np.array([[x, y, fields.get("z", [0.0])[0], yaw]], dtype=np.float64)


class ScrBackend:
    """Drives a running SCR server; the server owns the scenario, the env only labels it."""

    def __init__(
        self,
        track: str | TrackGeometry,
        host: str = "127.0.0.1",
        port: int = 3001,
        timeout: float = 5.0,
        track_angles: tuple[float, ...] = tuple(SNAKEOIL_ANGLES),
    ) -> None:
        self.track = load_track(track) if isinstance(track, str) else track
        self.client = ScrClient(host=host, port=port, track_angles=track_angles, timeout=timeout)
        self._connected = False
        self._steps = 0
        self._race_start: float | None = None
        self._damage = np.float32(0.0)  # as the sensor vector holds it
        self._damage_read = 0.0  # as the last state sent it
        self._dims = np.zeros((0, 3))

    def reset(self, scenario: Scenario, seed: int | None) -> DrivingView:
        if self._connected:
            fields = self.client.restart()
        else:
            self.client.connect()
            fields = self.client.first_state()
            self._connected = True
        self._steps = 0
        self._race_start = fields["raceTime"][0] if "raceTime" in fields else None
        self._damage_read = _first(fields, "damage")
        self._damage = np.float32(self._damage_read)
        return self._view(fields, self._events(fields) or no_events())

    def step(self, control: CarControl) -> DrivingView:
        """One control step; `gear=None` is shifted by the client's automatic gearbox."""
        return self.hold(control, 1)

    def hold(self, control: CarControl, steps: int) -> DrivingView:
        """`steps` control steps of `control`. The states in between give only their events and are
        answered at once (`ScrClient.answer_next`: the server steps on while they are read); the last
        is the newest state, which the next step answers."""
        if not self._connected:
            raise RuntimeError("call reset() before step(): the SCR client has not identified yet")
        client, happened = self.client, []
        client.send(control)
        for held in range(steps - 1, -1, -1):
            fields = client.answer_next(control) if held else client.first_state()
            self._steps += 1
            if (events := self._events(fields)) is not None:
                happened.append(events)
        return self._view(fields, merge_events(*happened))  # none: nothing happened

    def close(self) -> None:
        self.client.close()
        self._connected = False

    def _events(self, fields: Mapping[str, list[float]]) -> StepEvents | None:
        """What happened in the step that led to this state (a few fields; the damage since the last),
        None when nothing did: most steps, told from two floats without numpy (the float32 values,
        as the sensor vector holds them, decide the rest)."""
        damage_read, track_pos = _first(fields, "damage"), _first(fields, "trackPos")
        if damage_read == self._damage_read and abs(track_pos) <= 1.0:
            return None
        self._damage_read = damage_read
        damage = np.float32(damage_read)
        damage_delta, self._damage = float(damage - self._damage), damage
        hit = damage_delta > 0.0
        near_car = hit and bool(sensor_vector(fields)[SCR_FIELD_SLICES["opponents"]].min() < CAR_CONTACT_RANGE)
        return StepEvents(
            car_collision=near_car,
            wall_collision=hit and not near_car,
            damage_delta=damage_delta,
            off_track=abs(float(np.float32(track_pos))) > 1.0,
        )

    def _view(self, fields: Mapping[str, list[float]], events: StepEvents) -> DrivingView:
        """The sensor vector, poses and dims only if read (`LazyView`, and the client converts only
        the fields read: `codec.read_state`)."""
        track = self.track
        view = LazyView(
            track,
            lambda: sensor_vector(fields),
            lambda: poses_from_fields(fields, track),
            None,
            self._elapsed(fields),
            events,
        )
        view.dims = lambda: self._dims_for(len(view.poses))
        return view

    def _dims_for(self, n_cars: int) -> np.ndarray:
        if len(self._dims) != n_cars:
            self._dims = np.tile(np.asarray(CAR1_TRB1_DIMS), (n_cars, 1))  # SCR reports no sizes
        return self._dims

    def _elapsed(self, fields: Mapping[str, list[float]]) -> float:
        """Seconds since reset: the server's race clock when it sends one. Real TORCS's control
        period alternates between 20 and 22 ms, so counting steps would run about 5 % slow."""
        if self._race_start is not None and "raceTime" in fields:
            return fields["raceTime"][0] - self._race_start
        return self._steps * CONTROL_DT
