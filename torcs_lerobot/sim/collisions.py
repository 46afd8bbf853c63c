"""Collisions: car against the barriers at the outer edge of the track sides, and car against car.

Damage follows simuv2's collide.cpp. A corner beyond a barrier is pushed back onto it and its speed
into the barrier is stopped by an inelastic impulse at the corner (simuv2 pins the car to the barrier
by taking the rebound factor, 0.5, of that speed off each step). simuv2 charges the barrier's
"dammage" factor * |corner speed into it| per step of contact; as its speed halves every step, a
hit costs factor * v / rebound in total, which we charge at once. Cars are oriented boxes of their
overall length and width; on overlap they are separated and exchange an impulse with restitution 1
(simuv2's e = 1.0) at the contact point; each takes damage 0.1 * |impulse| (N s), 1.5x when the
contact point is within 60 degrees of its nose.
"""

from __future__ import annotations

import math

from numba import njit

BARRIER_REBOUND = 0.5  # TORCS track loader's default surface "rebound" (no barrier surface sets one)
BARRIER_DAMAGE = 10.0  # torcs-data surfaces.xml: "dammage" of barrier, barrier2, barrier-turn, barrier-grille
CAR_RESTITUTION = 1.0  # simuv2 collide.cpp: e = 1.0
CAR_DAMAGE_PER_IMPULSE = 0.1  # simuv2 collide.cpp: CAR_DAMMAGE
FRONT_HIT_FACTOR = 1.5  # simuv2 collide.cpp: damFactor when the contact point is within 60 deg of the nose
MAX_COLLISION_YAW_RATE = 3.0  # rad/s, simuv2 collide.cpp caps the yaw rate a car-car hit leaves


@njit(cache=True)
def _corner(car, p, k: int) -> tuple[float, float]:
    """Car-frame position (from the CG) of corner k: 0 FR, 1 FL, 2 RR, 3 RL."""
    cx = (0.5 if k < 2 else -0.5) * p.length - p.gc_x
    cy = (-0.5 if k % 2 == 0 else 0.5) * p.width
    return cx, cy


@njit(cache=True)
def _apply_impulse(car, p, rx: float, ry: float, jx: float, jy: float) -> None:
    mass = p.mass + car.fuel
    car.vx += jx / mass
    car.vy += jy / mass
    car.yaw_rate += (rx * jy - ry * jx) / p.yaw_inertia


@njit(cache=True)
def _point_velocity(car, rx: float, ry: float) -> tuple[float, float]:
    return car.vx - car.yaw_rate * ry, car.vy + car.yaw_rate * rx


@njit(cache=True)
def collide_barriers(
    car, p, lateral: float, track_heading: float, left_limit: float, right_limit: float, damage_factor: float
) -> float:
    """Hold every corner inside [-right_limit, left_limit] (lateral, m) and stop it moving outwards.

    Returns the largest speed (m/s) of a corner into a barrier this step (0 = no contact). The track
    is taken as straight over the car's length. Adds the damage to `car.damage`.
    """
    impact = 0.0
    mass = p.mass + car.fuel
    cos_yaw, sin_yaw = math.cos(car.yaw), math.sin(car.yaw)
    sin_rel, cos_rel = math.sin(car.yaw - track_heading), math.cos(car.yaw - track_heading)
    for k in range(4):
        cx, cy = _corner(car, p, k)
        corner_lateral = lateral + cx * sin_rel + cy * cos_rel
        if corner_lateral > left_limit:
            side, depth = 1.0, corner_lateral - left_limit
        elif corner_lateral < -right_limit:
            side, depth = -1.0, -right_limit - corner_lateral
        else:
            continue
        nx, ny = -math.sin(track_heading) * side, math.cos(track_heading) * side  # out of the track
        car.x -= nx * depth
        car.y -= ny * depth
        lateral -= side * depth
        rx, ry = cx * cos_yaw - cy * sin_yaw, cx * sin_yaw + cy * cos_yaw
        vpx, vpy = _point_velocity(car, rx, ry)
        v_normal = vpx * nx + vpy * ny  # > 0: into the barrier
        if v_normal <= 0.0:
            continue
        arm = rx * ny - ry * nx
        j = v_normal / (1.0 / mass + arm * arm / p.yaw_inertia)
        _apply_impulse(car, p, rx, ry, -j * nx, -j * ny)
        car.damage += BARRIER_DAMAGE * v_normal / BARRIER_REBOUND * damage_factor
        impact = max(impact, v_normal)
    return impact


