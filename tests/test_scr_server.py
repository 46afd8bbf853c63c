"""ScrServer driven by ScrClient and by raw sockets: handshake, state layout, restart, shutdown,
timeouts, several servers at once, and a fuzz run of hostile datagrams against a live server."""

import socket
import subprocess
import sys
import threading
import time
from contextlib import contextmanager

import numpy as np
import pytest
from _hub_fixtures import subprocess_env
from _scr_fixtures import SCR_ORDER
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from torcs_lerobot.scr import ScrClient, ScrServer, ScrShutdown, ScrTimeout
from torcs_lerobot.scr.codec import encode_action, encode_init, parse_fields
from torcs_lerobot.scr.server import main
from torcs_lerobot.sim import SNAKEOIL_ANGLES, CarControl, CarSpawn, OpponentPlan, Scenario, Simulator
from torcs_lerobot.tracks import load_track

FULL_THROTTLE = CarControl(accel=1.0, gear=1)
CONTROL_MESSAGES = (b"***identified***\0", b"***restart***\0", b"***shutdown***\0")  # meta 1, end of race


def scenario(opponents: int = 0, max_time: float = 120.0) -> Scenario:
    ahead = [
        OpponentPlan(spawn=CarSpawn(s=60.0 + 20.0 * i, lateral=-3.0, speed=10.0), target_speed=10.0, lateral=-3.0)
        for i in range(opponents)
    ]
    return Scenario(track="tl-street", ego=CarSpawn(s=20.0, lateral=0.0, speed=0.0), opponents=ahead, max_time=max_time)


@contextmanager
def running_server(opponents: int = 0, **kwargs):
    """A real ScrServer on an ephemeral 127.0.0.1 port, served from a thread."""
    race = scenario(opponents)
    server = ScrServer(Simulator(load_track(race.track)), race, port=0, **kwargs)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield server
    finally:
        server.shutdown()
        thread.join(timeout=5)
        assert not thread.is_alive(), "the server did not stop on shutdown()"


def client_for(server: ScrServer, **kwargs) -> ScrClient:
    client = ScrClient(*server.address, timeout=10.0, **kwargs)
    client.connect()
    return client


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_state_has_every_scr_field_in_order_plus_poses():
    with running_server(opponents=2) as server:
        client = client_for(server)
        state = client.first_state()
        assert list(state) == [*SCR_ORDER, "poses", "raceTime"]
        assert len(state["opponents"]) == 36 and len(state["track"]) == 19
        assert len(state["wheelSpinVel"]) == 4 and len(state["focus"]) == 5
        poses = np.array(state["poses"]).reshape(-1, 4)
        assert poses.shape == (3, 4)  # ego first, then the two opponents
        np.testing.assert_allclose(poses, server.simulator.car_poses(), rtol=1e-5, atol=1e-5)
        assert state["racePos"] == [3.0]  # both opponents start ahead
        client.close()


def test_server_uses_the_clients_init_angles():
    with running_server() as server:
        straight_ahead = client_for(server, track_angles=[0.0] * 19).first_state()["track"]
        assert len(set(straight_ahead)) == 1 and straight_ahead[0] > 0
        spread = client_for(server, track_angles=[-90.0 + 10.0 * i for i in range(19)]).first_state()["track"]
        assert len(set(spread)) > 3 and min(spread) < straight_ahead[0]


def test_client_drives_and_the_car_moves():
    with running_server() as server, ScrClient(*server.address) as client:
        start = client.first_state()
        for _ in range(150):
            state = client.step(FULL_THROTTLE)
        assert state["speedX"][0] > 20.0  # km/h after 3 s at full throttle
        assert state["distRaced"][0] > start["distRaced"][0] + 5.0
        assert state["gear"] == [1.0]
        assert server.stats["identified"] == 1 and server.stats["timeout"] == 0


def test_client_shifts_gears_itself_when_gear_is_none():
    with running_server() as server, ScrClient(*server.address) as client:
        gears = {client.step(CarControl(accel=1.0))["gear"][0] for _ in range(250)}
        assert {1.0, 2.0} <= gears


