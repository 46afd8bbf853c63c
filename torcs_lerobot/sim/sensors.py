"""The SCR sensors of the ego car, in exact SCR units, as a thin view over one float array.

The only place in the simulator that uses SCR units (km/h, rpm as rad/s * 10, degrees for the
rangefinder angles). Field semantics are those of /work/shared/reference/scr-protocol.md:
- angle: track heading - car yaw, rad in (-pi, pi]; + = the track heads left of the car.
- curLapTime: s since the lap started; our clock starts at 0 at reset (TORCS: about -0.98 s).
- distFromStart in [0, L); distRaced: sum of wrap-corrected changes of distFromStart since reset.
- lastLapTime: 0 until a lap is completed.
- opponents[36]: m, centre to centre, sector = floor((180 + deg(yaw - bearing)) / 10), 200 = none.
- rpm: engine rad/s * 10. speedX/Y/Z: km/h in the car frame (Y + = left).
- track[19]: m to the track edge along each rangefinder ray (angle clockwise from the car's axis,
  -90 = left), capped at 200; all -1 when abs(trackPos) > 1.
- trackPos: 2 lateral / width, +1 = left edge. wheelSpinVel: rad/s, FR FL RR RL. z: m, CG above the road.
- focus[5]: rays at focus-2..focus+2 degrees, valid at most once per simulated second, else -1.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from torcs_lerobot.sim.dynamics import wrap_angle
from torcs_lerobot.tracks import kernels as track_kernels

SCR_FIELDS: tuple[tuple[str, int], ...] = (
    ("angle", 1),
    ("curLapTime", 1),
    ("damage", 1),
    ("distFromStart", 1),
    ("distRaced", 1),
    ("fuel", 1),
    ("gear", 1),
    ("lastLapTime", 1),
    ("opponents", 36),
    ("racePos", 1),
    ("rpm", 1),
    ("speedX", 1),
    ("speedY", 1),
    ("speedZ", 1),
    ("track", 19),
    ("trackPos", 1),
    ("wheelSpinVel", 4),
    ("z", 1),
    ("focus", 5),
)
SCR_VECTOR_NAMES: list[str] = [name if size == 1 else f"{name}_{i}" for name, size in SCR_FIELDS for i in range(size)]
SCR_VECTOR_SIZE = len(SCR_VECTOR_NAMES)  # 79

SNAKEOIL_ANGLES: tuple[float, ...] = (
    -45,
    -19,
    -12,
    -7,
    -4,
    -2.5,
    -1.7,
    -1,
    -0.5,
    0,
    0.5,
    1,
    1.7,
    2.5,
    4,
    7,
    12,
    19,
    45,
)
SENSOR_RANGE = 200.0  # m, track, opponents and focus range
FOCUS_PERIOD = 1.0  # s between two valid focus readings
MS_TO_KMH = 3.6


def _offsets() -> dict[str, int]:
    offsets, at = {}, 0
    for name, size in SCR_FIELDS:
        offsets[name] = at
        at += size
    return offsets


OFFSET = _offsets()
# Numba reads these as compile-time constants.
ANGLE, CUR_LAP_TIME, DAMAGE = OFFSET["angle"], OFFSET["curLapTime"], OFFSET["damage"]
DIST_FROM_START = OFFSET["distFromStart"]
DIST_RACED, FUEL, GEAR, LAST_LAP_TIME = OFFSET["distRaced"], OFFSET["fuel"], OFFSET["gear"], OFFSET["lastLapTime"]
OPPONENTS, RACE_POS, RPM, SPEED_X = OFFSET["opponents"], OFFSET["racePos"], OFFSET["rpm"], OFFSET["speedX"]
SPEED_Y, SPEED_Z, TRACK, TRACK_POS = OFFSET["speedY"], OFFSET["speedZ"], OFFSET["track"], OFFSET["trackPos"]
WHEEL_SPIN_VEL, Z, FOCUS = OFFSET["wheelSpinVel"], OFFSET["z"], OFFSET["focus"]


class _Field:
    """Descriptor reading one SCR field out of the sensors' array: a float, or an array for vectors."""

    def __init__(self, name: str, size: int):
        self.start, self.size = OFFSET[name], size

    def __get__(self, sensors: ScrSensors, owner=None):
        if sensors is None:
            return self
        if self.size == 1:
            return float(sensors.values[self.start])
        return sensors.values[self.start : self.start + self.size]


