"""The first-person camera shows what a policy needs: where the road goes and where the other cars are."""

import math

import numpy as np
import pytest

from torcs_lerobot.render import CameraRenderer, palette
from torcs_lerobot.tracks import TrackGeometry, available_tracks, load_track

CAR = (4.7, 1.9, 1.1)


def loop_track(
    radius: float,
    straight: float = 0.0,
    turn: int = 1,
    friction: float = 1.2,
    side_friction: float = 0.4,
    ds: float = 0.5,
) -> TrackGeometry:
    """Closed stadium (two straights, two half circles) turning left (turn=1) or right (turn=-1);
    straight=0 gives a circle. 12 m wide with 5 m sides, the size of our tracks."""
    pieces = [(straight, 0.0), (math.pi * radius, turn / radius)] * 2
    length = sum(piece for piece, _ in pieces)
    n = int(round(length / ds))
    s = np.arange(n) * (length / n)
    x, y, heading, curvature = (np.empty(n) for _ in range(4))
    start = x0 = y0 = h0 = 0.0
    for piece, k in pieces:
        inside = (s >= start) & (s < start + piece)
        t = s[inside] - start
        # exact arc (or line) from (x0, y0) heading h0: position after distance t
        along = np.sin(k * t) / k if k else t
        across = (1.0 - np.cos(k * t)) / k if k else 0.0 * t
        x[inside] = x0 + along * math.cos(h0) - across * math.sin(h0)
        y[inside] = y0 + along * math.sin(h0) + across * math.cos(h0)
        heading[inside] = h0 + k * t
        curvature[inside] = k
        end_along = math.sin(k * piece) / k if k else piece
        end_across = (1.0 - math.cos(k * piece)) / k if k else 0.0
        x0 += end_along * math.cos(h0) - end_across * math.sin(h0)
        y0 += end_along * math.sin(h0) + end_across * math.cos(h0)
        h0 += k * piece
        start += piece
    return TrackGeometry(
        name="loop",
        category="test",
        length=length,
        width=12.0,
        ds=length / n,
        s=s,
        x=x + 500.0,
        y=y + 500.0,
        z=np.zeros(n),
        heading=np.arctan2(np.sin(heading), np.cos(heading)),
        curvature=curvature,
        left_side_width=np.full(n, 5.0),
        right_side_width=np.full(n, 5.0),
        surface_friction=friction,
        left_side_friction=np.full(n, side_friction),
        right_side_friction=np.full(n, side_friction),
    )


STRAIGHT = loop_track(radius=150.0, straight=2000.0)
LEFT = loop_track(radius=80.0, turn=1)
RIGHT = loop_track(radius=80.0, turn=-1)


def pose(track: TrackGeometry, s: float, lateral: float = 0.0, yaw_offset: float = 0.0) -> list[float]:
    x, y, heading = track.to_world(s % track.length, lateral)
    return [x, y, 0.0, heading + yaw_offset]


def render(camera: CameraRenderer, *poses: list[float]) -> np.ndarray:
    return camera.render(np.array(poses), np.array([CAR] * len(poses)))


def road_mask(image: np.ndarray, track: TrackGeometry) -> np.ndarray:
    """Pixels of the (unhazed) road surface or its markings."""
    road = np.all(image == palette.road_colour(track.surface_friction), axis=2)
    return road | np.all(image == palette.LINE, axis=2)


def column_centroid(mask: np.ndarray) -> float:
    rows, cols = np.nonzero(mask)
    assert cols.size > 0, "no pixels in the mask"
    return float(cols.mean())


def changed(image: np.ndarray, background: np.ndarray) -> np.ndarray:
    return np.any(image != background, axis=2)


@pytest.fixture(scope="module")
def camera() -> CameraRenderer:
    return CameraRenderer(STRAIGHT)