def test_restart_resets_the_race_and_identifies_again():
    with running_server() as server, ScrClient(*server.address) as client:
        start = client.first_state()
        for _ in range(100):
            moved = client.step(FULL_THROTTLE)
        assert moved["distRaced"][0] > start["distRaced"][0] + 2.0
        restarted = client.restart()
        assert client.race_restarted
        assert restarted["distRaced"] == start["distRaced"] and restarted["curLapTime"] == start["curLapTime"]
        assert server.stats["restart"] == 1 and server.stats["identified"] == 2
        assert client.step(FULL_THROTTLE)["speedX"][0] >= 0.0
        assert not client.race_restarted


def test_step_through_a_restart_identifies_again_by_itself():
    with running_server() as server, ScrClient(*server.address) as client:
        for _ in range(30):
            driven = client.step(FULL_THROTTLE)
        assert driven["distRaced"][0] > 0.0 and not client.race_restarted
        restarted = client.step(CarControl(meta=1))
        assert client.race_restarted and restarted["distRaced"] == [0.0]
        assert server.stats["identified"] == 2


def test_shutdown_at_max_steps_then_serves_the_next_race():
    with running_server(max_steps=5) as server:
        client = client_for(server)
        client.first_state()
        answered = 0
        with pytest.raises(ScrShutdown):
            while True:
                client.step(FULL_THROTTLE)
                answered += 1
        assert answered == 4  # states 0..4 were sent; the 5th answer ended the race
        assert client_for(server).first_state()["distRaced"] == [0.0]


def test_no_reply_reuses_the_previous_action():
    with running_server(timeout_us=20_000) as server, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
        raw.settimeout(5.0)
        raw.sendto(encode_init(SNAKEOIL_ANGLES), server.address)
        assert raw.recv(65536) == b"***identified***\0"
        raw.recv(65536)  # the first state
        raw.sendto(encode_action(FULL_THROTTLE), server.address)  # one answer, then silence
        speeds = [parse_fields(raw.recv(65536))["speedX"][0] for _ in range(40)]
        assert speeds[-1] > speeds[0] + 5.0  # full throttle went on without any further reply
        assert server.stats["timeout"] >= 30


def test_two_servers_on_different_ports_at_once():
    with running_server() as fast_server, running_server() as slow_server:
        assert fast_server.address != slow_server.address
        fast, slow = client_for(fast_server), client_for(slow_server)
        for _ in range(120):
            fast_state = fast.step(CarControl(accel=1.0, gear=1))
            slow_state = slow.step(CarControl(accel=0.3, gear=1))
        assert slow_state["speedX"][0] > 0.0
        assert fast_state["speedX"][0] > slow_state["speedX"][0] + 3.0
        assert fast_server.stats["identified"] == slow_server.stats["identified"] == 1


def test_new_client_can_take_over_mid_race():
    with running_server() as server:
        first = client_for(server)
        first.first_state()
        for _ in range(50):
            driven = first.step(FULL_THROTTLE)
        second = client_for(server)
        assert second.first_state()["distRaced"][0] >= driven["distRaced"][0]  # same race, not restarted
        assert second.step(FULL_THROTTLE)["speedX"][0] > 0.0
        assert second.restart()["distRaced"] == [0.0]  # the restart notice goes to the new client


def test_connect_without_server_names_address_and_fix():
    port = free_udp_port()
    with pytest.raises(ScrTimeout, match=rf"127\.0\.0\.1:{port}.*torcs-scr-server"):
        ScrClient(port=port, timeout=1.5).connect()


def test_client_decodes_vtorcs_img_field():
    """A vtorcs-like peer (raw socket) sends a 64x64 `img` field: a ~45 KB datagram."""
    rgb = np.random.default_rng(0).integers(0, 256, size=(64, 64, 3), dtype=np.uint8)
    img = " ".join(map(str, rgb[::-1].reshape(-1)))  # vtorcs sends the bottom row first
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer:
        peer.bind(("127.0.0.1", 0))

        def vtorcs_once():
            _, client_address = peer.recvfrom(65536)
            peer.sendto(b"***identified***\0", client_address)
            peer.sendto(f"(angle 0.01)(speedX 12)(img {img})\0".encode(), client_address)

        thread = threading.Thread(target=vtorcs_once, daemon=True)
        thread.start()
        with ScrClient(*peer.getsockname(), timeout=5.0) as client:
            state = client.first_state()
        thread.join(timeout=5)
    assert len(img) > 40_000 and state["speedX"] == [12.0]
    np.testing.assert_array_equal(client.image, rgb)