class ScrSensors:
    """Every SCR field of the ego car at one instant (a copy; later steps do not change it)."""

    angle = _Field("angle", 1)
    curLapTime = _Field("curLapTime", 1)
    damage = _Field("damage", 1)
    distFromStart = _Field("distFromStart", 1)
    distRaced = _Field("distRaced", 1)
    fuel = _Field("fuel", 1)
    gear = _Field("gear", 1)
    lastLapTime = _Field("lastLapTime", 1)
    opponents = _Field("opponents", 36)
    racePos = _Field("racePos", 1)
    rpm = _Field("rpm", 1)
    speedX = _Field("speedX", 1)
    speedY = _Field("speedY", 1)
    speedZ = _Field("speedZ", 1)
    track = _Field("track", 19)
    trackPos = _Field("trackPos", 1)
    wheelSpinVel = _Field("wheelSpinVel", 4)
    z = _Field("z", 1)
    focus = _Field("focus", 5)

    __slots__ = ("values",)

    def __init__(self, values: np.ndarray):
        if values.shape != (SCR_VECTOR_SIZE,):
            raise ValueError(
                f"ScrSensors needs a ({SCR_VECTOR_SIZE},) array in SCR_VECTOR_NAMES order, got {values.shape}"
            )
        self.values = values

    def as_message_fields(self) -> dict[str, list[float]]:
        """Field name -> values, in the SCR state message's order (for the SCR codec)."""
        return {name: self.values[OFFSET[name] : OFFSET[name] + size].tolist() for name, size in SCR_FIELDS}

    def as_vector(self) -> np.ndarray:
        """(79,) float32 in SCR_VECTOR_NAMES order."""
        return self.values.astype(np.float32)

    def __repr__(self) -> str:
        return f"ScrSensors({', '.join(f'{k}={v}' for k, v in self.as_message_fields().items())})"


@njit(cache=True)
def fill_ego_sensors(
    out,
    cars,
    params,
    index: int,
    time: float,
    ray_angles,
    focus_request: float,
    focus_valid: bool,
    track_width: float,
    track_arrays,
) -> None:
    """Write car `index`'s SCR sensors into `out` (79,). `ray_angles`: rangefinder angles, rad.
    `params` is the cars' parameter array, not a record: numba types a record argument on every
    call (tens of us), an array in well under one."""
    car = cars[index]
    cos_yaw, sin_yaw = math.cos(car.yaw), math.sin(car.yaw)
    out[ANGLE] = wrap_angle(car.track_heading - car.yaw)
    out[CUR_LAP_TIME] = time - car.lap_start
    out[DAMAGE] = car.damage
    out[DIST_FROM_START] = car.s
    out[DIST_RACED] = car.dist_raced
    out[FUEL] = car.fuel
    out[GEAR] = car.gear
    out[LAST_LAP_TIME] = car.last_lap_time

    out[OPPONENTS : OPPONENTS + 36] = SENSOR_RANGE
    ahead_of_me = 0
    for j in range(cars.shape[0]):
        if j == index:
            continue
        other = cars[j]
        if other.start_s + other.dist_raced > car.start_s + car.dist_raced:
            ahead_of_me += 1
        dx, dy = other.x - car.x, other.y - car.y
        distance = math.sqrt(dx * dx + dy * dy)
        if distance >= SENSOR_RANGE:
            continue
        relative = math.degrees(wrap_angle(car.yaw - math.atan2(dy, dx)))
        sector = int(math.floor((180.0 + relative) / 10.0)) % 36  # exactly behind (+180) is sector 0
        out[OPPONENTS + sector] = min(out[OPPONENTS + sector], distance)
    out[RACE_POS] = 1 + ahead_of_me

    out[RPM] = car.engine_rads * 10.0
    out[SPEED_X] = (car.vx * cos_yaw + car.vy * sin_yaw) * MS_TO_KMH
    out[SPEED_Y] = (-car.vx * sin_yaw + car.vy * cos_yaw) * MS_TO_KMH
    out[SPEED_Z] = car.speed_z * MS_TO_KMH
    track_pos = 2.0 * car.lateral / track_width
    out[TRACK_POS] = track_pos
    on_track = abs(track_pos) <= 1.0
    if on_track:
        rays = track_kernels.ray_distances(car.x, car.y, car.yaw - ray_angles, SENSOR_RANGE, car.hint, *track_arrays)
        out[TRACK : TRACK + 19] = rays
    else:
        out[TRACK : TRACK + 19] = -1.0
    for w in range(4):
        out[WHEEL_SPIN_VEL + w] = car.wheel_spin[w]
    out[Z] = car.z - track_kernels.z_at(car.s, *track_arrays)
    out[FOCUS : FOCUS + 5] = -1.0
    if focus_valid and on_track:
        directions = np.empty(5)
        for k in range(5):
            directions[k] = car.yaw - math.radians(focus_request + k - 2)
        out[FOCUS : FOCUS + 5] = track_kernels.ray_distances(
            car.x, car.y, directions, SENSOR_RANGE, car.hint, *track_arrays
        )
