"""Our shipped tracks and the TrackGeometry queries (locate, to_world, headings, ray casts)."""

import math

import numpy as np
import pytest

from torcs_lerobot.tracks import available_tracks, kernels, load_track
from torcs_lerobot.tracks.layout import build_layout
from torcs_lerobot.tracks.loading import SHIPPED_DIR
from torcs_lerobot.tracks.params import read_params

# Stated lengths (file headers and docs/tracks.md), m.
SHIPPED_LENGTHS = {"tl-street": 2581.283, "tl-corners": 2302.566, "tl-dirt": 2285.487}


def circular_diff(a: float, b: float, period: float) -> float:
    return (a - b + period / 2) % period - period / 2


@pytest.mark.parametrize("name", sorted(SHIPPED_LENGTHS))
def test_shipped_track_closes_and_has_stated_length(name):
    layout = build_layout(read_params(SHIPPED_DIR / f"{name}.xml"), name)
    x_end, y_end, heading_end = layout.end_pose()
    assert math.hypot(x_end - layout.x0[0], y_end - layout.y0[0]) < 0.01
    assert abs(math.degrees(heading_end - layout.heading0[0]) - 360.0) < 0.1  # one full turn, CCW
    track = load_track(name)
    assert track.length == pytest.approx(SHIPPED_LENGTHS[name], abs=0.001)
    stated = read_params(SHIPPED_DIR / f"{name}.xml").section("Header").num("length")
    assert track.length == pytest.approx(stated, abs=0.001)


@pytest.mark.parametrize("name", sorted(SHIPPED_LENGTHS))
def test_shipped_track_has_two_lanes_and_sides(name):
    track = load_track(name)
    assert track.width == 12.0
    assert track.ds <= 1.0 and track.n * track.ds == pytest.approx(track.length)
    assert np.all(track.left_side_width > 0) and np.all(track.right_side_width > 0)
    assert np.all(track.left_side_friction < track.surface_friction)
    for lane in (3.0, -3.0):
        x, y, _ = track.to_world(100.0, lane)
        assert track.locate(x, y)[1] == pytest.approx(lane, abs=1e-9)


def test_street_has_a_long_straight_and_corners_turn_both_ways():
    street = load_track("tl-street")
    straight = street.s[street.curvature == 0.0]
    assert straight[straight < 900].max() >= 600.0  # the start straight, for passing
    corners = load_track("tl-corners").curvature
    assert np.any(corners > 1 / 80.5) and np.any(corners < -1 / 80.5)
    assert np.all(np.abs(corners[corners != 0.0]) <= 1 / 39.5)
    dirt = load_track("tl-dirt")
    assert dirt.surface_friction == pytest.approx(0.9)  # TORCS's dirt
    assert np.all(dirt.curvature[dirt.s < 600.0] == 0.0) and np.any(dirt.curvature < 0.0)


def test_world_frame_is_built_like_torcs():
    # Right edge of the start at (0, 0) heading +x, then shifted so the extent's minimum is 0.
    track = load_track("tl-street")
    assert track.heading[0] == 0.0
    outer = track.width / 2 + track.right_side_width  # the right side is the outside (CCW)
    right_x = track.x + outer * np.sin(track.heading)
    right_y = track.y - outer * np.cos(track.heading)
    assert right_x.min() == pytest.approx(0.0, abs=1e-6)
    assert right_y.min() == pytest.approx(0.0, abs=1e-6)
    assert (track.x[0], track.y[0]) == pytest.approx((70.0, 10.0))  # west street at x=-60 before shift


@pytest.mark.parametrize("name", sorted(SHIPPED_LENGTHS))
def test_to_world_then_locate_round_trips(name):
    track = load_track(name)
    rng = np.random.default_rng(0)
    hint = -1
    for s, lateral in zip(rng.uniform(0, track.length, 300), rng.uniform(-9.0, 9.0, 300)):
        x, y, _ = track.to_world(s, lateral)
        for use_hint in (-1, hint):
            s_found, lat_found, hint = track.locate(x, y, use_hint)
            assert abs(circular_diff(s_found, s, track.length)) < 1e-6
            assert lat_found == pytest.approx(lateral, abs=1e-6)


def test_locate_handles_the_start_finish_wrap():
    track = load_track("tl-corners")
    before = track.to_world(track.length - 0.2, 1.0)
    after = track.to_world(0.2, -1.0)
    s_before, lat_before, hint = track.locate(before[0], before[1])
    assert s_before == pytest.approx(track.length - 0.2, abs=1e-6) and lat_before == pytest.approx(1.0)
    s_after, lat_after, hint = track.locate(after[0], after[1], hint)  # hint from the other side
    assert s_after == pytest.approx(0.2, abs=1e-6) and lat_after == pytest.approx(-1.0)
    assert hint in (0, 1)
    s_start, _, _ = track.locate(track.x[0], track.y[0], track.n - 1)
    assert 0.0 <= s_start < 1e-6 or track.length - s_start < 1e-6