def test_default_frame_has_sky_on_top_and_road_at_the_bottom(camera):
    image = render(camera, pose(STRAIGHT, 100.0))
    assert image.shape == (110, 200, 3) and image.dtype == np.uint8
    top = image[0].astype(int)
    assert np.all(top[:, 2] > top[:, 0] + 40), "the top row should be blue sky"
    assert road_mask(image, STRAIGHT)[-1, 90:110].all(), "the road should fill the bottom centre"
    horizon = np.nonzero(np.any(road_mask(image, STRAIGHT), axis=1))[0].min()
    assert 30 < horizon < 60, "the road should reach up to just below the middle (horizon, pitch down)"


def test_image_size_is_configurable():
    image = render(CameraRenderer(STRAIGHT, height=64, width=96), pose(STRAIGHT, 100.0))
    assert image.shape == (64, 96, 3)


def test_lane_markings_are_drawn(camera):
    lines = np.all(render(camera, pose(STRAIGHT, 100.0, lateral=-3.0)) == palette.LINE, axis=2)[55:85]
    assert lines[:, :100].any(), "the dashed centre line shows left of a car in the right lane"
    assert lines[:, 100:].any(), "the right edge line shows right of it"
    moved = np.all(render(camera, pose(STRAIGHT, 104.5, lateral=-3.0)) == palette.LINE, axis=2)[55:85]
    assert np.any(lines[:, :100] != moved[:, :100]), "the centre dashes move past as the car drives"


def test_lateral_offset_shifts_the_road_sideways(camera):
    centroids = [
        column_centroid(road_mask(render(camera, pose(STRAIGHT, 100.0, lateral)), STRAIGHT)[48:62])
        for lateral in (-4.0, -2.0, 0.0, 2.0, 4.0)
    ]
    # moving left puts the road to the right of the camera
    assert all(a < b - 3 for a, b in zip(centroids, centroids[1:])), centroids
    assert abs(centroids[2] - 99.5) < 2.0, "centred car sees the road centred"


def test_left_and_right_curves_look_different():
    def far_road_centroid(track):
        image = render(CameraRenderer(track), pose(track, 50.0))
        mask = road_mask(image, track)
        top = np.nonzero(mask.any(axis=1))[0].min()
        return column_centroid(mask[top : top + 8])

    left, right = far_road_centroid(LEFT), far_road_centroid(RIGHT)
    assert left < 99.5 - 10 and right > 99.5 + 10, (left, right)
    assert abs((99.5 - left) - (right - 99.5)) < 3, "mirror-image tracks give mirror-image views"


def test_opponent_ahead_left_is_left_of_centre_and_grows_when_closer(camera):
    background = render(camera, pose(STRAIGHT, 100.0, -3.0))
    sizes = []
    for gap in (60.0, 30.0, 15.0, 10.0):
        image = render(camera, pose(STRAIGHT, 100.0, -3.0), pose(STRAIGHT, 100.0 + gap, 3.0))
        car = changed(image, background)
        assert column_centroid(car) < 99.5 - 3, f"car {gap} m ahead-left should appear left of centre"
        sizes.append(int(car.sum()))
    assert all(a < b for a, b in zip(sizes, sizes[1:])), sizes
    right = changed(
        render(camera, pose(STRAIGHT, 100.0, 3.0), pose(STRAIGHT, 130.0, -3.0)),
        render(camera, pose(STRAIGHT, 100.0, 3.0)),
    )
    assert column_centroid(right) > 99.5 + 3, "a car ahead-right appears right of centre"


def test_opponent_box_faces_are_shaded_and_coloured_per_car(camera):
    ego = pose(STRAIGHT, 100.0, -3.0)
    background = render(camera, ego)
    for car, (ahead, lateral) in ((1, (10.0, 3.0)), (2, (12.0, -1.0))):
        others = [pose(STRAIGHT, 200.0, 0.0)] * (car - 1)  # pad so the car gets index `car`
        image = render(camera, ego, *others, pose(STRAIGHT, 100.0 + ahead, lateral))
        pixels = image[changed(image, background)].astype(float)
        base = np.array(palette.car_colour(car), dtype=float)
        # a face's colour is the car colour scaled by its lighting: nearly parallel to it
        cosine = pixels @ base / (np.linalg.norm(pixels, axis=1) * np.linalg.norm(base) + 1e-9)
        faces = {tuple(p) for p in pixels[cosine > 0.995]}
        assert len(faces) >= 2, f"car {car} should show at least two differently lit faces, got {faces}"
    assert palette.car_colour(1) != palette.car_colour(2)


