"""TORCS's own camera (GUI mode under a private Xvfb): frames of a pass that follow the poses, and no
process left behind."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from _scr_fixtures import drive_until_shutdown, process_alive

from torcs_lerobot.envs.backends import make_backend
from torcs_lerobot.experts import make_expert
from torcs_lerobot.sim import CarControl
from torcs_lerobot.tasks import make_scenario
from torcs_lerobot.torcs import TorcsCamera, torcs_missing_reason

pytestmark = pytest.mark.skipif(torcs_missing_reason(gui=True) is not None, reason=str(torcs_missing_reason(gui=True)))

CAMERA = TorcsCamera()
CAR_HALF_LENGTH = 2.26  # m, car1-trb1: the opponent's visible rear is this far behind its centre
EYE_FORWARD = 0.75  # m, the bonnet view's eye ahead of the centre of gravity (car1-trb1's driver x)


def _car_column(frame: np.ndarray) -> tuple[float, int]:
    """Mean column and count of the opponent's pixels: car1-trb1's blue livery below the sky."""
    rgb = frame.astype(np.int16)
    blue = rgb[..., 2] - np.maximum(rgb[..., 0], rgb[..., 1]) > 40
    blue[:40] = False  # the sky strip at the top of the crop
    columns = np.nonzero(blue)[1]
    return (float(columns.mean()) if len(columns) else math.nan), len(columns)


def _predicted_column(poses: np.ndarray) -> tuple[float, float]:
    """Where a pinhole camera at the ego's bonnet sees the opponent's rear: (column, distance ahead)."""
    ego, other = poses[0], poses[1]
    rear_x = other[0] - CAR_HALF_LENGTH * math.cos(other[3])
    rear_y = other[1] - CAR_HALF_LENGTH * math.sin(other[3])
    dx, dy = rear_x - ego[0], rear_y - ego[1]
    ahead = dx * math.cos(ego[3]) + dy * math.sin(ego[3]) - EYE_FORWARD
    left = -dx * math.sin(ego[3]) + dy * math.cos(ego[3])
    tan_half_width = math.tan(math.radians(CAMERA.fov_deg / 2)) * CAMERA.width / CAMERA.height
    focal = (CAMERA.width / 2) / tan_half_width
    return CAMERA.width / 2 - focal * left / ahead, ahead


def test_pass_left_frames_show_the_car_ahead_and_follow_the_poses():
    backend = make_backend("torcs", camera="torcs")
    try:
        scenario = make_scenario("pass_left", 0)
        expert = make_expert("scripted", "pass_left")
        view = backend.reset(scenario, 0)
        expert.reset(scenario, view)
        frames, poses, stamps = [view.frame], [view.poses.copy()], [backend.instance.frames.race_time()]
        start = stamps[0]
        while view.time < 2.5:  # the ego pulls out and draws level
            view = backend.step(expert.act(view))
            frames.append(view.frame)
            poses.append(view.poses.copy())
            stamps.append(backend.instance.frames.race_time())
            assert stamps[-1] - start == pytest.approx(view.time, abs=1e-9)  # drawn at this state's time
        pid, display_pid = backend.instance.pid, backend.instance.display.pid
    finally:
        backend.close()
    assert frames[0].shape == (CAMERA.height - CAMERA.crop_top, CAMERA.width, 3) and frames[0].dtype == np.uint8
    assert all(not np.array_equal(a, b) for a, b in zip(frames[::10], frames[5::10]))  # the view moves
    column, pixels = _car_column(frames[0])
    assert pixels > 50 and abs(column - CAMERA.width / 2) < 20  # the car ahead, in the middle
    # As the ego passes on the left, the opponent drifts to the right of the frame, where its pose says.
    seen = []
    for frame, pose in zip(frames, poses):
        expected, ahead = _predicted_column(pose)
        column, pixels = _car_column(frame)
        if ahead > 5.0 and 20 < expected < CAMERA.width - 20 and pixels > 50:
            seen.append((column, expected))
    assert len(seen) > 40
    columns, expected = np.array(seen).T
    assert np.mean(np.abs(columns - expected)) < 8.0 and np.max(np.abs(columns - expected)) < 25.0
    assert columns[-1] - columns[0] > 60.0 and np.all(np.diff(columns[::5]) > 0)
    assert not process_alive(pid) and not process_alive(display_pid)  # TORCS and its Xvfb are gone


def test_two_camera_instances_run_on_their_own_displays():
    backends = [make_backend("torcs", camera="torcs", frame_every=2) for _ in range(2)]
    try:
        scenario = make_scenario("pass_left", 1)
        views = [backend.reset(scenario, 1) for backend in backends]
        displays = {backend.instance.display.name for backend in backends}
        assert len(displays) == 2
        assert all(view.frame is not None for view in views)
        for _ in range(4):
            views = [backend.step(CarControl(accel=0.5)) for backend in backends]
        assert all(view.frame is not None for view in views)  # step 4: a frame (every 2nd step)
        assert backends[0].step(CarControl(accel=0.5)).frame is None  # step 5: none
    finally:
        for backend in backends:
            backend.close()


def test_killing_the_python_side_leaves_neither_torcs_nor_xvfb(tmp_path):
    script = (
        "from torcs_lerobot.envs.backends import make_backend\n"
        "from torcs_lerobot.tasks import make_scenario\n"
        "import time\n"
        "b = make_backend('torcs', camera='torcs')\n"
        "b.reset(make_scenario('pass_left', 0), 0)\n"
        "print(b.instance.pid, b.instance.display.pid, b.instance.local_dir, b.instance.frames.path, flush=True)\n"
        "time.sleep(60)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    torcs_pid, xvfb_pid, local_dir, frame_file = parent.stdout.readline().split()
    pids = [int(torcs_pid), int(xvfb_pid)]
    assert all(process_alive(pid) for pid in pids)
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 5.0
    while any(process_alive(pid) for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(process_alive(pid) for pid in pids)
    subprocess.run(["rm", "-rf", local_dir, frame_file], check=True)  # the killed launcher could not clean up


def test_env_observes_torcs_frames():
    import cv2
    import gymnasium as gym

    env = gym.make(
        "torcs_lerobot/Torcs-v0",
        task="pass_left",
        backend="torcs",
        camera="torcs",
        image_size=(55, 100),
        control_steps_per_step=5,
    )
    try:
        observation, _ = env.reset(seed=0)
        for _ in range(2):
            frame = env.unwrapped.view.frame  # TORCS's frame of the observed state
            assert np.array_equal(observation["pixels"], cv2.resize(frame, (100, 55), interpolation=cv2.INTER_AREA))
            observation, *_ = env.step(np.array([0.0, 0.5, 0.0], dtype=np.float32))
    finally:
        env.close()


def test_race_end_in_gui_mode_sends_shutdown_and_exits():
    """TORCS's GUI would go on to its results menus and wait for a key: our robot ends the process."""
    from torcs_lerobot.sim import CarSpawn, Scenario
    from torcs_lerobot.torcs import TorcsInstance, race_for_scenario, race_track
    from torcs_lerobot.tracks import load_track

    track = load_track("tl-street")
    scenario = Scenario(track="tl-street", ego=CarSpawn(s=track.length - 20.0, lateral=0.0, speed=0.0))
    race = race_for_scenario(scenario, race_track("tl-street"), track.length, track.width)
    race.laps = 0  # the race ends when the ego crosses the start line
    with TorcsInstance(camera=TorcsCamera()) as instance:
        instance.launch(race)
        pid = instance.pid
        drive_until_shutdown(instance.port)
        deadline = time.monotonic() + 5.0
        while process_alive(pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not process_alive(pid)
