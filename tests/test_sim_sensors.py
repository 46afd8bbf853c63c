"""SCR sensor conventions of the embedded simulator (units, signs, ranges, the focus rule)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _scr_fixtures import SCR_ORDER

from torcs_lerobot.sim import SCR_VECTOR_NAMES, SNAKEOIL_ANGLES, CarControl, CarSpawn, OpponentPlan, Scenario, Simulator
from torcs_lerobot.tracks import load_track

TRACK = "tl-street"  # 12 m wide, starts with an 800 m straight
MANUAL_ANGLES = (-90, -75, -60, -45, -30, -20, -15, -10, -5, 0, 5, 10, 15, 20, 30, 45, 60, 75, 90)


@pytest.fixture()
def sim() -> Simulator:
    return Simulator(load_track(TRACK))


def parked(s: float, lateral: float) -> OpponentPlan:
    return OpponentPlan(spawn=CarSpawn(s=s, lateral=lateral, speed=0.0), target_speed=0.0, lateral=lateral)


def test_vector_layout():
    assert len(SCR_VECTOR_NAMES) == 79
    assert SCR_VECTOR_NAMES[:3] == ["angle", "curLapTime", "damage"]
    assert SCR_VECTOR_NAMES[8] == "opponents_0" and SCR_VECTOR_NAMES[43] == "opponents_35"
    assert SCR_VECTOR_NAMES[-5:] == [f"focus_{i}" for i in range(5)]


def test_initial_state_fields(sim):
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=20.0, lateral=3.0, speed=20.0)))
    sensors = sim.sensors()
    vector = sensors.as_vector()
    assert vector.dtype == np.float32 and vector.shape == (79,)
    fields = sensors.as_message_fields()
    assert list(fields) == SCR_ORDER
    assert sensors.trackPos == pytest.approx(0.5)  # 3 m left of the centre of a 12 m track
    assert sensors.distFromStart == pytest.approx(20.0)
    assert sensors.speedX == pytest.approx(72.0)  # km/h
    assert sensors.fuel == 94.0 and sensors.damage == 0.0 and sensors.racePos == 1
    assert sensors.curLapTime == 0.0 and sensors.lastLapTime == 0.0
    assert sensors.z == pytest.approx(0.3475)
    assert np.all(sensors.opponents == 200.0)
    assert np.all(sensors.focus == -1.0)
    assert sensors.rpm == pytest.approx(sim.state.engine_rads[0] * 10)


def test_angle_sign(sim):
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=20.0, lateral=0.0, speed=0.0)))
    sim.state.yaw[0] += 0.1  # car turned left of the track
    sim.step(CarControl(brake=1.0))
    assert sim.sensors().angle == pytest.approx(-0.1, abs=1e-3)


def test_track_rays_on_a_straight_match_the_analytic_distances(sim):
    sim.set_track_sensor_angles(MANUAL_ANGLES)
    lateral = 2.0
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=20.0, lateral=lateral, speed=0.0)))
    track = sim.sensors().track
    for angle, measured in zip(MANUAL_ANGLES, track):
        theta = math.radians(angle)  # clockwise from the car's axis: - = left
        if angle == 0:
            expected = 200.0
        else:
            to_edge = 6.0 - lateral if angle < 0 else 6.0 + lateral
            expected = min(to_edge / abs(math.sin(theta)), 200.0)
        assert measured == pytest.approx(expected, abs=1e-6), angle


def test_track_rays_are_minus_one_off_track(sim):
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=20.0, lateral=7.0, speed=0.0)))
    sensors = sim.sensors()
    assert sensors.trackPos > 1.0
    assert np.all(sensors.track == -1.0)


def test_snakeoil_angles_are_the_default(sim):
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=20.0, lateral=0.0, speed=0.0)))
    left = sim.sensors().track[0]  # -45 degrees
    assert SNAKEOIL_ANGLES[0] == -45
    assert left == pytest.approx(6.0 * math.sqrt(2.0))


def test_opponent_sectors(sim):
    opponents = [parked(40.0, 0.0), parked(20.0, 4.0), parked(20.0, -4.0), parked(8.0, 0.0)]
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=20.0, lateral=0.0, speed=0.0), opponents=opponents))
    sensors = sim.sensors()
    assert sensors.opponents[18] == pytest.approx(20.0, abs=1e-6)  # ahead
    assert sensors.opponents[9] == pytest.approx(4.0, abs=1e-6)  # left
    assert sensors.opponents[27] == pytest.approx(4.0, abs=1e-6)  # right
    assert sensors.opponents[0] == pytest.approx(12.0, abs=1e-6)  # behind
    assert np.sum(sensors.opponents < 200.0) == 4
    assert sensors.racePos == 2


def test_focus_is_valid_once_per_second(sim):
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=20.0, lateral=0.0, speed=0.0)))
    valid_steps = []
    for step in range(120):
        sim.step(CarControl(brake=1.0, focus=-45))
        focus = sim.sensors().focus
        if focus[0] != -1.0:
            valid_steps.append(step)
            assert focus[2] == pytest.approx(6.0 * math.sqrt(2.0))  # the ray at exactly -45 degrees
            assert focus[0] < focus[2] < focus[4]  # -47 deg is shorter than -43 deg
    assert valid_steps == [0, 50, 100]
    sim.step(CarControl(brake=1.0))
    assert np.all(sim.sensors().focus == -1.0)  # no request, no reading


def test_lap_bookkeeping_across_the_start_line(sim):
    track = sim.track
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=track.length - 5.0, lateral=0.0, speed=20.0)))
    for _ in range(25):  # 0.5 s at 20 m/s: 10 m, over the line
        sim.step(CarControl(accel=0.4))
    sensors = sim.sensors()
    assert sensors.distFromStart < 10.0
    assert sensors.distRaced == pytest.approx(10.0, abs=0.5)
    assert sensors.curLapTime < 0.4  # the lap clock restarted at the line
    assert sensors.lastLapTime == 0.0  # a partial first lap is not a lap time


def test_angle_and_speed_in_car_frame_while_sliding(sim):
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=20.0, lateral=0.0, speed=20.0)))
    sim.state.vy[0] += 2.0  # world +y = left on the first straight
    sim.step(CarControl())
    assert sim.sensors().speedY > 0.0  # + = left
