"""One control step of the whole race in numba: traffic drivers, physics substeps, track contact, collisions.

The pieces: `drive_opponent` (the scripted traffic driver, acting through the same car dynamics as
the ego car), `_wheel_surfaces` (friction under each wheel from the track's sides),
`_track_contact` (track position, laps, barriers) and `control_step`, which runs them all.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from torcs_lerobot.sim.collisions import collide_barriers, collide_cars
from torcs_lerobot.sim.dynamics import auto_gear, car_substep, shift_to, wrap_angle
from torcs_lerobot.tracks import kernels as track_kernels

AUTO_GEAR = 99  # CAR_INPUT.gear value asking for the automatic gearbox
ROAD_ROLLING_RESISTANCE = 0.001  # torcs-data surfaces.xml: asphalt "rolling resistance"
SIDE_ROLLING_RESISTANCE = 0.01  # torcs-data surfaces.xml: grass "rolling resistance"

# The traffic driver (see docs/simulator.md).
TRAFFIC_PLAN = np.dtype(
    [
        ("target_speed", "f8"),
        ("plan_lateral", "f8"),
        ("lane_lateral", "f8"),
        ("next_change", "i8"),
        ("n_changes", "i8"),
    ]
)
LANE_CHANGE_RATE = 1.5  # m/s: how fast the driven lane offset moves to a new plan's offset
STEER_GAIN = 1.5  # Stanley controller gain on the lateral error
YAW_DAMPING = 0.1  # s: steering against yaw-rate error
SPEED_GAIN = 0.5  # accelerator per m/s of speed error
CRUISE_PEDAL = 0.2  # accelerator that roughly holds a cruising speed (feed-forward)
BRAKE_GAIN = 0.1  # brake per m/s of excess speed
CORNER_ACCEL = 11.0  # m/s2: lateral acceleration the driver allows itself in corners
BRAKE_DECEL = 9.0  # m/s2: deceleration it plans with for corners ahead
PREVIEW = (10.0, 25.0, 50.0, 80.0, 120.0)  # m ahead where it looks at the curvature

# Events of the ego car, as control_step reports them.
EV_CAR, EV_WALL, EV_DAMAGE, EV_OFF_TRACK = 0, 1, 2, 3


@njit(cache=True)
def drive_opponent(car, p, plan, changes, time: float, ctl, control_dt: float, track_arrays) -> None:
    """Set `ctl` to follow the plan's lane offset at its target speed (Stanley steering, P speed control).

    `changes` (n_changes, 4): at_s, at_time, lateral, speed, NaN where not given.
    """
    progress = car.start_s + car.dist_raced
    while plan.next_change < plan.n_changes:
        at_s, at_time, lateral, speed = changes[plan.next_change]
        due_by_distance = not math.isnan(at_s) and progress >= at_s
        due_by_time = not math.isnan(at_time) and time >= at_time
        if not (due_by_distance or due_by_time):
            break
        plan.plan_lateral = lateral
        if not math.isnan(speed):
            plan.target_speed = speed
        plan.next_change += 1
    step = LANE_CHANGE_RATE * control_dt
    plan.lane_lateral += min(max(plan.plan_lateral - plan.lane_lateral, -step), step)

    cos_yaw, sin_yaw = math.cos(car.yaw), math.sin(car.yaw)
    speed = car.vx * cos_yaw + car.vy * sin_yaw
    centre_curvature = track_kernels.curvature_at(car.s, *track_arrays)
    curvature = centre_curvature / max(1.0 - centre_curvature * plan.lane_lateral, 0.1)  # of the driven lane
    angle = wrap_angle(car.track_heading - car.yaw)
    wheelbase = p.wheel_x[0] - p.wheel_x[2]
    delta = (
        angle
        + math.atan2(STEER_GAIN * (plan.lane_lateral - car.lateral), abs(speed) + 1.0)
        + math.atan(wheelbase * curvature)
        - YAW_DAMPING * (car.yaw_rate - speed * curvature)
    )
    ctl.steer = min(max(delta / p.steer_lock, -1.0), 1.0)

    target = plan.target_speed
    for ahead in PREVIEW:
        k = abs(track_kernels.curvature_at(car.s + ahead, *track_arrays))
        if k > 1e-5:
            target = min(target, math.sqrt(CORNER_ACCEL / k + 2.0 * BRAKE_DECEL * ahead))
    k = abs(centre_curvature)
    if k > 1e-5:
        target = min(target, math.sqrt(CORNER_ACCEL / k))
    error = target - speed
    ctl.accel = min(max(SPEED_GAIN * error + CRUISE_PEDAL, 0.0), 1.0) if error > -0.5 else 0.0
    ctl.brake = min(max(-BRAKE_GAIN * error, 0.0), 1.0)
    ctl.clutch = 0.0
    ctl.gear = AUTO_GEAR


@njit(cache=True)
def _wheel_surfaces(
    car, p, sides, surface_friction: float, half_width: float, track_arrays, friction: np.ndarray, rolling: np.ndarray
) -> None:
    """Friction and rolling resistance under each wheel: the main surface, or the side it is on."""
    rel = car.yaw - car.track_heading
    sin_rel, cos_rel = math.sin(rel), math.cos(rel)
    for w in range(4):
        lateral = car.lateral + p.wheel_x[w] * sin_rel + p.wheel_y[w] * cos_rel
        if abs(lateral) <= half_width:
            friction[w] = surface_friction
            rolling[w] = ROAD_ROLLING_RESISTANCE
        else:
            friction[w] = sides[car.hint, 2] if lateral > 0.0 else sides[car.hint, 3]
            rolling[w] = SIDE_ROLLING_RESISTANCE


@njit(cache=True)
def static_z(p) -> float:
    """CG height above the road without suspension travel: GC height + mean ride height."""
    return p.gc_height + 0.25 * (p.ride_height[0] + p.ride_height[1] + p.ride_height[2] + p.ride_height[3])


@njit(cache=True)
def _track_contact(
    car, p, sides, half_width: float, length: float, time: float, dt: float, damage_factor: float, track_arrays
) -> float:
    """Locate the car, count laps and distance, hold it inside the barriers. Returns the impact speed."""
    s, lateral, hint = track_kernels.locate(car.x, car.y, car.hint, *track_arrays)
    ds = s - car.s
    if ds < -0.5 * length:  # crossed the start line forwards
        ds += length
        if car.dist_raced + ds - car.lap_start_dist > 0.5 * length:
            car.last_lap_time = time - car.lap_start
        car.lap_start = time
        car.lap_start_dist = car.dist_raced + ds
    elif ds > 0.5 * length:  # backwards
        ds -= length
    car.dist_raced += ds
    car.s, car.lateral, car.hint = s, lateral, hint
    car.track_heading = track_kernels.heading_at(s, *track_arrays)
    z_samples = track_arrays[3]
    next_sample = hint + 1 if hint + 1 < z_samples.shape[0] else 0
    car.grade = (z_samples[next_sample] - z_samples[hint]) / (track_arrays[0][1] - track_arrays[0][0])
    car.banking = sides[hint, 4]
    z = track_kernels.z_at(s, *track_arrays) + static_z(p)
    car.speed_z = (z - car.z) / dt
    car.z = z
    impact = collide_barriers(
        car, p, lateral, car.track_heading, half_width + sides[hint, 0], half_width + sides[hint, 1], damage_factor
    )
    if impact > 0.0:
        car.s, car.lateral, car.hint = track_kernels.locate(car.x, car.y, car.hint, *track_arrays)
    return impact


@njit(cache=True)
def control_step(
    cars,
    params,
    inputs,
    plans,
    changes,
    sides,
    surface_friction: float,
    track_width: float,
    length: float,
    time: float,
    n_substeps: int,
    dt: float,
    damage_factor: float,
    track_arrays,
    events,
) -> None:
    """Advance every car by one control step (`n_substeps` physics steps of `dt`); fill the ego's `events`.

    `sides` (n_samples, 5): left and right side widths, their frictions, the road's banking (rad).
    """
    n = cars.shape[0]
    half_width = 0.5 * track_width
    damage_before = cars[0].damage
    events[:] = 0.0
    for i in range(1, n):
        drive_opponent(cars[i], params[i], plans[i], changes[i], time, inputs[i], n_substeps * dt, track_arrays)
    for i in range(n):
        car = cars[i]
        gear = inputs[i].gear
        if gear == AUTO_GEAR:
            gear = auto_gear(
                params[i], car.gear, car.engine_rads, car.vx * math.cos(car.yaw) + car.vy * math.sin(car.yaw)
            )
        shift_to(car, params[i], gear)

    friction = np.empty(4)
    rolling = np.empty(4)
    for k in range(n_substeps):
        now = time + (k + 1) * dt
        for i in range(n):
            car = cars[i]
            _wheel_surfaces(car, params[i], sides, surface_friction, half_width, track_arrays, friction, rolling)
            car_substep(car, params[i], inputs[i], friction, rolling, dt)
            touched = _track_contact(car, params[i], sides, half_width, length, now, dt, damage_factor, track_arrays)
            if touched > 0.0 and i == 0:
                events[EV_WALL] = 1.0
        for a in range(n):
            for b in range(a + 1, n):
                if collide_cars(cars[a], params[a], cars[b], params[b], damage_factor) and a == 0:
                    events[EV_CAR] = 1.0
    events[EV_DAMAGE] = cars[0].damage - damage_before
    events[EV_OFF_TRACK] = 1.0 if abs(cars[0].lateral) > half_width else 0.0
