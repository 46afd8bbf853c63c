"""SCR throughput: what our client costs on top of the server, measured against a bare UDP loop.

The server is `torcs-scr-server` in its own process (as TORCS is), so the client's and the server's
work do not share one interpreter. Each measurement drives a fresh race of the `lap` task for the
same number of control steps at a gentle fixed throttle that keeps the car on the track throughout,
so every loop makes the server do about the same work:
- bare: a socket sending one fixed action string per state, reading nothing (the server's own rate);
- client: `ScrClient.step` (parses every state, encodes every action);
- env 50 Hz / 10 Hz: `TorcsEnv(backend="scr")` state only with 1 / 5 control steps per env step
  (client, sensor vector, poses, events, the env's checks), counted in control steps.
Each round runs every loop once, the bare loop first; a loop's ratio in a round is against that
round's bare loop, and the median over the rounds is the one with the target, as a shared machine's
slow spells then spoil a round, not the result (the best rate of each kind over the rounds is kept
beside it, as reported before). With real TORCS built (`make torcs`) the same loops run against
stock TORCS and our robot (one fresh headless race each). Targets: the client and the 10 Hz env
>= 0.7x the bare loop on each server; the 50 Hz env is reported beside them.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator

import numpy as np

from torcs_lerobot.envs.torcs_env import TorcsEnv
from torcs_lerobot.scr import ScrClient
from torcs_lerobot.scr.codec import encode_action, encode_fields, encode_init, parse_fields
from torcs_lerobot.sim import SNAKEOIL_ANGLES, CarControl, Simulator
from torcs_lerobot.tasks import make_scenario
from torcs_lerobot.torcs import TorcsInstance, race_for_scenario, race_track, torcs_missing_reason
from torcs_lerobot.tracks import load_track

TASK = "lap"
STEPS = 3000  # control steps per measurement (60 s of race time)
ROUNDS = 5
TARGET_RATIO = 0.7
TARGETED = ("scr_client_vs_bare", "env_10hz_vs_bare")  # the ratios with a target
TARGET_CODEC_MESSAGES_PER_S = 5000  # encode + parse of a state message
CONTROL = CarControl(accel=0.1, gear=1)  # on track for 3000+ steps (the env's automatic gearbox too)
ACTION = np.array([0.0, 0.1, 0.0], dtype=np.float32)  # the same command through the env


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextlib.contextmanager
def _embedded_server() -> Iterator[int]:
    """A fresh `torcs-scr-server` race in its own process; yields its port."""
    port = _free_udp_port()
    command = [
        sys.executable,
        "-m",
        "torcs_lerobot.scr.server",
        "--port",
        str(port),
        "--task",
        TASK,
        "--timeout-us",
        "1000000",
        "--once",
    ]
    server = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        yield port
    finally:
        server.terminate()
        server.wait(timeout=10)


@contextlib.contextmanager
def _torcs_robot() -> Iterator[int]:
    """Stock TORCS racing the same scenario with our SCR robot (headless); yields the robot's port."""
    scenario = make_scenario(TASK, 0)
    track = load_track(scenario.track)
    with TorcsInstance() as instance:
        instance.launch(race_for_scenario(scenario, race_track(scenario.track), track.length, track.width))
        yield instance.port


