"""Traffic in real TORCS: our scripted cars (speed, lane, lane changes) and TORCS's own robots."""

from __future__ import annotations

import pytest

from torcs_lerobot.envs.backends import make_backend
from torcs_lerobot.sim import CarControl, CarSpawn, LaneChange, OpponentPlan, Scenario
from torcs_lerobot.torcs import torcs_missing_reason

pytestmark = pytest.mark.skipif(torcs_missing_reason() is not None, reason=str(torcs_missing_reason()))


def test_scripted_traffic_keeps_speed_and_changes_lane():
    backend = make_backend("torcs")
    plan = OpponentPlan(
        CarSpawn(s=150.0, lateral=-3.0, speed=12.0),
        target_speed=12.0,
        lateral=-3.0,
        changes=[LaneChange(at_time=1.0, lateral=3.0, speed=15.0)],
    )
    scenario = Scenario(track="tl-street", ego=CarSpawn(s=100.0, lateral=0.0, speed=0.0), opponents=[plan])
    view = backend.reset(scenario, 0)
    track = view.track
    s, lateral, _ = track.locate(*view.poses[1, :2])
    assert s == pytest.approx(150.0, abs=2.0) and lateral == pytest.approx(-3.0, abs=0.5)  # the rolling start
    start = view
    while view.time < 5.0:
        view = backend.step(CarControl(brake=1.0))
    backend.close()
    s_end, lateral_end, _ = track.locate(*view.poses[1, :2])
    assert lateral_end == pytest.approx(3.0, abs=0.5)
    assert (s_end - s) / (view.time - start.time) == pytest.approx(14.0, abs=1.5)  # 12 m/s, then 15 m/s


def test_torcs_robots_drive_as_traffic():
    backend = make_backend("torcs", torcs_robots=(("berniw", 1),))
    view = backend.reset(Scenario(track="road/g-track-1", ego=CarSpawn(s=300.0, lateral=0.0, speed=0.0)), 0)
    assert len(view.poses) == 2
    start = view.poses[1].copy()
    for _ in range(100):
        view = backend.step(CarControl(steer=0.0, accel=0.0, brake=1.0))
    backend.close()
    assert abs(view.poses[1, 0] - start[0]) + abs(view.poses[1, 1] - start[1]) > 5.0  # berniw drove off
