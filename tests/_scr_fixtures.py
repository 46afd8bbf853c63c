"""Shared helpers for tests that drive a real `torcs-scr-server` subprocess (or real TORCS) on 127.0.0.1."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
from collections.abc import Iterator

# The fields of an SCR state message in the order SCR sends them: what the server and the sensors are checked against.
SCR_ORDER = [
    "angle",
    "curLapTime",
    "damage",
    "distFromStart",
    "distRaced",
    "fuel",
    "gear",
    "lastLapTime",
    "opponents",
    "racePos",
    "rpm",
    "speedX",
    "speedY",
    "speedZ",
    "track",
    "trackPos",
    "wheelSpinVel",
    "z",
    "focus",
]


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextlib.contextmanager
def scr_server(task: str, seed: int | None = None, timeout_us: int | None = None) -> Iterator[int]:
    """Run `torcs-scr-server` for `task` on a free port; yields the port and stops the server after."""
    port = free_udp_port()
    command = [sys.executable, "-m", "torcs_lerobot.scr.server", "--port", str(port), "--task", task]
    if seed is not None:
        command += ["--seed", str(seed)]
    if timeout_us is not None:
        command += ["--timeout-us", str(timeout_us)]
    server = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        yield port
    finally:
        server.terminate()
        try:
            server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()


def process_alive(pid: int) -> bool:
    """Whether process `pid` still runs (a zombie that only waits to be reaped counts as gone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as stat:
        return stat.read().split()[2] != "Z"


def drive_until_shutdown(port: int, steps: int = 1000) -> None:
    """Drive full throttle in first gear over SCR until the server ends the race with ***shutdown***
    (fails the test if it has not within `steps` control steps)."""
    import pytest

    from torcs_lerobot.scr.client import ScrClient, ScrShutdown
    from torcs_lerobot.sim import CarControl

    client = ScrClient(port=port, timeout=10.0)
    client.connect()
    with pytest.raises(ScrShutdown):
        for _ in range(steps):
            client.step(CarControl(accel=1.0, gear=1))
    client.close()
