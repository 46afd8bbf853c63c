"""Physics sanity of the embedded simulator's car1-trb1 model."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from torcs_lerobot.sim import (
    CarControl,
    CarParams,
    CarSpawn,
    LaneChange,
    OpponentPlan,
    Scenario,
    Simulator,
    automatic_gear,
)
from torcs_lerobot.sim.dynamics import CAR_INPUT, CAR_STATE, car_substep
from torcs_lerobot.sim.sanity import straight_line_run
from torcs_lerobot.tracks import load_track

TRACK = "tl-street"  # starts with an 800 m straight


@pytest.fixture(scope="module")
def sim() -> Simulator:
    return Simulator(load_track(TRACK))


def straight_start(sim: Simulator, speed: float = 0.0, lateral: float = 0.0) -> None:
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=20.0, lateral=lateral, speed=speed)))


def drive(sim: Simulator, control: CarControl, seconds: float) -> None:
    for _ in range(int(round(seconds / sim.control_dt))):
        sim.step(control)


def test_accelerates_and_reaches_a_plausible_top_speed():
    t100, top = straight_line_run(90.0)
    assert 3.0 < t100 < 7.0
    assert 260.0 < top < 320.0


def test_full_throttle_accelerates_and_shifts_up(sim):
    straight_start(sim)
    drive(sim, CarControl(accel=1.0), 6.0)
    sensors = sim.sensors()
    assert sensors.speedX > 90.0
    assert sensors.gear >= 2
    assert abs(sensors.speedY) < 1.0 and abs(sensors.trackPos) < 0.05


def test_brakes_stop_the_car_and_it_stays_stopped(sim):
    straight_start(sim, speed=30.0)
    start = sim.sensors().distRaced
    drive(sim, CarControl(brake=1.0), 5.0)
    sensors = sim.sensors()
    assert abs(sensors.speedX) < 0.5
    assert 12.0 < sensors.distRaced - start < 40.0  # 108 km/h to 0: 17.8 m in real TORCS (skidding tyres)
    drive(sim, CarControl(brake=1.0), 1.0)
    assert abs(sim.sensors().speedX) < 0.5


def test_steering_left_turns_left(sim):
    straight_start(sim, speed=20.0)
    yaw0 = sim.car_poses()[0, 3]
    drive(sim, CarControl(steer=0.2, accel=0.3), 1.0)
    sensors = sim.sensors()
    assert sim.car_poses()[0, 3] > yaw0 + 0.2  # yaw increased
    assert sensors.trackPos > 0.1  # moved to the left
    assert sensors.angle < 0.0  # the track now heads right of the car


def test_steering_is_rate_limited_to_360_deg_per_second(sim):
    straight_start(sim, speed=10.0)
    lock = CarParams().steer_lock
    sim.step(CarControl(steer=1.0))
    assert sim.state.steer[0] == pytest.approx(math.radians(360.0) * 0.02, rel=1e-9)
    drive(sim, CarControl(steer=1.0), 0.1)
    assert sim.state.steer[0] == pytest.approx(lock)
    sim.step(CarControl(steer=-1.0))
    assert sim.state.steer[0] == pytest.approx(lock - math.radians(7.2))


def test_manual_gears_reverse_and_neutral(sim):
    straight_start(sim)
    drive(sim, CarControl(accel=1.0, gear=-1), 2.0)
    assert sim.sensors().gear == -1
    assert sim.sensors().speedX < -5.0

    straight_start(sim)
    drive(sim, CarControl(accel=1.0, gear=0), 2.0)
    sensors = sim.sensors()
    assert sensors.gear == 0 and abs(sensors.speedX) < 0.5
    assert sensors.rpm > 8000.0  # free revving towards the limiter (rad/s * 10)

    straight_start(sim)
    drive(sim, CarControl(accel=1.0, gear=1, clutch=1.0), 2.0)
    assert abs(sim.sensors().speedX) < 0.5  # clutch pressed: no drive


def test_engine_idles_at_tickover_instead_of_stalling(sim):
    straight_start(sim)
    drive(sim, CarControl(gear=1), 1.0)
    params = CarParams()
    assert sim.sensors().rpm == pytest.approx(params.tickover * math.pi / 30 * 10)


def test_fuel_is_used_with_throttle(sim):
    straight_start(sim)
    drive(sim, CarControl(accel=1.0), 5.0)
    used = 94.0 - sim.sensors().fuel
    assert 0.05 < used < 1.0


def test_rear_wheels_spin_up_when_launching(sim):
    straight_start(sim)
    sim.step(CarControl(accel=1.0))
    drive(sim, CarControl(accel=1.0), 0.3)
    fr, fl, rr, rl = sim.sensors().wheelSpinVel
    assert rr > fr and rl > fl  # rear-wheel drive, order FR FL RR RL
    assert rr == pytest.approx(rl)


def test_automatic_gear_policy():
    params = CarParams()
    limiter = params.revs_limiter * math.pi / 30
    assert automatic_gear(0, 100.0, 0.0) == 1
    assert automatic_gear(2, 0.99 * limiter, 30.0) == 3
    assert automatic_gear(6, 0.99 * limiter, 80.0) == 6
    assert automatic_gear(4, 300.0, 30.0) == 3
    assert automatic_gear(3, 0.8 * limiter, 40.0) == 3
    # Rear wheels spinning at the limiter at 14 m/s: second would be too long for that speed, stay in first.
    assert automatic_gear(1, 0.99 * limiter, 14.0) == 1
    # Just shifted up while they spun: the engine revs low in second, but the car's speed keeps it there.
    assert automatic_gear(2, 400.0, 18.5) == 2


def test_automatic_gearbox_shifts_up_one_gear_at_a_time_at_full_throttle(sim):
    straight_start(sim)
    gears = []
    for _ in range(700):  # 14 s, through the wheelspin of the launch
        sim.step(CarControl(accel=1.0, steer=-sim.sensors().trackPos * 0.1))
        gears.append(int(sim.sensors().gear))
    changes = np.diff(gears)
    assert gears[-1] >= 5 and set(np.unique(changes)) <= {0, 1}


TORCS_CAR = Path("/usr/share/games/torcs/cars/car1-trb1/car1-trb1.xml")


@pytest.mark.skipif(not TORCS_CAR.is_file(), reason="torcs-data is not installed")
def test_defaults_are_the_torcs_data_values():
    from_files = CarParams.from_torcs_xml()
    defaults = CarParams()
    for name in defaults.__dataclass_fields__:
        assert getattr(from_files, name) == pytest.approx(getattr(defaults, name), rel=1e-6), name


ALPINE = Path("/usr/share/games/torcs/tracks/road/alpine-1/alpine-1.xml")


@pytest.mark.skipif(not ALPINE.is_file(), reason="torcs-data is not installed")
def test_a_car_in_neutral_rolls_down_a_slope(sim):
    track = load_track("road/alpine-1")
    grades = np.gradient(track.z, track.ds)
    s = float(track.s[np.argmin(grades)])  # the steepest downhill stretch
    sim.reset(Scenario(track="road/alpine-1", ego=CarSpawn(s=s, lateral=0.0, speed=0.0)))
    drive(sim, CarControl(gear=0), 2.0)
    speed = sim.sensors().speedX / 3.6
    assert speed == pytest.approx(9.81 * -grades.min() * 2.0, rel=0.2)
    assert sim.sensors().speedZ < 0.0
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=20.0, lateral=0.0, speed=0.0)))
    assert sim.track.length == pytest.approx(load_track(TRACK).length)  # switched back


MICHIGAN = Path("/usr/share/games/torcs/tracks/oval/michigan/michigan.xml")


@pytest.mark.skipif(not MICHIGAN.is_file(), reason="torcs-data is not installed")
def test_banking_tilts_gravity_and_holds_the_car_in_a_banked_turn(sim):
    track = load_track("oval/michigan")
    s = float(track.s[np.argmin(track.banking)])  # most banked: right edge 7.7 deg higher
    assert track.banking.min() < math.radians(-7.0) and track.curvature_at(s) > 0.0  # a left turn
    # Standing in neutral on the bank, the car slides towards the lower (inner, left) edge.
    sim.reset(Scenario(track="oval/michigan", ego=CarSpawn(s=s, lateral=0.0, speed=0.0)))
    drive(sim, CarControl(gear=0, brake=1.0), 1.0)
    assert sim.state.banking[0] == pytest.approx(track.banking.min(), abs=0.01)
    assert sim.sensors().trackPos > 0.0

    # At speed the bank's normal load raises the grip: the car holds a tighter line than on the flat.
    def lateral_after_turn(banked: bool) -> float:
        geometry = track if banked else dataclasses.replace(track, banking=np.zeros_like(track.banking))
        turning = Simulator(geometry)
        turning._set_track(geometry, key="oval/michigan")  # keep this geometry for the scenario's track name
        turning.reset(Scenario(track="oval/michigan", ego=CarSpawn(s=s, lateral=0.0, speed=55.0)))
        drive(turning, CarControl(steer=0.15, accel=0.4), 1.5)
        return turning.sensors().trackPos

    assert lateral_after_turn(banked=True) > lateral_after_turn(banked=False)


def test_bad_scenarios_and_angles_are_rejected(sim):
    with pytest.raises(ValueError, match="19"):
        sim.set_track_sensor_angles([0.0] * 18)
    with pytest.raises(ValueError, match="fuel"):
        sim.reset(Scenario(track=TRACK, ego=CarSpawn(20.0, 0.0, 0.0), fuel=200.0))
    plan = OpponentPlan(
        spawn=CarSpawn(50.0, 0.0, 10.0), target_speed=10.0, lateral=0.0, changes=[LaneChange(lateral=2.0)]
    )
    with pytest.raises(ValueError, match="at_s or at_time"):
        sim.reset(Scenario(track=TRACK, ego=CarSpawn(20.0, 0.0, 0.0), opponents=[plan]))
    with pytest.raises(ValueError, match="beyond the barriers"):
        sim.reset(Scenario(track=TRACK, ego=CarSpawn(20.0, 30.0, 0.0)))
    with pytest.raises(ValueError, match="speed"):
        sim.reset(Scenario(track=TRACK, ego=CarSpawn(20.0, 0.0, 1e6)))
    with pytest.raises(ValueError, match="multiple of physics_dt"):
        Simulator(load_track(TRACK), physics_dt=0.003)


def max_lateral_acceleration(surface_friction: float, speed: float = 25.0) -> float:
    """Full left lock at constant speed for 2 s on one surface: the largest lateral acceleration."""
    p = CarParams().to_record()[0]
    car = np.zeros(1, CAR_STATE)[0]
    car["fuel"], car["gear"], car["vx"] = 94.0, 3, speed
    car["wheel_spin"][:] = speed / p["wheel_radius"]
    car["engine_rads"] = speed / p["wheel_radius"][2] * p["gear_ratio"][4] * p["final_drive"]
    ctl = np.zeros(1, CAR_INPUT)[0]
    ctl["steer"], ctl["accel"] = 1.0, 0.3
    friction, rolling = np.full(4, surface_friction), np.full(4, 0.001)
    largest = 0.0
    for _ in range(1000):
        car_substep(car, p, ctl, friction, rolling, 0.002)
        largest = max(largest, abs(car["ay"]))
    return largest


def test_tyres_have_a_grip_limit_that_scales_with_the_surface():
    asphalt = max_lateral_acceleration(1.2)
    grass = max_lateral_acceleration(0.4)
    assert 14.0 < asphalt < 30.0  # about 2 g: tyre mu 1.6 x load factor x asphalt 1.2
    assert grass == pytest.approx(asphalt / 3.0, rel=0.25)
