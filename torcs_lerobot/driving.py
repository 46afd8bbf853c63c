"""What every part of the toolkit agrees a moment of driving is: one `DrivingView` per control step.

Backends produce views; the env, the experts, the recorder and evaluation only ever read them, so a
scripted expert written against the embedded simulator drives real TORCS unchanged. The view also
travels through vector envs as `info["state"]` (`DrivingView.as_state` / `DrivingView.from_state`),
a dict of plain numpy and python values, so nothing needs `env.unwrapped`.

This module also holds the control rate (`CONTROL_HZ`) and the one check that a frame rate fits it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from torcs_lerobot.sim.control import StepEvents
from torcs_lerobot.sim.params import CarParams
from torcs_lerobot.sim.sensors import SCR_VECTOR_NAMES
from torcs_lerobot.tracks import TrackGeometry, load_track

CONTROL_HZ = 50  # TORCS calls its drivers every 20 ms
# Frame rates that hold each command for a whole number of control steps.
VALID_FPS: tuple[int, ...] = tuple(fps for fps in range(1, CONTROL_HZ + 1) if CONTROL_HZ % fps == 0)


def control_steps_per_frame(fps: float) -> int:
    """Control steps one frame at `fps` holds its command for (5 at 10 fps); ValueError if it does not divide."""
    steps = round(CONTROL_HZ / fps) if fps > 0 else 0
    if steps < 1 or abs(steps * fps - CONTROL_HZ) > 1e-6:
        raise ValueError(f"fps={fps} must divide the {CONTROL_HZ} Hz control rate: choose one of {VALID_FPS}")
    return steps


def _field_slices(names: list[str]) -> dict[str, slice]:
    """Map each SCR field name ("track", "speedX") to its slice of the flat sensor vector."""
    slices: dict[str, slice] = {}
    for index, name in enumerate(names):
        base, _, suffix = name.rpartition("_")
        field = base if base and suffix.isdigit() else name
        start = slices[field].start if field in slices else index
        slices[field] = slice(start, index + 1)
    return slices


SCR_FIELD_SLICES: dict[str, slice] = _field_slices(list(SCR_VECTOR_NAMES))
SCR_VECTOR_SIZE: int = len(SCR_VECTOR_NAMES)
# car1-trb1's bounding box (length, width, height in m): what we draw for cars of unknown size.
CAR1_TRB1_DIMS: tuple[float, float, float] = (CarParams().length, CarParams().width, CarParams().height)
EVENT_NAMES = ("car_collision", "wall_collision", "damage_delta", "off_track")


@dataclass
class DrivingView:
    """The ego car's SCR sensors and every car's pose after a control step."""

    track: TrackGeometry
    sensors: np.ndarray  # (79,) float32 in SCR_VECTOR_NAMES order
    poses: np.ndarray  # (n_cars, 4): x, y, z, yaw; ego first
    dims: np.ndarray  # (n_cars, 3): length, width, height
    time: float  # seconds since reset
    events: StepEvents
    frame: np.ndarray | None = None  # RGB uint8 camera frame, when the backend renders one (real TORCS)

    def field(self, name: str) -> float:
        """One scalar SCR field, e.g. `view.field("speedX")` (km/h, as SCR reports it)."""
        return float(self.sensors[SCR_FIELD_SLICES[name].start])

    def fields(self, name: str) -> np.ndarray:
        """A vector SCR field, e.g. `view.fields("track")` -> (19,)."""
        return self.sensors[SCR_FIELD_SLICES[name]]

    def as_state(self, scenario: str = "") -> dict[str, Any]:
        """The view as plain numpy / python values (copies), for `info["state"]`; no track object."""
        events = self.events
        return {  # astype copies (and is the fast path when the dtype already matches)
            "poses": self.poses.astype(np.float64),
            "dims": self.dims.astype(np.float64),
            "sensors": self.sensors.astype(np.float32),
            "time": float(self.time),
            "events": {
                "car_collision": bool(events.car_collision),
                "wall_collision": bool(events.wall_collision),
                "damage_delta": float(events.damage_delta),
                "off_track": bool(events.off_track),
            },
            "track": self.track.name,
            "scenario": scenario,
        }

    @classmethod
    def from_state(cls, state: dict[str, Any], track: TrackGeometry | None = None) -> DrivingView:
        """Rebuild a view from `info["state"]` (the track is loaded by name unless given)."""
        missing = {"poses", "dims", "sensors", "time", "events"} - set(state)
        if missing:
            raise ValueError(f"state lacks {sorted(missing)}: pass info['state'] of a torcs_lerobot/Torcs-v0 step")
        if track is None:
            track = load_track(state["track"])
        return cls(
            track=track,
            sensors=np.asarray(state["sensors"], dtype=np.float32),
            poses=np.asarray(state["poses"], dtype=np.float64),
            dims=np.asarray(state["dims"], dtype=np.float64),
            time=float(state["time"]),
            events=StepEvents(**{name: state["events"][name] for name in EVENT_NAMES}),
        )


def state_of(batched: dict[str, Any], index: int) -> dict[str, Any]:
    """Sub-env `index`'s `info["state"]` from a vector env's info (gymnasium stacks every leaf across envs)."""
    return {
        key: state_of(value, index) if isinstance(value, dict) else value[index]
        for key, value in batched.items()
        if not key.startswith("_")
    }


def no_events() -> StepEvents:
    """The events of a step in which nothing happened (used right after a reset)."""
    return StepEvents(car_collision=False, wall_collision=False, damage_delta=0.0, off_track=False)


def merge_events(*events: StepEvents) -> StepEvents:
    """Events of consecutive control steps seen as one env step (merged once, not pairwise: a 10 Hz
    env step holds 5 control steps); none at all: nothing happened."""
    if not events:
        return no_events()
    if len(events) == 1:
        return events[0]
    return StepEvents(
        car_collision=any(e.car_collision for e in events),
        wall_collision=any(e.wall_collision for e in events),
        damage_delta=sum(e.damage_delta for e in events),
        off_track=any(e.off_track for e in events),
    )
