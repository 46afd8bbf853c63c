"""Real TORCS processes: restart on `meta 1`, several instances at once, no orphans."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time

import pytest
from _scr_fixtures import drive_until_shutdown, process_alive

from torcs_lerobot.envs.backends import make_backend
from torcs_lerobot.scr import ScrClient
from torcs_lerobot.sim import CarControl, CarSpawn, OpponentPlan, Scenario
from torcs_lerobot.torcs import TorcsInstance, race_for_scenario, race_track, torcs_missing_reason
from torcs_lerobot.tracks import load_track

pytestmark = pytest.mark.skipif(torcs_missing_reason() is not None, reason=str(torcs_missing_reason()))

SCENARIO = Scenario(track="tl-street", ego=CarSpawn(s=100.0, lateral=0.0, speed=0.0), max_time=20.0, name="lap::seed=0")


def _race(scenario: Scenario = SCENARIO):
    track = load_track(scenario.track)
    return race_for_scenario(scenario, race_track(scenario.track), track.length, track.width)


def test_meta_restart_relaunches_the_race():
    with TorcsInstance() as instance:
        instance.launch(_race())
        client = ScrClient(port=instance.port, timeout=10.0)
        client.connect()
        client.first_state()
        for _ in range(100):
            state = client.step(CarControl(accel=1.0, gear=1))
        assert state["distRaced"][0] > 1.0
        first_pid = instance.pid
        state = client.restart()  # meta 1 -> ***restart***, TORCS exits and comes back
        assert client.race_restarted
        assert state["distRaced"][0] == 0.0 and state["speedX"][0] == pytest.approx(0.0, abs=0.5)
        assert instance.launches == 2 and instance.pid != first_pid
        state = client.step(CarControl(accel=1.0, gear=1))
        assert "poses" in state
        client.close()


def test_two_instances_race_in_parallel_on_their_own_ports():
    backends = [make_backend("torcs") for _ in range(2)]
    try:
        assert backends[0].port != backends[1].port
        slow = Scenario(
            track="tl-street", ego=CarSpawn(s=100.0, lateral=0.0, speed=0.0), max_time=20.0, name="lap::seed=0"
        )
        traffic = Scenario(
            track="road/g-track-1",
            ego=CarSpawn(s=100.0, lateral=0.0, speed=0.0),
            max_time=20.0,
            opponents=[OpponentPlan(CarSpawn(140.0, 0.0, 0.0), target_speed=5.0, lateral=0.0)],
            name="lap::seed=0",
        )
        views = [backends[0].reset(slow, 0), backends[1].reset(traffic, 0)]
        assert [len(v.poses) for v in views] == [1, 2]
        for _ in range(100):
            views = [backends[0].step(CarControl(accel=1.0)), backends[1].step(CarControl(brake=1.0))]
        assert views[0].field("speedX") > 20.0 and views[1].field("speedX") < 1.0
        assert views[1].poses[1, 0] != views[1].poses[0, 0]  # the traffic car drives off
    finally:
        for backend in backends:
            backend.close()


def test_killing_the_python_side_leaves_no_torcs_behind(tmp_path):
    script = (
        "from torcs_lerobot.torcs import TorcsInstance, race_for_scenario, race_track\n"
        "from torcs_lerobot.tracks import load_track\n"
        "from torcs_lerobot.sim import CarSpawn, Scenario\n"
        "import time\n"
        "s = Scenario(track='tl-street', ego=CarSpawn(s=100.0, lateral=0.0, speed=0.0))\n"
        "t = load_track(s.track)\n"
        "i = TorcsInstance(); i.launch(race_for_scenario(s, race_track(s.track), t.length, t.width))\n"
        "print(i.pid, i.local_dir, flush=True); time.sleep(60)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    pid_text, local_dir = parent.stdout.readline().split()
    torcs_pid = int(pid_text)
    assert process_alive(torcs_pid)
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 5.0
    while process_alive(torcs_pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not process_alive(torcs_pid)
    shutil.rmtree(local_dir)  # the killed launcher could not clean up its local dir


def test_race_end_sends_shutdown():

    track = load_track("tl-street")
    race = _race(Scenario(track="tl-street", ego=CarSpawn(s=track.length - 20.0, lateral=0.0, speed=0.0)))
    race.laps = 0  # the race ends when the ego crosses the start line
    with TorcsInstance() as instance:
        instance.launch(race)
        drive_until_shutdown(instance.port)
