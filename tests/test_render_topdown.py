"""Top-down video view, trajectory plot and MP4 writing on a shipped track."""

import av
import cv2
import numpy as np
import pytest

from torcs_lerobot.render import TopDownRenderer, palette, plot_trajectories, write_mp4
from torcs_lerobot.render.topdown import EGO_COLOUR, TRAIL_COLOUR
from torcs_lerobot.tracks import load_track

CAR = (4.7, 1.9, 1.1)


@pytest.fixture(scope="module")
def track():
    return load_track("tl-street")


def pose(track, s, lateral=0.0):
    x, y, heading = track.to_world(s % track.length, lateral)
    return [x, y, 0.0, heading]


def mask_of(image, colour, tolerance=0):
    return np.all(np.abs(image.astype(int) - colour) <= tolerance, axis=2)


def centroid(mask):
    rows, cols = np.nonzero(mask)
    assert rows.size, "colour not found in the image"
    return rows.mean(), cols.mean()


def test_follow_view_centres_the_ego_heading_up(track):
    renderer = TopDownRenderer(track, size=(300, 200))
    poses = np.array([pose(track, 300.0, -3.0), pose(track, 320.0, 3.0)])
    image = renderer.render(poses, np.array([CAR, CAR]))
    assert image.shape == (300, 200, 3) and image.dtype == np.uint8
    ego_row, ego_col = centroid(mask_of(image, EGO_COLOUR))
    assert abs(ego_row - 150) < 6 and abs(ego_col - 100) < 6
    car_row, car_col = centroid(mask_of(image, palette.car_colour(1)))
    assert car_row < ego_row - 40, "a car 20 m ahead is drawn above the ego car (0.25 m/px)"
    assert car_col < ego_col, "and to the left of it, since it is in the left lane"
    assert mask_of(image, palette.road_colour(track.surface_friction)).mean() > 0.1, "road is visible"


def test_whole_track_view_shows_every_car_and_the_trail(track):
    renderer = TopDownRenderer(track, size=(400, 400), follow=False)
    poses = np.array([pose(track, s) for s in (0.0, 0.25 * track.length, 0.5 * track.length)])
    trail = np.array([pose(track, s)[:2] for s in np.linspace(0.0, 0.25 * track.length, 200)])
    without = renderer.render(poses, np.array([CAR] * 3))
    image = renderer.render(poses, np.array([CAR] * 3), trail=trail)
    for colour in (EGO_COLOUR, palette.car_colour(1), palette.car_colour(2)):
        assert mask_of(image, colour).sum() >= 4, f"car colour {colour} should be visible"
    assert mask_of(image, TRAIL_COLOUR, 30).sum() > 50 and not mask_of(without, TRAIL_COLOUR, 30).any()
    assert not mask_of(image[:3], palette.road_colour(track.surface_friction)).any(), "track fits inside"


def test_topdown_rejects_bad_poses(track):
    with pytest.raises(ValueError, match="poses"):
        TopDownRenderer(track).render(np.zeros((2, 2)), np.array([CAR, CAR]))


def test_plot_trajectories_writes_a_png(track, tmp_path):
    xy = np.array([pose(track, s, -3.0)[:2] for s in np.arange(0.0, track.length, 5.0)])
    path = plot_trajectories(track, {"expert": xy, "policy": xy[: len(xy) // 2] + 1.0}, tmp_path / "plots" / "run.png")
    image = cv2.imread(str(path))
    assert image is not None and image.shape[0] > 300 and image.shape[1] > 300
    with pytest.raises(ValueError, match="policy"):
        plot_trajectories(track, {"policy": np.zeros(5)}, tmp_path / "bad.png")


@pytest.mark.parametrize("size", [(110, 200), (111, 201)])
def test_write_mp4_plays_back(tmp_path, size):
    frames = [np.full((*size, 3), 10 * i, dtype=np.uint8) for i in range(20)]
    frames[5][:, : size[1] // 2] = (255, 0, 0)
    path = write_mp4(frames, tmp_path / "video" / "run.mp4", fps=25)
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert float(stream.average_rate) == 25.0
        decoded = [frame.to_ndarray(format="rgb24") for frame in container.decode(stream)]
    assert len(decoded) == 20
    assert decoded[0].shape[:2] == (size[0] + size[0] % 2, size[1] + size[1] % 2)
    assert abs(float(decoded[12].mean()) - 120.0) < 4.0
    half = size[1] // 2
    left, right = decoded[5][:, : half - 4].mean(axis=(0, 1)), decoded[5][:, half + 4 :].mean(axis=(0, 1))
    assert left[0] > 200 and left[1] < 60 and right[0] < 80, "colours survive encoding (red left half)"


def test_write_mp4_rejects_bad_frames(tmp_path):
    with pytest.raises(ValueError, match="no frames"):
        write_mp4([], tmp_path / "empty.mp4", fps=25)
    with pytest.raises(ValueError, match="frame 1"):
        write_mp4([np.zeros((8, 8, 3), np.uint8), np.zeros((8, 10, 3), np.uint8)], tmp_path / "mixed.mp4", fps=25)
    with pytest.raises(ValueError, match="uint8"):
        write_mp4([np.zeros((8, 8, 3))], tmp_path / "float.mp4", fps=25)