@pytest.mark.parametrize("held", [False, True], ids=["newest", "held"])
def test_client_answers_the_newest_queued_state_or_a_held_action_each_in_turn(held):
    """A server whose reply timeout passed went on without the client: three states are queued."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer:
        peer.bind(("127.0.0.1", 0))
        peer.settimeout(5.0)
        client = ScrClient(*peer.getsockname(), timeout=5.0)
        identify = threading.Thread(target=client.connect, daemon=True)
        identify.start()
        _, address = peer.recvfrom(65536)
        peer.sendto(b"***identified***\0", address)
        identify.join(timeout=5)
        # 9500 rpm in 1st gear: the gearbox shifts up. A tab in the first: its gear is not plainly in the
        # text, so the answer waits for the full conversion (the general parser reads it).
        for distance, rpm, space in ((1, 1000, "\t"), (2, 9500, " "), (3, 1000, " ")):
            peer.sendto(f"(distRaced {distance})(gear{space}1)(rpm {rpm})(speedX 75)\0".encode(), address)
        time.sleep(0.1)  # all three queued
        read = [client.answer_next(CarControl(accel=1.0))["distRaced"][0] for _ in range(2 if held else 0)]
        read.append(client.first_state()["distRaced"][0])
        client.send(FULL_THROTTLE)
        answers = [parse_fields(peer.recv(65536)) for _ in range(3 if held else 1)]
        client.close()
    assert read == ([1.0, 2.0, 3.0] if held else [3.0])
    assert client.stale_states == (0 if held else 2)
    assert [answer["gear"] for answer in answers] == ([[1.0], [2.0], [1.0]] if held else [[1.0]])


GEARBOX_AFTER_CONNECT = """
import threading
from torcs_lerobot.scr import ScrClient, ScrServer
from torcs_lerobot.sim import CarSpawn, Scenario, Simulator
from torcs_lerobot.sim.gearbox import _auto_gear_of
from torcs_lerobot.tracks import load_track
race = Scenario(track="tl-street", ego=CarSpawn(s=20.0, lateral=0.0, speed=0.0), opponents=[], max_time=60.0)
server = ScrServer(Simulator(load_track(race.track)), race, port=0)
threading.Thread(target=server.serve_forever, daemon=True).start()
ScrClient(*server.address, timeout=10.0).connect()
print(len(_auto_gear_of.signatures))
server.shutdown()
"""


def test_client_loads_its_gearbox_before_identifying():
    """Its first call loads compiled code (about 0.5 s): after identifying, a server with a reply timeout
    (real TORCS) would drive on without the client's first answers. A fresh process: here it is loaded."""
    loaded = subprocess.run(
        [sys.executable, "-c", GEARBOX_AFTER_CONNECT], capture_output=True, text=True, timeout=120, env=subprocess_env()
    )
    assert loaded.returncode == 0, loaded.stderr[-2000:]
    assert int(loaded.stdout.split()[-1]) >= 1


def test_console_script_rejects_unknown_task_and_track(capsys):
    with pytest.raises(SystemExit):
        main(["--task", "drift", "--port", "0"])
    error = capsys.readouterr().err
    assert "unknown task 'drift'" in error and "pass_left" in error
    with pytest.raises(SystemExit):
        main(["--task", "lap", "--track", "no-such-track", "--port", "0"])
    assert "no-such-track" in capsys.readouterr().err


# ---- fuzz: hostile datagrams never crash or wedge the server ----

