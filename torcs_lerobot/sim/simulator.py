"""The embedded TORCS-like simulator: car1-trb1 cars on a TORCS track, scripted traffic, SCR sensors.

`Simulator` holds every car's state in preallocated structured arrays and runs each control step
(10 physics steps of 2 ms for all cars, collisions) in one numba call. The ego's SCR sensors (19
rangefinders, the costliest part) are computed when first read after a step: a 10 Hz env holds its
command for 5 control steps and only looks at the last one's sensors.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from torcs_lerobot.sim.control import CarControl, StepEvents
from torcs_lerobot.sim.dynamics import CAR_INPUT, CAR_STATE, UPSHIFT_FRACTION
from torcs_lerobot.sim.params import CarParams
from torcs_lerobot.sim.scenario import CarSpawn, Scenario
from torcs_lerobot.sim.sensors import FOCUS_PERIOD, SCR_VECTOR_SIZE, SNAKEOIL_ANGLES, ScrSensors, fill_ego_sensors
from torcs_lerobot.sim.world import (
    AUTO_GEAR,
    EV_CAR,
    EV_DAMAGE,
    EV_OFF_TRACK,
    EV_WALL,
    TRAFFIC_PLAN,
    control_step,
    static_z,
)
from torcs_lerobot.tracks import TrackGeometry, load_track

MAX_SPAWN_SPEED = 100.0  # m/s; car1-trb1 tops out near 81 m/s
POSE_FIELDS = ("x", "y", "z", "yaw")
_POSE_WORDS = np.array([CAR_STATE.fields[name][1] // 8 for name in POSE_FIELDS])  # their 8-byte word in a record


class Simulator:
    """Fixed-step simulation of one ego car (index 0) and its traffic on one track.

    Physics every `physics_dt` (TORCS: 2 ms), drivers every `control_dt` (SCR: 20 ms). The model has
    no random element, so runs are bit-for-bit repeatable; `seed` is accepted for the env's API.
    """

    def __init__(
        self,
        track: TrackGeometry,
        *,
        physics_dt: float = 0.002,
        control_dt: float = 0.02,
        track_sensor_angles: Sequence[float] = SNAKEOIL_ANGLES,
        car_params: CarParams | None = None,
    ):
        substeps = control_dt / physics_dt
        if physics_dt <= 0 or abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
            raise ValueError(f"control_dt ({control_dt}) must be a positive multiple of physics_dt ({physics_dt})")
        self.physics_dt = physics_dt
        self.control_dt = control_dt
        self.n_substeps = int(round(substeps))
        self.car_params = car_params or CarParams()
        self._car_record = self.car_params.to_record()
        self._set_track(track, key=track.name)
        self._sensor_values = np.zeros(SCR_VECTOR_SIZE)
        self._sensors_fresh = False  # _sensor_values describe the current state
        self._focus_request, self._focus_valid = 0.0, False  # the current step's focus reading, if any
        self._events = np.zeros(4)
        self.n_cars = 0
        self.time = 0.0
        self.scenario: Scenario | None = None
        self.car_dims = np.zeros((0, 3))
        self._ray_angles = np.zeros(19)
        self.set_track_sensor_angles(track_sensor_angles)

    # --- set-up -------------------------------------------------------------------------------
    def _set_track(self, track: TrackGeometry, key: str) -> None:
        self.track = track
        self._track_key = key
        self._track_arrays = track.arrays()
        self._sides = np.ascontiguousarray(
            np.stack(
                [
                    track.left_side_width,
                    track.right_side_width,
                    track.left_side_friction,
                    track.right_side_friction,
                    track.banking,
                ],
                axis=1,
            ),
            dtype=np.float64,
        )

    def set_track_sensor_angles(self, degrees: Sequence[float]) -> None:
        """The 19 rangefinder angles of SCR(init ...), degrees clockwise from the car's axis (-90 = left)."""
        angles = np.asarray(degrees, dtype=np.float64)
        if angles.shape != (19,) or not np.all(np.isfinite(angles)):
            raise ValueError(f"track sensor angles must be 19 finite numbers in degrees, got {list(degrees)!r}")
        self._ray_angles[:] = np.radians(angles)
        self._focus_valid = False  # new rays: no focus reading until the next request
        self._sensors_fresh = False

    def reset(self, scenario: Scenario, seed: int | None = None) -> None:
        """Put the cars where `scenario` says (loading its track if it is another one); clock at 0."""
        del seed  # deterministic model: nothing to seed
        if scenario.track != self._track_key:
            self._set_track(load_track(scenario.track), key=scenario.track)
        self.scenario = scenario
        self.n_cars = 1 + len(scenario.opponents)
        self.time = 0.0
        self._last_focus_time = -math.inf
        # Plain structured arrays for the kernels (fast to pass); `state` is a recarray view for reading.
        self._state = np.zeros(self.n_cars, CAR_STATE)
        self._state_bytes = self._state.view(np.uint8)  # for snapshots: a byte copy is 5x faster than a record copy
        # Every car's record as a row of 8-byte words (all fields are 8 bytes): poses are one fancy index.
        self._state_words = self._state_bytes.view(np.float64).reshape(self.n_cars, CAR_STATE.itemsize // 8)
        self.state = self._state.view(np.recarray)
        self._params = np.repeat(self._car_record, self.n_cars)
        self._inputs = np.zeros(self.n_cars, CAR_INPUT)
        self._plans = np.zeros(self.n_cars, TRAFFIC_PLAN)
        n_changes = max([len(plan.changes) for plan in scenario.opponents] + [1])
        self._changes = np.full((self.n_cars, n_changes, 4), np.nan)
        if not 0.0 <= scenario.fuel <= self.car_params.fuel_tank:
            raise ValueError(f"Scenario.fuel must be in [0, {self.car_params.fuel_tank}] l, got {scenario.fuel}")
        spawns = [scenario.ego] + [plan.spawn for plan in scenario.opponents]
        for i, spawn in enumerate(spawns):
            self._spawn(i, spawn, scenario.fuel)
        for i, plan in enumerate(scenario.opponents, start=1):
            self._plans[i] = (plan.target_speed, plan.lateral, plan.spawn.lateral, 0, len(plan.changes))
            for k, change in enumerate(plan.changes):
                if change.at_s is None and change.at_time is None:
                    raise ValueError(f"opponent {i}'s LaneChange {k} needs at_s or at_time")
                self._changes[i, k] = [
                    np.nan if v is None else v for v in (change.at_s, change.at_time, change.lateral, change.speed)
                ]
        self.car_dims = np.tile(
            [self.car_params.length, self.car_params.width, self.car_params.height], (self.n_cars, 1)
        )
        self._request_focus(None)

    def _spawn(self, i: int, spawn: CarSpawn, fuel: float) -> None:
        who = "ego" if i == 0 else f"opponent {i}"
        if not (math.isfinite(spawn.s) and abs(spawn.speed) <= MAX_SPAWN_SPEED):
            raise ValueError(f"{who} CarSpawn needs a finite s and abs(speed) <= {MAX_SPAWN_SPEED} m/s, got {spawn}")
        x, y, heading = self.track.to_world(spawn.s, spawn.lateral)
        s, lateral, hint = self.track.locate(x, y)
        if not (
            -self.track.width / 2 - self.track.right_side_width[hint]
            < spawn.lateral
            < self.track.width / 2 + self.track.left_side_width[hint]
        ):
            raise ValueError(f"{who} CarSpawn lateral {spawn.lateral} m is beyond the barriers at s={spawn.s}")
        car, p = self.state[i], self._params.view(np.recarray)[i]
        car.x, car.y, car.yaw, car.track_heading = x, y, heading, heading
        car.vx, car.vy = spawn.speed * math.cos(heading), spawn.speed * math.sin(heading)
        car.z = self.track.z_at(s) + static_z(p)
        car.wheel_spin[:] = spawn.speed / p.wheel_radius
        # Standing start: neutral, as on TORCS's grid (engaging first then costs a shift time, as there).
        # Rolling start: the lowest gear that keeps the engine under the upshift point.
        car.gear = 0 if spawn.speed == 0.0 else 1
        while 0 < car.gear < 6 and _engine_rads(p, car.gear, spawn.speed) > UPSHIFT_FRACTION * p.revs_limiter:
            car.gear += 1
        car.engine_rads = min(max(_engine_rads(p, car.gear, spawn.speed), p.tickover), p.revs_max)
        car.fuel = fuel
        car.s, car.lateral, car.hint = s, lateral, hint
        car.banking = self._sides[hint, 4]
        car.start_s = spawn.s
        self._inputs["gear"][i] = AUTO_GEAR

    # --- stepping -----------------------------------------------------------------------------
    def step(self, control: CarControl) -> StepEvents:
        """One control step: the ego's command for `control_dt`, traffic, physics, sensors."""
        if self.scenario is None:
            raise RuntimeError("call Simulator.reset(scenario) before step()")
        self._inputs[0] = (
            control.steer,
            control.accel,
            control.brake,
            control.clutch,
            AUTO_GEAR if control.gear is None else min(max(int(control.gear), -1), 6),
        )
        control_step(
            self._state,
            self._params,
            self._inputs,
            self._plans,
            self._changes,
            self._sides,
            self.track.surface_friction,
            self.track.width,
            self.track.length,
            self.time,
            self.n_substeps,
            self.physics_dt,
            self.scenario.damage_factor,
            self._track_arrays,
            self._events,
        )
        self.time += self.control_dt
        self._request_focus(control.focus)
        events = self._events
        return StepEvents(
            car_collision=bool(events[EV_CAR]),
            wall_collision=bool(events[EV_WALL]),
            damage_delta=float(events[EV_DAMAGE]),
            off_track=bool(events[EV_OFF_TRACK]),
        )

    def _request_focus(self, focus: int | None) -> None:
        """Decide now whether this step's focus request gets a reading (at most one per FOCUS_PERIOD,
        whether or not the sensors are read), and mark the sensors stale."""
        self._focus_valid = focus is not None and self.time - self._last_focus_time >= FOCUS_PERIOD - 1e-9
        if self._focus_valid:
            self._last_focus_time = self.time
        self._focus_request = float(focus or 0)
        self._sensors_fresh = False

    # --- reading ------------------------------------------------------------------------------
    def sensor_values(self) -> np.ndarray:
        """(79,) float64, every SCR field of the ego car now (the simulator's own buffer: do not keep it
        across steps, copy it). Computed on the first read after a step."""
        if not self._sensors_fresh and self.n_cars:
            fill_ego_sensors(
                self._sensor_values,
                self._state,
                self._params,
                0,
                self.time,
                self._ray_angles,
                self._focus_request,
                self._focus_valid,
                self.track.width,
                self._track_arrays,
            )
            self._sensors_fresh = True
        return self._sensor_values

    def sensors_later(self) -> Callable[[], np.ndarray]:
        """A function giving this instant's (79,) sensor values when called, even after further steps:
        it keeps a copy of the cars' state (about 1 us) and casts the rangefinders (the sensors' cost)
        only if called. Backends hand it out for the control steps nobody may look at."""
        if self._sensors_fresh or not self.n_cars:
            values = self._sensor_values.copy()
            return lambda: values
        cars = self._state_bytes.copy().view(CAR_STATE)
        params, time, angles = self._params, self.time, self._ray_angles.copy()
        focus_request, focus_valid = self._focus_request, self._focus_valid
        width, arrays = self.track.width, self._track_arrays

        def compute() -> np.ndarray:
            out = np.empty(SCR_VECTOR_SIZE)
            fill_ego_sensors(out, cars, params, 0, time, angles, focus_request, focus_valid, width, arrays)
            return out

        return compute

    def sensors(self) -> ScrSensors:
        """Every SCR field of the ego car, in SCR units (a copy)."""
        return ScrSensors(self.sensor_values().copy())

    def car_poses(self) -> np.ndarray:
        """(n_cars, 4): x, y, z, yaw of every car, world frame, ego first."""
        return self._state_words.take(_POSE_WORDS, axis=1)  # a C-ordered copy: ~20x cheaper than field by field

    def track_positions(self) -> np.ndarray:
        """(n_cars, 3): distance from start, lateral (+ left), speed along the car's axis (m/s)."""
        s = self.state
        return np.stack([s.s, s.lateral, s.vx * np.cos(s.yaw) + s.vy * np.sin(s.yaw)], axis=1)


def _engine_rads(p, gear: int, speed: float) -> float:
    """Engine speed (rad/s) that `speed` (m/s) gives in `gear` with the clutch engaged."""
    return speed / p.wheel_radius[2] * p.gear_ratio[gear + 1] * p.final_drive