def _bare(port: int, steps: int) -> float:
    """Control steps/s of a bare UDP loop: one fixed action string per state, no parsing."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.connect(("127.0.0.1", port))
        sock.settimeout(30.0)
        while True:  # the server process may not be bound yet
            sock.send(encode_init(list(SNAKEOIL_ANGLES)))
            with contextlib.suppress(ConnectionRefusedError, TimeoutError):
                sock.settimeout(1.0)
                if sock.recv(1 << 16).startswith(b"***identified***"):
                    break
        sock.settimeout(30.0)
        sock.recv(1 << 16)  # the first state
        action = encode_action(CONTROL)
        started = time.perf_counter()
        for _ in range(steps):
            sock.send(action)
            sock.recv(1 << 16)
        return steps / (time.perf_counter() - started)


def _client(port: int, steps: int) -> float:
    with ScrClient(port=port, timeout=30.0) as client:
        client.first_state()
        started = time.perf_counter()
        for _ in range(steps):
            client.step(CONTROL)
        return steps / (time.perf_counter() - started)


def _env(control_steps_per_step: int) -> Callable[[int, int], float]:
    def measure(port: int, steps: int) -> float:
        env = TorcsEnv(
            task=TASK,
            backend="scr",
            observe_image=False,
            render_mode=None,
            control_steps_per_step=control_steps_per_step,
            backend_kwargs={"port": port, "timeout": 30.0},
        )
        env.reset(seed=0)
        env_steps = steps // control_steps_per_step
        started = time.perf_counter()
        for _ in range(env_steps):
            env.step(ACTION)
        elapsed = time.perf_counter() - started
        env.close()
        return env_steps * control_steps_per_step / elapsed

    return measure


def _rates(server: Callable[[], contextlib.AbstractContextManager[int]], steps: int) -> list[dict[str, float]]:
    """Control steps/s of each loop in each round, each loop on a fresh race, the bare loop first."""
    loops = {"bare_udp": _bare, "scr_client": _client, "env_50hz": _env(1), "env_10hz": _env(5)}
    rounds = []
    for _ in range(ROUNDS):
        rates = {}
        for name, loop in loops.items():
            with server() as port:
                rates[name] = loop(port, steps)
        rounds.append(rates)
    return rounds


def _summary(rounds: list[dict[str, float]]) -> dict:
    loops = [name for name in rounds[0] if name != "bare_udp"]
    per_round = {f"{name}_vs_bare": [round(rates[name] / rates["bare_udp"], 3) for rates in rounds] for name in loops}
    ratios = {key: float(np.median(values)) for key, values in per_round.items()}
    best = {name: max(rates[name] for rates in rounds) for name in rounds[0]}
    return {
        "control_steps_per_s": {name: round(rate, 1) for name, rate in best.items()},  # the best of each kind
        "ratios": ratios,  # the median over the rounds of each round's ratio
        "ratios_per_round": per_round,
        "ratios_of_best_rates": {f"{name}_vs_bare": round(best[name] / best["bare_udp"], 3) for name in loops},
        "meets_target": min(ratios[name] for name in TARGETED) >= TARGET_RATIO,
    }


def _codec_messages_per_s() -> float:
    scenario = make_scenario("pass_left", seed=0)
    simulator = Simulator(load_track(scenario.track))
    simulator.reset(scenario, seed=0)
    fields = simulator.sensors().as_message_fields()
    fields["poses"] = simulator.car_poses().ravel().tolist()
    count = 3000
    start = time.perf_counter()
    for _ in range(count):
        parse_fields(encode_fields(fields))
    return count / (time.perf_counter() - start)


def _torcs() -> dict:
    """The same loops against real TORCS, when it is built; never fails the other numbers."""
    missing = torcs_missing_reason()
    if missing:
        return {"skipped": missing}
    try:
        return _summary(_rates(_torcs_robot, STEPS))
    except Exception as error:  # TORCS is a separate install: report what broke, keep the rest
        return {"error": f"{type(error).__name__}: {error}"}


def run() -> dict:
    embedded = _summary(_rates(_embedded_server, STEPS))
    torcs = _torcs()
    codec = _codec_messages_per_s()
    result = {
        "embedded_server": embedded,
        "torcs_robot": torcs,
        "codec_encode_parse_per_s": round(codec, 1),
        "targets": {"ratio_vs_bare_udp": TARGET_RATIO, "codec_encode_parse_per_s": TARGET_CODEC_MESSAGES_PER_S},
    }
    result["meets_targets"] = (
        embedded["meets_target"] and torcs.get("meets_target", True) and codec >= TARGET_CODEC_MESSAGES_PER_S
    )
    result["load_average_1min_at_end"] = round(os.getloadavg()[0], 2)
    result["how"] = __doc__.split("\n\n", 1)[1].replace("\n", " ")
    return result


if __name__ == "__main__":
    print(run())
