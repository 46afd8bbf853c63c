"""Real TORCS (stock 1.3.7 + our tl_scr robot): a scripted lap, and sensors that agree with ours."""

from __future__ import annotations

import math

import numpy as np
import pytest

from torcs_lerobot.envs.backends import make_backend
from torcs_lerobot.experts import make_expert
from torcs_lerobot.sim import SNAKEOIL_ANGLES, CarControl, CarSpawn, OpponentPlan, Scenario, Simulator
from torcs_lerobot.torcs import torcs_missing_reason
from torcs_lerobot.tracks import load_track

pytestmark = pytest.mark.skipif(torcs_missing_reason() is not None, reason=str(torcs_missing_reason()))

TRACK = "road/g-track-1"


@pytest.fixture
def torcs():
    backend = make_backend("torcs")
    yield backend
    backend.close()


def test_scripted_driver_laps_g_track_1(torcs):
    track = load_track(TRACK)
    scenario = Scenario(track=TRACK, ego=CarSpawn(s=20.0, lateral=0.0, speed=0.0), max_time=200.0, name="lap::seed=0")
    expert = make_expert("scripted", "lap")
    view = torcs.reset(scenario, 0)
    expert.reset(scenario, view)
    worst = 0.0
    for _ in range(150 * 50):
        view = torcs.step(expert.act(view))
        worst = max(worst, abs(view.field("trackPos")))
        if view.field("distRaced") >= track.length:
            break
    assert view.field("distRaced") >= track.length, "no lap in 150 s"
    assert view.field("distFromStart") == pytest.approx(20.0, abs=30.0)
    assert worst < 0.5 and view.field("damage") == 0.0
    assert 60.0 < view.time < 150.0


def test_sensors_agree_with_the_embedded_simulator(torcs):
    """Same place on the same track: TORCS's readings and ours share ranges, signs and conventions."""
    track = load_track(TRACK)
    scenario = Scenario(
        track=TRACK,
        ego=CarSpawn(s=300.0, lateral=2.0, speed=0.0),
        opponents=[OpponentPlan(CarSpawn(s=330.0, lateral=-2.0, speed=0.0), 0.0, -2.0)],
        max_time=10.0,
        name="lap::seed=0",
    )
    view = torcs.reset(scenario, 0)
    for _ in range(20):  # let the car settle on its springs
        view = torcs.step(CarControl(brake=1.0, gear=1))
    s, track_pos = view.field("distFromStart"), view.field("trackPos")
    assert s == pytest.approx(300.0, abs=3.0)
    lateral = track_pos * track.width / 2
    assert lateral == pytest.approx(2.0, abs=1.5)  # + = left, as ours
    # TORCS's world frame is ours: its pose lies on our geometry at (s, lateral)
    x, y, heading = track.to_world(s, lateral)
    assert view.poses[0, :2] == pytest.approx([x, y], abs=0.15)
    assert view.field("angle") == pytest.approx(math.remainder(heading - view.poses[0, 3], math.tau), abs=0.01)

    sim = Simulator(track)
    opponent = view.poses[1]
    o_s, o_lateral, _ = track.locate(opponent[0], opponent[1])
    sim.reset(
        Scenario(
            track=TRACK,
            ego=CarSpawn(s=s, lateral=lateral, speed=0.0),
            opponents=[OpponentPlan(CarSpawn(o_s, o_lateral, 0.0), 0.0, o_lateral)],
        )
    )
    ours = sim.sensors()
    assert view.field("trackPos") == pytest.approx(ours.trackPos, abs=0.01)
    assert view.field("distFromStart") == pytest.approx(ours.distFromStart, abs=0.05)
    rays = view.fields("track")
    assert np.all((rays >= 0) & (rays <= 200))
    # the rangefinder: angles clockwise from the car's axis (-45 = left), same edges as our geometry
    yaw = view.poses[0, 3]
    angles = np.radians(np.asarray(SNAKEOIL_ANGLES, dtype=np.float64))
    expected = track.ray_distances(view.poses[0, 0], view.poses[0, 1], yaw - angles)
    assert rays == pytest.approx(expected, rel=0.03, abs=0.3)
    assert rays[0] < rays[-1]  # the car is left of centre
    opponents = view.fields("opponents")
    assert np.argmin(opponents) == np.argmin(ours.opponents)  # same sector (ahead, to the right)
    assert opponents.min() == pytest.approx(np.min(ours.opponents), abs=0.3)
    assert view.field("z") == pytest.approx(0.345, abs=0.05)
    assert view.field("fuel") == pytest.approx(94.0, abs=0.5)
    assert np.all(view.fields("focus") == -1.0)  # no focus request, no reading


def test_identification_angles_are_used():
    """`SCR(init ...)` with the manual's -90..90 angles: the side rays span the 12 m track."""
    from torcs_lerobot.envs.backends.torcs import TorcsBackend

    angles = tuple(-90.0 + 10.0 * i for i in range(19))
    backend = TorcsBackend(track_angles=angles)
    view = backend.reset(Scenario(track="tl-street", ego=CarSpawn(s=100.0, lateral=0.0, speed=0.0)), 0)
    for _ in range(10):
        view = backend.step(CarControl(brake=1.0, gear=1))
    backend.close()
    rays = view.fields("track")
    assert rays[0] + rays[18] == pytest.approx(12.0, abs=0.1)  # -90 (left) and +90 (right)
    assert rays[0] == pytest.approx(6.0 - view.field("trackPos") * 6.0, abs=0.1)
    assert rays[9] == pytest.approx(200.0)  # straight ahead on the 800 m straight


def test_focus_is_valid_once_per_simulated_second(torcs):
    view = torcs.reset(Scenario(track="tl-street", ego=CarSpawn(s=100.0, lateral=0.0, speed=0.0)), 0)
    valid = []
    while view.time < 2.5:
        view = torcs.step(CarControl(brake=1.0, gear=1, focus=-45))
        focus = view.fields("focus")
        if focus[0] != -1.0:
            valid.append(view.time)
            assert focus[0] < focus[2] < focus[4]  # -47 deg is shorter than -43 deg
            assert focus[2] == pytest.approx(view.fields("track")[0], abs=0.01)  # SnakeOil's ray 0 is -45 deg
    assert len(valid) == 3 and np.diff(valid) == pytest.approx([1.0, 1.0], abs=0.03)