def test_nothing_behind_the_camera_is_drawn(camera):
    background = render(camera, pose(STRAIGHT, 100.0, -3.0))
    for behind in (3.0, 10.0, 40.0):
        image = render(camera, pose(STRAIGHT, 100.0, -3.0), pose(STRAIGHT, 100.0 - behind, -3.0))
        assert np.array_equal(image, background), f"a car {behind} m behind must not be visible"


@pytest.mark.parametrize("ahead", [-0.5, 0.0, 1.85, 2.35])
@pytest.mark.parametrize("lateral", [0.0, 2.5])
def test_car_at_the_camera_plane_does_not_crash(camera, ahead, lateral):
    # the camera is eye_back = 0.5 m behind the ego centre: these put the opponent's centre, rear
    # face or corners on the camera plane, beside the camera or around it
    ego = pose(STRAIGHT, 100.0, -3.0)
    image = render(camera, ego, pose(STRAIGHT, 100.0 + ahead, -3.0 + lateral))
    assert image.shape == (110, 200, 3) and image.dtype == np.uint8


def test_ego_index_selects_the_viewpoint(camera):
    a, b = pose(STRAIGHT, 100.0, -3.0), pose(STRAIGHT, 130.0, 3.0)
    dims = np.array([CAR, CAR])
    assert np.array_equal(camera.render(np.array([a, b]), dims, ego=1), render(camera, b)), "a is behind b"
    assert not np.array_equal(camera.render(np.array([a, b]), dims, ego=0), render(camera, a)), "b is ahead of a"


def test_yaw_turns_the_view(camera):
    straight_on = column_centroid(road_mask(render(camera, pose(STRAIGHT, 100.0)), STRAIGHT)[40:60])
    turned_left = column_centroid(road_mask(render(camera, pose(STRAIGHT, 100.0, yaw_offset=0.2)), STRAIGHT)[40:60])
    assert turned_left > straight_on + 10, "yawing left moves the road ahead to the right of the image"


def test_a_spun_car_sees_the_track_behind_it(camera):
    forward = render(camera, pose(STRAIGHT, 100.0, -3.0))
    backward = render(camera, pose(STRAIGHT, 100.0, 3.0, yaw_offset=math.pi))
    for image in (forward, backward):
        road = road_mask(image, STRAIGHT)
        assert road[48:].mean() > 0.5 and road[50:62].any(axis=1).all(), "road out to the haze"
    # in the other lane, facing the other way, the centre line is on the left and the edge on the right
    for image in (forward, backward):
        assert np.all(image[55:85, :100] == palette.LINE, axis=2).any()
        assert np.all(image[55:85, 100:] == palette.LINE, axis=2).any()
    opponent = pose(STRAIGHT, 80.0, 3.0, yaw_offset=math.pi)
    car = changed(render(camera, pose(STRAIGHT, 100.0, 3.0, yaw_offset=math.pi), opponent), backward)
    assert car.sum() > 50, "a car 20 m behind the track position but ahead of the view is drawn"


def test_dashes_and_bands_run_on_across_the_start_line():
    camera = CameraRenderer(LEFT)  # a circle: every place looks the same but for the marks' phase

    def change(s):
        before, after = (render(camera, pose(LEFT, s + shift, -3.0)) for shift in (-0.25, 0.25))
        return int(changed(before, after).sum())

    across, elsewhere = change(LEFT.length), change(100.0)
    assert abs(across - elsewhere) <= 0.2 * elsewhere + 10, (across, elsewhere)