@njit(cache=True)
def _project(car, p, ax: float, ay: float) -> tuple[float, float]:
    """Interval of the car's box projected on the axis (ax, ay)."""
    lo, hi = 1e30, -1e30
    cos_yaw, sin_yaw = math.cos(car.yaw), math.sin(car.yaw)
    for k in range(4):
        cx, cy = _corner(car, p, k)
        d = (car.x + cx * cos_yaw - cy * sin_yaw) * ax + (car.y + cx * sin_yaw + cy * cos_yaw) * ay
        lo, hi = min(lo, d), max(hi, d)
    return lo, hi


@njit(cache=True)
def _deepest_corner(car, p, nx: float, ny: float) -> tuple[float, float]:
    """World offset from the CG of the corner that reaches furthest along (nx, ny)."""
    cos_yaw, sin_yaw = math.cos(car.yaw), math.sin(car.yaw)
    best, bx, by = -1e30, 0.0, 0.0
    for k in range(4):
        cx, cy = _corner(car, p, k)
        rx, ry = cx * cos_yaw - cy * sin_yaw, cx * sin_yaw + cy * cos_yaw
        if rx * nx + ry * ny > best:
            best, bx, by = rx * nx + ry * ny, rx, ry
    return bx, by


@njit(cache=True)
def collide_cars(a, pa, b, pb, damage_factor: float) -> bool:
    """Separating-axis test of two car boxes; on overlap, separate them and exchange an impulse."""
    reach = 0.5 * (math.hypot(pa.length, pa.width) + math.hypot(pb.length, pb.width)) + 1.0
    if abs(a.x - b.x) > reach or abs(a.y - b.y) > reach:
        return False
    depth, nx, ny, on_a = 1e30, 0.0, 0.0, True
    for car_index in range(2):
        yaw = a.yaw if car_index == 0 else b.yaw
        for axis in range(2):
            ax = math.cos(yaw) if axis == 0 else -math.sin(yaw)
            ay = math.sin(yaw) if axis == 0 else math.cos(yaw)
            lo_a, hi_a = _project(a, pa, ax, ay)
            lo_b, hi_b = _project(b, pb, ax, ay)
            overlap = min(hi_a, hi_b) - max(lo_a, lo_b)
            if overlap <= 0.0:
                return False
            if overlap < depth:
                sign = 1.0 if (lo_b + hi_b) >= (lo_a + hi_a) else -1.0  # normal from a to b
                depth, nx, ny, on_a = overlap, ax * sign, ay * sign, car_index == 0
    # Contact point: the corner of one box that pokes deepest into the other.
    if on_a:
        rbx, rby = _deepest_corner(b, pb, -nx, -ny)
        px, py = b.x + rbx, b.y + rby
    else:
        rax, ray = _deepest_corner(a, pa, nx, ny)
        px, py = a.x + rax, a.y + ray
    ma, mb = pa.mass + a.fuel, pb.mass + b.fuel
    a.x -= nx * depth * mb / (ma + mb)
    a.y -= ny * depth * mb / (ma + mb)
    b.x += nx * depth * ma / (ma + mb)
    b.y += ny * depth * ma / (ma + mb)
    rax, ray = px - a.x, py - a.y
    rbx, rby = px - b.x, py - b.y
    vax, vay = _point_velocity(a, rax, ray)
    vbx, vby = _point_velocity(b, rbx, rby)
    closing = (vax - vbx) * nx + (vay - vby) * ny
    if closing <= 0.0:
        return True
    arm_a = rax * ny - ray * nx
    arm_b = rbx * ny - rby * nx
    j = (
        (1.0 + CAR_RESTITUTION)
        * closing
        / (1.0 / ma + 1.0 / mb + arm_a * arm_a / pa.yaw_inertia + arm_b * arm_b / pb.yaw_inertia)
    )
    _apply_impulse(a, pa, rax, ray, -j * nx, -j * ny)
    _apply_impulse(b, pb, rbx, rby, j * nx, j * ny)
    a.damage += CAR_DAMAGE_PER_IMPULSE * j * damage_factor * _front_factor(a, rax, ray)
    b.damage += CAR_DAMAGE_PER_IMPULSE * j * damage_factor * _front_factor(b, rbx, rby)
    a.yaw_rate = min(max(a.yaw_rate, -MAX_COLLISION_YAW_RATE), MAX_COLLISION_YAW_RATE)
    b.yaw_rate = min(max(b.yaw_rate, -MAX_COLLISION_YAW_RATE), MAX_COLLISION_YAW_RATE)
    return True


@njit(cache=True)
def _front_factor(car, rx: float, ry: float) -> float:
    """FRONT_HIT_FACTOR when the contact point (world offset from the CG) is within 60 deg of the nose."""
    along = rx * math.cos(car.yaw) + ry * math.sin(car.yaw)
    across = -rx * math.sin(car.yaw) + ry * math.cos(car.yaw)
    return FRONT_HIT_FACTOR if abs(math.atan2(across, along)) < math.pi / 3.0 else 1.0