def test_headings_and_curvature():
    track = load_track("tl-street")
    assert track.heading_at(400.0) == pytest.approx(0.0)
    corner_mid = 800.0 + 50.0 * math.pi / 4
    assert track.heading_at(corner_mid) == pytest.approx(math.pi / 4, abs=1e-9)
    assert track.curvature_at(corner_mid) == pytest.approx(1 / 50)
    # relative heading = track heading - yaw, wrapped to (-pi, pi]
    assert track.relative_heading(400.0, math.radians(350)) == pytest.approx(math.radians(10))
    assert track.relative_heading(corner_mid, -3.0) == pytest.approx(kernels.wrap_angle(math.pi / 4 + 3.0))
    _, _, heading = track.to_world(corner_mid, 5.0)
    assert heading == pytest.approx(math.pi / 4, abs=1e-9)
    assert track.to_world(-1.0, 2.0) == pytest.approx(track.to_world(track.length - 1.0, 2.0))  # wraps
    assert track.to_world(3 * track.length + 5.0, 0.0) == pytest.approx(track.to_world(5.0, 0.0))


def test_ray_casts_on_a_straight():
    track = load_track("tl-street")
    x, y, heading = track.to_world(300.0, 1.0)  # 1 m left of the centreline, heading +x
    angles = np.radians([0.0, 90.0, -90.0, 30.0, -45.0, 180.0])
    distances = track.ray_distances(x, y, heading + angles)
    expected = [200.0, 5.0, 7.0, 5.0 / math.sin(math.radians(30)), 7.0 / math.sin(math.radians(45)), 200.0]
    assert distances == pytest.approx(expected, abs=1e-6)
    assert track.ray_distances(x, y, heading + angles, max_range=100.0)[0] == 100.0


def circle_hit(px, py, dx, dy, cx, cy, radius):
    """Smallest positive t with |p + t d - c| = radius, or inf."""
    fx, fy = px - cx, py - cy
    b = fx * dx + fy * dy
    disc = b * b - (fx * fx + fy * fy - radius * radius)
    if disc < 0:
        return math.inf
    roots = [t for t in (-b - math.sqrt(disc), -b + math.sqrt(disc)) if t > 0]
    return min(roots, default=math.inf)


def test_ray_casts_in_a_corner_match_the_circles():
    track = load_track("tl-street")
    radius, half = 50.0, track.width / 2
    corner_mid = 800.0 + radius * math.pi / 4
    for lateral in (0.0, 2.5, -4.0):
        px, py, heading = track.to_world(corner_mid, lateral)
        cx = px - (radius - lateral) * math.sin(heading)  # centre of the left turn
        cy = py + (radius - lateral) * math.cos(heading)
        for offset_deg in (0.0, 10.0, -20.0, 90.0, -90.0, 60.0, -60.0):
            direction = heading + math.radians(offset_deg)
            dx, dy = math.cos(direction), math.sin(direction)
            expected = min(
                circle_hit(px, py, dx, dy, cx, cy, radius - half), circle_hit(px, py, dx, dy, cx, cy, radius + half)
            )
            # the analytic answer holds while the hit lies on the corner (centre angles -90..0 deg)
            hit_angle = math.degrees(math.atan2(py + expected * dy - cy, px + expected * dx - cx))
            assert -90.0 < hit_angle < 0.0
            got = track.ray_distances(px, py, np.array([direction]))[0]
            assert got == pytest.approx(expected, abs=5e-3), (lateral, offset_deg)


def test_ray_casts_off_track_report_minus_one():
    track = load_track("tl-street")
    x, y, heading = track.to_world(300.0, 7.0)
    assert np.all(track.ray_distances(x, y, np.array([heading, heading + 1.0])) == -1.0)


def test_kernels_take_the_arrays_tuple():
    track = load_track("tl-dirt")
    assert len(track.arrays()) == len(kernels.ARRAY_NAMES)
    x, y, _ = kernels.to_world(1000.0, -2.0, *track.arrays())
    s, lateral, _ = kernels.locate(x, y, -1, *track.arrays())
    assert (s, lateral) == pytest.approx((1000.0, -2.0))
    assert not track.x.flags.writeable  # shared through the load_track cache


def test_load_track_names_paths_and_errors(tmp_path, monkeypatch):
    assert load_track("tl-street") is load_track("tl-street")
    assert load_track(SHIPPED_DIR / "tl-dirt.xml").length == pytest.approx(SHIPPED_LENGTHS["tl-dirt"])
    assert {"tl-street", "tl-corners", "tl-dirt"} <= set(available_tracks())
    with pytest.raises(ValueError, match="tl-street"):
        load_track("no-such-track")
    monkeypatch.setenv("TORCS_DATA_DIR", str(tmp_path))
    with pytest.raises(ValueError, match="apt-get install torcs-data"):
        load_track("road/g-track-1")
