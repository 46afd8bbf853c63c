"""`torcs-record --backend scr` against a real-time `torcs-scr-server` (the original 10 ms reply timeout).

The server does not wait for a client busy creating its dataset, so this guards the client's
draining of stale states and its restart handshake (a lost `***restart***` once wedged it).
"""

from __future__ import annotations

import subprocess
import sys
import time

from _scr_fixtures import scr_server
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from torcs_lerobot.scr import ScrClient
from torcs_lerobot.sim import CarControl


def test_restart_after_the_socket_filled_with_states():
    with scr_server("pass_left") as port:  # the original's 10 ms reply timeout
        client = ScrClient(port=port, timeout=20.0)
        client.connect()
        client.first_state()
        time.sleep(2.5)  # the server races on for ~250 states, more than the socket holds
        state = client.restart()
        assert state["distRaced"][0] < 1.0  # the new race's first state, not a stale one
        assert client.stale_states == 0
        state = client.step(CarControl(accel=0.5))
        assert state["curLapTime"][0] < 2.0  # driving on in the new race (the old one was 2.5 s in)
        client.close()


def test_record_over_scr_keeps_every_episode(tmp_path):
    root = tmp_path / "scr_pass_left"
    with scr_server("pass_left") as port:
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "torcs_recording.cli",
                "--task",
                "pass_left",
                "--episodes",
                "2",
                "--backend",
                "scr",
                "--port",
                str(port),
                "--root",
                str(root),
                "--image-size",
                "56x100",
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
    assert result.returncode == 0, result.stderr[-2000:]
    dataset = LeRobotDataset("local/scr_pass_left", root=root, video_backend="pyav")
    assert dataset.meta.total_episodes == 2
    assert dataset.meta.total_frames == 120
    assert dataset[0]["observation.image"].shape == (3, 56, 100)