action_names = st.sampled_from(["accel", "brake", "gear", "steer", "clutch", "focus", "meta", "init", "x", ""])
hostile_values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["nan", "-inf", "inf", "1e308", "-1e308", "0x10", "one", "1,5", "", "()", "((", "\0"]),
    st.integers(min_value=-(10**30), max_value=10**30).map(str),
    st.text(max_size=8),
)
hostile_groups = st.builds(
    lambda name, values, close: f"({name} {' '.join(values)}{close}",
    action_names,
    st.lists(hostile_values, max_size=4),
    st.sampled_from([")", "", "))", "( "]),
)
hostile_datagram = st.one_of(
    st.binary(max_size=300),
    st.lists(hostile_groups, max_size=8).map(lambda groups: "".join(groups).encode("utf-8", "surrogatepass")),
    st.integers(min_value=9_000, max_value=60_000).map(lambda n: b"(accel 1)" * (n // 9)),  # huge
    st.sampled_from([b"", b"\0", b"(meta", b"(accel 1)(steer", b"(steer nan)(accel inf)", b"(gear 1e400)"]),
).filter(lambda data: not data.startswith(b"SCR"))  # an SCR datagram is a (legal) take-over, tested above


def received_within(sock: socket.socket, seconds: float) -> list[bytes]:
    """Every datagram the server sent to `sock` in the next `seconds` (it keeps sending states on timeouts)."""
    received = []
    deadline = time.monotonic() + seconds
    while (remaining := deadline - time.monotonic()) > 0:
        sock.settimeout(remaining)
        try:
            received.append(sock.recv(65536))
        except TimeoutError:
            break
    return received


def flood_then_take_over(address: tuple[str, int], batch: list[bytes]) -> None:
    """A client floods the server with hostile datagrams between its real answers, a stranger floods
    it too; the server must keep sending well-formed messages, and a new client take over and drive."""
    with (
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as driver,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as stranger,
    ):
        driver.settimeout(5.0)
        driver.sendto(encode_init(SNAKEOIL_ANGLES), address)
        assert driver.recv(65536) == b"***identified***\0"
        for data in batch:
            stranger.sendto(data, address)
            driver.sendto(data, address)
        driver.sendto(encode_action(FULL_THROTTLE), address)
        for message in received_within(driver, 0.2):
            assert message in CONTROL_MESSAGES or list(parse_fields(message)) == [*SCR_ORDER, "poses", "raceTime"]
    with ScrClient(*address) as client:
        start = client.first_state()
        for _ in range(10):
            state = client.step(FULL_THROTTLE)
        assert state["curLapTime"][0] > start["curLapTime"][0]


def test_fuzz_hostile_datagrams_never_crash_or_wedge_the_server():
    with running_server(timeout_us=30_000) as server:

        @settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.data_too_large])
        @given(batch=st.lists(hostile_datagram, min_size=40, max_size=80))
        def hostile_batches_are_survived(batch):
            flood_then_take_over(server.address, batch)

        hostile_batches_are_survived()  # thousands of datagrams in all
        # Loopback UDP drops part of a flood when the receive buffer fills (how much depends on the
        # machine), so the counts prove only that each kind of hostile datagram reached the server.
        stats = server.stats
        assert stats["foreign_sender"] > 0 and stats["oversized"] > 0 and stats["no_action_fields"] > 0
        with ScrClient(*server.address) as client:
            start = client.first_state()
            for _ in range(100):
                state = client.step(FULL_THROTTLE)
            assert state["speedX"][0] > 10.0 and state["distRaced"][0] > start["distRaced"][0]
            assert client.restart()["distRaced"][0] < state["distRaced"][0]


def test_race_ends_when_damage_passes_ten_thousand_as_in_torcs():
    crash = Scenario(track="tl-street", ego=CarSpawn(s=20.0, lateral=0.0, speed=30.0), damage_factor=3.0)
    server = ScrServer(Simulator(load_track(crash.track)), crash, port=0)
    thread = threading.Thread(target=server.serve_race, daemon=True)
    thread.start()
    client = client_for(server)
    damage = client.first_state()["damage"][0]
    with pytest.raises(ScrShutdown):
        for _ in range(3000):  # 60 s of full lock into the barrier, well inside the race's 120 s
            damage = client.step(CarControl(steer=1.0, accel=1.0, gear=1))["damage"][0]
    thread.join(timeout=5)
    server.close()
    assert 0 < damage <= 10_000 < server.simulator.sensors().damage  # the last state sent, then the car was out
    assert server.stats["eliminated"] == 1 and server.simulator.time < crash.max_time
