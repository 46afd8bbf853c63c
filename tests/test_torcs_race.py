"""Scenario -> TORCS race file and plan: needs no TORCS install (pure Python)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import pytest

from torcs_lerobot.sim import CarSpawn, LaneChange, OpponentPlan, Scenario
from torcs_lerobot.torcs import RaceTrack, StartingGrid, fit_grid, race_for_scenario, race_track
from torcs_lerobot.torcs.race import RUN_UP_ACCEL

LENGTH, WIDTH = 2000.0, 12.0
TRACK = RaceTrack("tl-street", "road", None)


def test_grid_slots_follow_torcs_formula():
    grid = StartingGrid(rows=2, pole="right", to_start=25.0, column_distance=20.0, column_offset=10.0)
    assert grid.slot(0, LENGTH, WIDTH) == pytest.approx((1975.0, -2.0))  # right third of the track
    assert grid.slot(1, LENGTH, WIDTH) == pytest.approx((1965.0, 2.0))
    assert grid.slot(2, LENGTH, WIDTH) == pytest.approx((1955.0, -2.0))
    left = StartingGrid(rows=2, pole="left", to_start=25.0, column_distance=20.0, column_offset=10.0)
    assert left.slot(0, LENGTH, WIDTH)[1] == pytest.approx(2.0)


def test_fit_grid_places_two_cars_exactly_longitudinally():
    targets = [(0, 500.0, 0.0), (1, 520.0, 0.2)]
    grid = fit_grid(targets, LENGTH, WIDTH)
    slots = {index: grid.slot(p, LENGTH, WIDTH) for p, index in enumerate(grid.order)}
    assert slots[0][0] == pytest.approx(500.0, abs=1e-6)
    assert slots[1][0] == pytest.approx(520.0, abs=1e-6)


def test_fit_grid_puts_cars_on_their_side():
    grid = fit_grid([(0, 300.0, -3.0), (1, 300.0, 3.0)], LENGTH, WIDTH)
    slots = {index: grid.slot(p, LENGTH, WIDTH) for p, index in enumerate(grid.order)}
    assert slots[0][1] < -1.0 < 1.0 < slots[1][1]


def test_race_for_scenario_rolling_start_and_files(tmp_path):
    scenario = Scenario(
        track="tl-street",
        ego=CarSpawn(s=200.0, lateral=0.0, speed=18.0),
        opponents=[
            OpponentPlan(
                CarSpawn(s=220.0, lateral=-0.5, speed=12.0),
                target_speed=12.0,
                lateral=-0.5,
                changes=[LaneChange(at_time=2.0, lateral=3.0)],
            )
        ],
        max_time=30.0,
        damage_factor=0.0,
        name="pass_left:pass_left:seed=1",
    )
    race = race_for_scenario(scenario, TRACK, LENGTH, WIDTH)
    assert race.handover == pytest.approx(18.0 / RUN_UP_ACCEL)
    # each car starts where a uniform acceleration brings it to its spawn at the hand-over
    slots = {index: race.grid.slot(p, LENGTH, WIDTH) for p, index in enumerate(race.grid.order)}
    assert slots[0][0] == pytest.approx(200.0 - 18.0 * race.handover / 2, abs=1e-6)
    assert slots[1][0] == pytest.approx(220.0 - 12.0 * race.handover / 2, abs=1e-6)
    assert race.laps * LENGTH > 100.0 * (race.handover + 30.0)
    race_file, plan_file = race.write(tmp_path)
    root = ET.parse(race_file).getroot()
    attrs = {(s.get("name"), a.get("name")): a.get("val") for s in root.iter("section") for a in s}
    track = {a.get("name"): a.get("val") for a in root.find("section[@name='Tracks']/section")}
    assert track == {"name": "tl-street", "category": "road"}
    assert attrs[("Quick Race", "display mode")] == "results only"
    assert float(attrs[("Quick Race", "damage factor")]) == 0.0
    modules = [a.get("val") for s in root.iter("section") for a in s if a.get("name") == "module"]
    assert modules == ["tl_scr", "tl_scr"]
    lines = plan_file.read_text().splitlines()
    assert lines[0].startswith("handover 6.0")
    car1 = lines[2].split()
    assert car1[:2] == ["car", "1"] and int(car1[7]) == 1 and math.isnan(float(car1[8])) and float(car1[9]) == 2.0


def test_race_track_names():
    assert race_track("tl-street") == RaceTrack("tl-street", "road", race_track("tl-street").xml)
    assert race_track("tl-street").xml.is_file()
    with pytest.raises(ValueError, match="unknown track"):
        race_track("no-such-track")


def test_too_many_opponents_is_a_clear_error():
    plan = OpponentPlan(CarSpawn(s=10.0, lateral=0.0, speed=0.0), target_speed=0.0, lateral=0.0)
    scenario = Scenario(track="tl-street", ego=CarSpawn(s=0.0, lateral=0.0, speed=0.0), opponents=[plan] * 10)
    with pytest.raises(ValueError, match="at most 9"):
        race_for_scenario(scenario, TRACK, LENGTH, WIDTH)
