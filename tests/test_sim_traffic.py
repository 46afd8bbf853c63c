"""Traffic, collisions, determinism and robustness of the embedded simulator."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from torcs_lerobot.sim import CarControl, CarSpawn, LaneChange, OpponentPlan, Scenario, Simulator
from torcs_lerobot.tracks import load_track

TRACK = "tl-street"


@pytest.fixture(scope="module")
def sim() -> Simulator:
    return Simulator(load_track(TRACK))


def drive(sim: Simulator, control: CarControl, seconds: float) -> list:
    return [sim.step(control) for _ in range(int(round(seconds / sim.control_dt)))]


def test_opponent_keeps_its_lane_and_speed(sim):
    plan = OpponentPlan(spawn=CarSpawn(s=100.0, lateral=3.0, speed=20.0), target_speed=30.0, lateral=3.0)
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=10.0, lateral=-3.0, speed=0.0), opponents=[plan]))
    drive(sim, CarControl(brake=1.0), 10.0)
    s, lateral, speed = sim.track_positions()[1]
    assert lateral == pytest.approx(3.0, abs=0.3)
    assert speed == pytest.approx(30.0, abs=1.0)
    assert sim.state.damage[1] == 0.0


def test_lane_changes_by_time_and_by_distance(sim):
    plans = [
        OpponentPlan(
            spawn=CarSpawn(s=100.0, lateral=3.0, speed=25.0),
            target_speed=25.0,
            lateral=3.0,
            changes=[LaneChange(at_time=2.0, lateral=-3.0, speed=20.0)],
        ),
        OpponentPlan(
            spawn=CarSpawn(s=300.0, lateral=-3.0, speed=25.0),
            target_speed=25.0,
            lateral=-3.0,
            changes=[LaneChange(at_s=400.0, lateral=3.0)],
        ),
    ]
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=10.0, lateral=0.0, speed=0.0), opponents=plans))
    drive(sim, CarControl(brake=1.0), 1.9)
    positions = sim.track_positions()
    assert positions[1, 1] == pytest.approx(3.0, abs=0.2)  # before its time
    assert positions[2, 1] == pytest.approx(-3.0, abs=0.2)  # before its distance (s about 350)
    drive(sim, CarControl(brake=1.0), 8.0)
    positions = sim.track_positions()
    assert positions[1, 1] == pytest.approx(-3.0, abs=0.3)
    assert positions[1, 2] == pytest.approx(20.0, abs=1.0)
    assert positions[2, 1] == pytest.approx(3.0, abs=0.3)


def test_rear_ending_a_car_is_a_collision_with_damage(sim):
    slow = OpponentPlan(spawn=CarSpawn(s=60.0, lateral=0.0, speed=5.0), target_speed=5.0, lateral=0.0)
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=10.0, lateral=0.0, speed=25.0), opponents=[slow]))
    events = drive(sim, CarControl(accel=0.5), 3.0)
    hits = [e for e in events if e.car_collision]
    assert hits, "the ego never touched the car ahead"
    assert sum(e.damage_delta for e in events) > 0.0
    assert sim.sensors().damage > 0.0 and sim.state.damage[1] > 0.0
    assert not any(e.wall_collision for e in events)
    gap = np.hypot(*(sim.car_poses()[1, :2] - sim.car_poses()[0, :2]))
    assert gap > 4.0  # the boxes do not stay inside each other


def test_hitting_the_barrier_is_a_wall_collision_and_the_car_stays_inside(sim):
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=20.0, lateral=0.0, speed=30.0)))
    events = drive(sim, CarControl(steer=-0.5, accel=0.5), 3.0)
    assert any(e.wall_collision for e in events)
    assert any(e.off_track for e in events)
    assert sim.sensors().damage > 0.0
    barrier = sim.track.width / 2 + sim.track.right_side_width[0]
    assert sim.state.lateral[0] > -barrier


def test_damage_factor_zero_means_no_damage(sim):
    sim.reset(Scenario(track=TRACK, ego=CarSpawn(s=20.0, lateral=0.0, speed=30.0), damage_factor=0.0))
    events = drive(sim, CarControl(steer=-0.5, accel=0.5), 3.0)
    assert any(e.wall_collision for e in events)
    assert sim.sensors().damage == 0.0


def _scenario() -> Scenario:
    return Scenario(
        track=TRACK,
        ego=CarSpawn(s=10.0, lateral=0.0, speed=10.0),
        opponents=[
            OpponentPlan(
                spawn=CarSpawn(s=40.0, lateral=2.0, speed=15.0),
                target_speed=20.0,
                lateral=2.0,
                changes=[LaneChange(at_time=1.0, lateral=-1.0)],
            ),
        ],
    )


def _rollout(sim: Simulator, seed: int) -> np.ndarray:
    sim.reset(_scenario(), seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(200):
        sim.step(CarControl(steer=rng.uniform(-0.3, 0.3), accel=rng.uniform(0, 1), brake=rng.uniform(0, 0.2)))
    return np.concatenate([sim.car_poses().ravel(), sim.sensors().values])


def test_deterministic_for_a_seed():
    first = _rollout(Simulator(load_track(TRACK)), seed=3)
    second = _rollout(Simulator(load_track(TRACK)), seed=3)
    np.testing.assert_array_equal(first, second)
    assert not np.array_equal(first, _rollout(Simulator(load_track(TRACK)), seed=4))


extreme = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([-1e9, -1.0, 0.0, 1.0, 1e9]))


@settings(max_examples=15, deadline=None)
@given(
    st.lists(
        st.tuples(extreme, extreme, extreme, extreme, st.one_of(st.none(), st.integers(-5, 10))), min_size=1, max_size=8
    ),
    st.floats(0.0, 80.0),
)
def test_no_nan_under_extreme_controls(sim, commands, speed):
    sim.reset(
        Scenario(
            track=TRACK,
            ego=CarSpawn(s=30.0, lateral=1.0, speed=speed),
            opponents=[OpponentPlan(spawn=CarSpawn(s=45.0, lateral=0.0, speed=speed), target_speed=speed, lateral=0.0)],
        )
    )
    for step in range(150):
        steer, accel, brake, clutch, gear = commands[step % len(commands)]
        sim.step(CarControl(steer=steer, accel=accel, brake=brake, clutch=clutch, gear=gear))
    assert np.all(np.isfinite(sim.sensors().values))
    assert np.all(np.isfinite(sim.car_poses()))
    assert np.all(np.isfinite(sim.state.wheel_spin))