def test_dirt_track_looks_different_from_asphalt():
    dirt = loop_track(radius=150.0, straight=2000.0, friction=0.9, side_friction=0.6)
    image = render(CameraRenderer(dirt), pose(dirt, 100.0, -3.0))
    assert tuple(image[-1, 100]) == palette.road_colour(0.9) != palette.road_colour(1.2)
    asphalt_sides = render(CameraRenderer(STRAIGHT), pose(STRAIGHT, 100.0, 5.0))[-1, 0]
    dirt_sides = render(CameraRenderer(dirt), pose(dirt, 100.0, 5.0))[-1, 0]
    assert tuple(asphalt_sides) == palette.GRASS and tuple(dirt_sides) == palette.SAND


def test_side_colours_follow_torcs_frictions():
    grass, sand, dirt, tarmac = (tuple(c) for c in palette.side_colours(np.array([0.4, 0.6, 0.9, 1.2])))
    assert len({grass, sand, dirt, tarmac}) == 4
    assert grass[1] > grass[0] and grass[1] > grass[2]


def test_bad_inputs_name_the_argument(camera):
    with pytest.raises(ValueError, match="poses"):
        camera.render(np.zeros((2, 3)), np.array([CAR, CAR]))
    with pytest.raises(ValueError, match="dims"):
        camera.render(np.zeros((2, 4)), np.array([CAR]))
    with pytest.raises(ValueError, match="ego"):
        camera.render(np.zeros((1, 4)), np.array([CAR]), ego=1)
    with pytest.raises(ValueError, match="fov_deg"):
        CameraRenderer(STRAIGHT, fov_deg=200.0)


@pytest.mark.parametrize("name", ["tl-street", "tl-corners", "tl-dirt"])
def test_shipped_tracks_render_the_road_ahead_all_lap(name):
    track = load_track(name)
    camera = CameraRenderer(track)
    frames = [
        render(camera, pose(track, s, -3.0), pose(track, s + 20.0, 3.0))
        for s in np.arange(0.0, track.length, track.length / 12)
    ]
    for image in frames:
        assert road_mask(image, track)[-10:, 80:120].mean() > 0.9, "road right in front of the car"
        assert (image[0].astype(int)[:, 2] > image[0].astype(int)[:, 0]).all(), "sky on top"
    assert len({image.tobytes() for image in frames}) == len(frames)


def test_hilly_track_keeps_the_horizon_and_road_in_view():
    if "road/alpine-1" not in available_tracks():
        pytest.skip("TORCS track data (torcs-data) is not installed")
    track = load_track("road/alpine-1")
    camera = CameraRenderer(track)
    grade = np.gradient(track.z, track.ds)
    for i in (int(np.argmax(grade)), int(np.argmin(grade))):  # steepest climb and descent
        image = render(camera, pose(track, i * track.ds, -3.0))
        assert road_mask(image, track)[-10:, 80:120].mean() > 0.9
        assert (image[0].astype(int)[:, 2] > image[0].astype(int)[:, 0]).all()


def test_forget_cars_drops_a_hint_that_would_place_the_car_on_another_leg():
    """dirt-2 crosses itself: 711 m from the start the track passes within 40 m of its first metres.
    A hint from the start would place a car there on the first leg; a new race must not inherit it."""
    if "dirt/dirt-2" not in available_tracks():
        pytest.skip("TORCS track data (torcs-data) is not installed")
    track = load_track("dirt/dirt-2")
    start, crossing = pose(track, 0.0), pose(track, 711.0)
    fresh = render(CameraRenderer(track, height=24, width=40), crossing)
    camera = CameraRenderer(track, height=24, width=40)
    render(camera, start)
    assert not np.array_equal(render(camera, crossing), fresh)  # the old hint misleads it
    render(camera, start)
    camera.forget_cars()
    np.testing.assert_array_equal(render(camera, crossing), fresh)
