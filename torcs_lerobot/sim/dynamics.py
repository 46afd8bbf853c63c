"""Car dynamics after TORCS's simuv2: four wheels with Magic-Formula combined slip, engine, gearbox, clutch.

One `car_substep` advances one car by one physics step (2 ms) given the friction under each wheel.
The formulas follow simuv2 (car.cpp, wheel.cpp, engine.cpp, aero.cpp, brake.cpp); where this model
differs (no suspension, quasi-static load transfer, implicit wheel-spin update) docs/simulator.md says so.
All state lives in numpy structured arrays (`CAR_STATE`, `CAR_INPUT`) so whole control steps run in numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from torcs_lerobot.sim.params import GRAVITY

CAR_STATE = np.dtype(
    [
        ("x", "f8"),
        ("y", "f8"),
        ("z", "f8"),
        ("yaw", "f8"),  # world pose (z: CG above the world origin)
        ("vx", "f8"),
        ("vy", "f8"),
        ("yaw_rate", "f8"),  # world-frame velocity (m/s), rad/s
        ("speed_z", "f8"),  # m/s, vertical speed from the track's elevation
        ("ax", "f8"),
        ("ay", "f8"),  # car-frame acceleration of the last step (load shift)
        ("steer", "f8"),  # steer angle (inner front wheel), rad (+ = left)
        ("wheel_spin", "f8", (4,)),  # rad/s, FR FL RR RL
        ("engine_rads", "f8"),
        ("gear", "i8"),
        ("shift_timer", "f8"),
        ("fuel", "f8"),
        ("damage", "f8"),
        ("s", "f8"),
        ("lateral", "f8"),
        ("hint", "i8"),  # track position (from the track's locate)
        ("track_heading", "f8"),
        ("grade", "f8"),
        ("banking", "f8"),  # track heading, slope (dz/ds), banking (rad) at s
        ("start_s", "f8"),
        ("dist_raced", "f8"),  # progress = start_s + dist_raced (race order)
        ("lap_start", "f8"),
        ("lap_start_dist", "f8"),
        ("last_lap_time", "f8"),  # lap clock and distance
    ]
)

CAR_INPUT = np.dtype(
    [
        ("steer", "f8"),
        ("accel", "f8"),
        ("brake", "f8"),
        ("clutch", "f8"),
        ("gear", "i8"),
    ]
)

LOW_SPEED = 2.0  # m/s: slip denominators never drop below this (keeps 2 ms steps stable at rest)
MAX_SLIP = 1.5  # simuv2 wheel.cpp: the Magic Formula's input is capped at 1.5
SKID_FACTOR = 0.3  # simuv2 categories.cpp: force * (1 + 0.3 slip) at the "semi-pro" skill level robots get
SHIFT_THROTTLE = 0.1  # simuv2 transmission.cpp: throttle limit while the clutch is released after a shift
DAMAGE_DRAG = 10000.0  # simuv2 aero.cpp: drag grows by damage / 10000
UPSHIFT_FRACTION = 0.96  # automatic gearbox: shift up at this fraction of the rev limiter
DOWNSHIFT_FRACTION = 0.8  # ... and down when the lower gear would turn under this fraction of that


@njit(cache=True)
def _finite(value: float, fallback: float) -> float:
    return value if math.isfinite(value) else fallback


@njit(cache=True)
def engine_torque(p, rads: float, accel: float) -> float:
    """simuv2 engine.cpp: curve torque scaled by the pedal, with engine braking; zero at the limiter."""
    if rads >= p.revs_limiter:
        return 0.0
    t_max = np.interp(rads, p.rpm_points, p.torque_points)
    k = p.engine_brake_coeff * (rads - p.tickover) / (p.revs_max - p.tickover)
    return t_max * (accel * (1.0 + k) - k)


@njit(cache=True)
def _magic_formula(b: float, c: float, e: float, slip: float) -> float:
    bx = b * slip
    return math.sin(c * math.atan(bx * (1.0 - e) + e * math.atan(bx)))


@njit(cache=True)
def _tire_gain(p, w: int, sx: float, sy: float, f_max: float) -> float:
    """Combined-slip force per unit slip (simuv2: F(|s|) shared along the slip vector): F = -gain * s."""
    s = math.sqrt(sx * sx + sy * sy)
    if s < 1e-9:
        return f_max * p.mf_b[w] * p.mf_c[w]  # the curve's slope at zero slip
    capped = min(s, MAX_SLIP)
    return f_max * _magic_formula(p.mf_b[w], p.mf_c[w], p.mf_e, capped) * (1.0 + SKID_FACTOR * capped) / s


@njit(cache=True)
def _load_factor(p, fz: float, static_load: float) -> float:
    """simuv2 wheel.cpp load sensitivity: mu * (lfMin + (lfMax - lfMin) exp(lfK Fz / opLoad))."""
    spread = p.load_factor_max - p.load_factor_min
    return p.load_factor_min + spread * math.exp(p.load_factor_k * fz / (1.2 * static_load))


@njit(cache=True)
def car_substep(car, p, ctl, friction: np.ndarray, rolling: np.ndarray, dt: float) -> None:
    """Advance one car by `dt`. `friction`/`rolling` (4,): surface mu and rolling resistance per wheel."""
    mass = p.mass + car.fuel
    cos_yaw, sin_yaw = math.cos(car.yaw), math.sin(car.yaw)
    vx = car.vx * cos_yaw + car.vy * sin_yaw  # car frame
    vy = -car.vx * sin_yaw + car.vy * cos_yaw
    r = car.yaw_rate
    accel = min(max(_finite(ctl.accel, 0.0), 0.0), 1.0)
    brake = min(max(_finite(ctl.brake, 0.0), 0.0), 1.0)
    clutch = min(max(_finite(ctl.clutch, 0.0), 0.0), 1.0)

    # Steering: the wheels follow the command at most at the max steer speed.
    target = min(max(_finite(ctl.steer, 0.0), -1.0), 1.0) * p.steer_lock
    max_step = p.max_steer_speed * dt
    car.steer += min(max(target - car.steer, -max_step), max_step)

    # Clutch (simuv2 transmission.cpp): for the shift time after a gear change the clutch is open and the
    # throttle held at 0.1 unless the driver works the pedal himself; otherwise transfer = 1 - pedal.
    car.shift_timer = max(car.shift_timer - dt, 0.0)
    if car.shift_timer > 0.0 and clutch < 0.01:
        transfer = 0.0
        accel = min(accel, SHIFT_THROTTLE)
    else:
        transfer = 1.0 - clutch
    gear_index = car.gear + 1  # r, n, 1..6
    ratio = p.gear_ratio[gear_index] * p.final_drive
    coupled = car.gear != 0 and transfer > 0.01 and car.fuel > 0.0
    transfer4 = transfer**4  # simuv2 engine.cpp couples the revs with transfer^4

    if car.fuel > 0.0:
        torque = engine_torque(p, car.engine_rads, accel)
        car.fuel = max(car.fuel - abs(torque) * car.engine_rads * p.fuel_cons_factor * 1e-7 * dt, 0.0)
    else:
        torque = 0.0
    # simuv2: drive torque = engine torque * overall ratio * min(3 transfer, 1), no efficiency loss; the
    # wheels carry the gear's inertia (not the engine's: its speed is slaved to theirs), over the efficiency.
    drive = torque * ratio * min(3.0 * transfer, 1.0) if coupled else 0.0
    gear_inertia = p.gear_inertia[gear_index] * ratio * ratio
    efficiency = p.gear_efficiency[gear_index]

    # simuv2 steer.cpp: the inner front wheel turns by the steer angle, the outer one less (Ackermann).
    wheelbase = p.wheel_x[0] - p.wheel_x[2]
    tan_steer = abs(math.tan(car.steer))
    outer = math.atan2(wheelbase * tan_steer, wheelbase + tan_steer * p.mean_wheel_track)
    steer_fr = outer if car.steer > 0.0 else car.steer
    steer_fl = car.steer if car.steer > 0.0 else -outer

    # Gravity in the road plane (car frame, per unit mass): the grade along the track, the banking across it.
    rel = car.yaw - car.track_heading
    sin_rel, cos_rel = math.sin(rel), math.cos(rel)
    sin_bank = math.sin(car.banking)
    gx = -GRAVITY * (car.grade * cos_rel + sin_bank * sin_rel)
    gy = GRAVITY * (car.grade * sin_rel - sin_bank * cos_rel)

    # Wheel loads: weight normal to the banked road (more of it when the road holds the car in a turn),
    # downforce, quasi-static load transfer from the last step's tyre forces.
    lateral_accel = car.ax * sin_rel + car.ay * cos_rel  # towards the track's left
    weight_scale = max(math.cos(car.banking) - lateral_accel * math.tan(car.banking) / GRAVITY, 0.0)
    v_air = max(vx, 0.0)
    down_front = p.front_downforce * v_air * v_air
    down_rear = p.rear_downforce * v_air * v_air
    long_transfer = mass * (car.ax - gx) * p.pitch_arm / wheelbase

    fx_sum = 0.0
    fy_sum = 0.0
    mz_sum = 0.0
    roll_sum = 0.0
    for w in range(4):
        front = w < 2
        share = p.front_weight if front else 1.0 - p.front_weight
        static_load = 0.5 * mass * GRAVITY * share
        lat_transfer = mass * (car.ay - gy) * p.roll_center[w] / p.wheel_track[w] * share  # + ay loads the right wheels
        side = -1.0 if p.wheel_y[w] > 0.0 else 1.0
        fz = static_load * weight_scale + 0.5 * (down_front if front else down_rear)
        fz += (-0.5 if front else 0.5) * long_transfer + side * lat_transfer
        fz = max(fz, 0.0)
        f_max = fz * p.tire_mu[w] * _load_factor(p, fz, static_load) * friction[w] * p.camber_grip[w]

        xw, yw, radius = p.wheel_x[w], p.wheel_y[w], p.wheel_radius[w]
        vwx = vx - r * yw
        vwy = vy + r * xw
        delta = steer_fr if w == 0 else (steer_fl if w == 1 else 0.0)
        cd, sd = math.cos(delta), math.sin(delta)
        vt = vwx * cd + vwy * sd  # along the wheel
        vl = -vwx * sd + vwy * cd  # across it
        denom = max(math.sqrt(vwx * vwx + vwy * vwy), LOW_SPEED)
        sy = vl / denom  # simuv2: sin(slip angle)

        # Wheel spin, implicit in the tyre's longitudinal force so stiff low-speed slip cannot blow up.
        omega = car.wheel_spin[w]
        torque_in = 0.0
        if front:
            inertia = p.wheel_inertia[w] + 0.5 * p.front_axle_inertia
        else:
            inertia = (p.wheel_inertia[w] + 0.5 * p.rear_axle_inertia) / efficiency + 0.5 * gear_inertia
            torque_in = 0.5 * drive
        gain = _tire_gain(p, w, (vt - omega * radius) / denom, sy, f_max)
        implicit = 1.0 + dt * gain * radius * radius / (inertia * denom)
        free_spin = (omega + dt / inertia * (torque_in + gain * radius * vt / denom)) / implicit
        brake_torque = brake * p.brake_torque[w]
        direction = 1.0 if free_spin >= 0.0 else -1.0
        braked = (omega + dt / inertia * (torque_in - direction * brake_torque + gain * radius * vt / denom)) / implicit
        omega = braked if braked * direction > 0.0 else 0.0  # the brake stops the wheel, never reverses it
        car.wheel_spin[w] = omega

        sx = (vt - omega * radius) / denom
        gain = _tire_gain(p, w, sx, sy, f_max)
        ft = -gain * sx
        fn = -gain * sy
        fx = ft * cd - fn * sd
        fy = ft * sd + fn * cd
        fx_sum += fx
        fy_sum += fy
        mz_sum += -fx * yw + fy * xw
        roll_sum += fz * rolling[w]

    # Engine speed: free revving, or tied to the driven axle through the clutch (simuv2 engine.cpp).
    if car.fuel <= 0.0:
        car.engine_rads = 0.0
    else:
        free_rads = car.engine_rads + torque / p.engine_inertia * dt
        if coupled:
            axle = 0.5 * (car.wheel_spin[2] + car.wheel_spin[3])
            rads = axle * ratio * transfer4 + free_rads * (1.0 - transfer4)
            if rads > p.revs_max:  # over-revving: the engine holds the wheels back
                cap = p.revs_max / abs(ratio)
                for w in range(2, 4):
                    car.wheel_spin[w] = min(max(car.wheel_spin[w], -cap), cap)
        else:
            rads = free_rads
        car.engine_rads = min(max(rads, p.tickover), p.revs_max)

    # Body: aero drag (grows with damage), gravity in the road plane, rolling resistance; semi-implicit Euler.
    fx_sum -= math.copysign(p.drag * vx * vx * (1.0 + car.damage / DAMAGE_DRAG), vx)
    fx_sum += mass * gx
    fy_sum += mass * gy
    car.ax = fx_sum / mass
    car.ay = fy_sum / mass
    car.vx += (fx_sum * cos_yaw - fy_sum * sin_yaw) / mass * dt
    car.vy += (fx_sum * sin_yaw + fy_sum * cos_yaw) / mass * dt
    speed = math.sqrt(car.vx * car.vx + car.vy * car.vy)
    if speed > 1e-9:
        keep = max(speed - roll_sum / mass * dt, 0.0) / speed  # never reverses the motion
        car.vx *= keep
        car.vy *= keep
    car.yaw_rate += mz_sum / p.yaw_inertia * dt
    car.x += car.vx * dt
    car.y += car.vy * dt
    car.yaw = wrap_angle(car.yaw + car.yaw_rate * dt)


@njit(cache=True)
def wrap_angle(a: float) -> float:
    """Wrap to (-pi, pi]."""
    return a - 2.0 * math.pi * math.ceil((a - math.pi) / (2.0 * math.pi))


@njit(cache=True)
def shift_to(car, p, gear: int) -> None:
    """Engage `gear` (-1..6): the clutch then re-engages over the shift time (simuv2 transmission.cpp)."""
    gear = min(max(gear, -1), 6)
    if gear != car.gear:
        car.gear = gear
        car.shift_timer = p.shift_time


@njit(cache=True)
def auto_gear(p, gear: int, rads: float, speed: float) -> int:
    """Upshift near the rev limiter, downshift when the lower gear would turn slowly at this speed.

    Both tests use the same threshold on the engine speed that `speed` gives in the lower gear (the
    wheels' spin is left out), so a shift made while the rear wheels spin, or the free revving
    during a shift, cannot make the box hunt between two gears.
    """
    if gear < 1 or speed < 2.0:
        return 1
    up_rads = UPSHIFT_FRACTION * p.revs_limiter
    down_rads = DOWNSHIFT_FRACTION * up_rads
    if gear < 6 and rads > up_rads and _speed_rads(p, gear, speed) > down_rads:
        return gear + 1
    if gear > 1 and _speed_rads(p, gear - 1, speed) < down_rads:
        return gear - 1
    return gear


@njit(cache=True)
def _speed_rads(p, gear: int, speed: float) -> float:
    """Engine speed (rad/s) that `speed` (m/s) gives in `gear` with rolling rear wheels."""
    return speed / p.wheel_radius[2] * p.gear_ratio[gear + 1] * p.final_drive
