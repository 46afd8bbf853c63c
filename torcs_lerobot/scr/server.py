"""The embedded simulator as an SCR server, so SCR clients (SnakeOil, gym_torcs, ours) can drive it.

It follows the original `scr_server` driver: block until an `SCR...` identification, use the
client's 19 rangefinder angles, then per control step send the state and wait up to `timeout_us`
for one reply, reusing the previous action when none comes. `meta 1` restarts the race (the client
identifies again); the end of the race sends `***shutdown***`.

Departures, all invisible to a well-behaved client: malformed datagrams are ignored (counted per
kind and logged once per kind) instead of being read as all-default actions; replies that arrived
after their step's timeout are read before the next state is sent, so one slow answer does not
leave the client one step behind for the rest of the race; and an identification during a race
hands the race over to its sender (a client process that restarted can carry on).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import socket
import threading
import time
from collections import Counter

from torcs_lerobot.scr.codec import (
    FALLBACK_ANGLES,
    IDENTIFIED,
    RESTART,
    SHUTDOWN,
    encode_fields,
    is_identification,
    parse_init,
    read_action,
)
from torcs_lerobot.sim import CarControl, Scenario, ScrSensors, Simulator
from torcs_lerobot.tasks import make_scenario
from torcs_lerobot.tracks import load_track

logger = logging.getLogger(__name__)

DEFAULT_TIMEOUT_US = 10_000  # the original UDP_TIMEOUT (vtorcs uses 100,000)
MAX_DATAGRAM_BYTES = 8192  # an action or init is about 100 bytes; anything far larger is hostile
RECEIVE_BUFFER_BYTES = 1 << 16
POLL_INTERVAL_S = 0.2  # how often a blocked server checks for shutdown()
MAX_DAMAGE = 10_000  # TORCS eliminates a car whose damage passes this, which ends the race for its SCR client

Address = tuple[str, int]


@dataclasses.dataclass
class _Identification:
    sender: Address
    angles: list[float]


@dataclasses.dataclass
class _Reply:
    control: CarControl


class ScrServer:
    """Serves one SCR client at a time on `host:port` (port 0: an ephemeral port, see `address`)."""

    def __init__(
        self,
        simulator: Simulator,
        scenario: Scenario,
        host: str = "127.0.0.1",
        port: int = 3001,
        *,
        seed: int | None = None,
        timeout_us: int = DEFAULT_TIMEOUT_US,
        max_steps: int | None = None,
    ):
        if timeout_us <= 0:
            raise ValueError(f"timeout_us={timeout_us}: must be a positive number of microseconds (default 10000)")
        self.simulator = simulator
        self.scenario = scenario
        self.seed = seed
        self.timeout_s = timeout_us * 1e-6
        self.max_steps = max_steps
        self.stats: Counter[str] = Counter()  # ignored datagrams, timeouts, restarts... by kind
        self._logged_kinds: set[str] = set()
        self._client: Address | None = None  # the identified client's address
        self._stop = threading.Event()
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.bind((host, port))
        except OSError as error:
            self._socket.close()
            raise OSError(f"cannot bind the SCR server to {host}:{port} ({error}): pick a free --port") from error
        self.address: Address = self._socket.getsockname()

    def serve_forever(self) -> None:
        """Serve race after race until shutdown()."""
        try:
            while not self._stop.is_set():
                self.serve_race()
        finally:
            self.close()

    def serve_race(self) -> None:
        """One race: identification, control steps (restarts included), `***shutdown***` at its end."""
        self._reset()
        while self._wait_for_identification():
            if not self._race():
                self._send(SHUTDOWN)
                if not self._stop.is_set():
                    message = f"race over after {self.simulator.time:.2f} s: sent {SHUTDOWN}"
                    self._note("race_end", message, logging.INFO)
                return
            self._send(RESTART)
            self._note("restart", f"client {self._client} asked for a restart: sent {RESTART}", logging.INFO)
            self._reset()

    def shutdown(self) -> None:
        """Stop serving (thread-safe); serve_forever() returns within about POLL_INTERVAL_S."""
        self._stop.set()

    def close(self) -> None:
        self._socket.close()

    def _reset(self) -> None:
        self.simulator.reset(self.scenario, seed=self.seed)

    def _race(self) -> bool:
        """Control steps until the race ends (False) or the client asks for a restart (True)."""
        action = CarControl(gear=1, focus=0)
        steps = 0
        while not self._stop.is_set():
            if self.simulator.time >= self.scenario.max_time or steps == self.max_steps:
                return False
            sensors = self.simulator.sensors()
            if sensors.damage > MAX_DAMAGE:
                message = f"damage {sensors.damage:.0f} passed {MAX_DAMAGE}: the car is out"
                self._note("eliminated", message, logging.INFO)
                return False
            action = self._read_pending(action)
            if action.meta == 1:
                return True
            self._send(self._state_message(sensors))
            reply = self._wait_for_reply()
            if self._stop.is_set():
                break
            if reply is None:
                self._note("timeout", "Timeout for client answer: reusing the previous action")
            else:
                action = reply
            if action.meta == 1:
                return True
            self.simulator.step(action)
            steps += 1
        return False

    def _state_message(self, sensors: ScrSensors | None = None) -> bytes:
        fields = (sensors or self.simulator.sensors()).as_message_fields()
        fields["poses"] = self.simulator.car_poses().ravel().tolist()
        fields["raceTime"] = [self.simulator.time]  # as our TORCS robot: lets clients skip states safely
        return encode_fields(fields)

    def _wait_for_reply(self) -> CarControl | None:
        """The client's one answer to the state just sent, or None after the timeout."""
        deadline = time.monotonic() + self.timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            received = self._receive(remaining)
            if received is None:
                continue
            message = self._classify(*received)
            if isinstance(message, _Identification):
                self._identify(message)
                self._send(self._state_message())  # the new client's first state
                deadline = time.monotonic() + self.timeout_s
            elif isinstance(message, _Reply):
                return message.control
        return None

    def _read_pending(self, action: CarControl) -> CarControl:
        """Handle what is already queued without waiting: a new client identifying, or replies that
        came after their step's timeout (the latest becomes the action to go on with)."""
        while (received := self._receive(0.0)) is not None:
            message = self._classify(*received)
            if isinstance(message, _Identification):
                self._identify(message)
            elif isinstance(message, _Reply):
                self._note("late_reply", "read a reply that came after its step's timeout")
                action = message.control
        return action

    def _wait_for_identification(self) -> bool:
        """Block until an `SCR...` datagram (False if shutdown() was called meanwhile)."""
        self._client = None
        logger.info("SCR server on %s:%d waiting for a client to identify", *self.address)
        while not self._stop.is_set():
            received = self._receive(POLL_INTERVAL_S)
            if received is None:
                continue
            message = self._classify(*received)
            if isinstance(message, _Identification):
                self._identify(message)
                while self._receive(0.0) is not None:  # inits the client resent while we were busy
                    self.stats["discarded_duplicate"] += 1
                return True
            if message is not None:
                self._note("before_identification", "ignored an action: no client has identified yet")
        return False

    def _identify(self, identification: _Identification) -> None:
        try:
            self.simulator.set_track_sensor_angles(identification.angles)
        except ValueError as error:  # angles the simulator cannot use: the protocol's fallback
            self._note("bad_init_angles", f"unusable init angles ({error}): using -90 + 10*i")
            self.simulator.set_track_sensor_angles(FALLBACK_ANGLES)
        self._client = identification.sender
        self._send(IDENTIFIED)
        self.stats["identified"] += 1
        logger.info("SCR client %s identified", identification.sender)

    def _classify(self, data: bytes, sender: Address) -> _Identification | _Reply | None:
        """What a datagram is for us; None (counted and logged) when it must be ignored."""
        if len(data) > MAX_DATAGRAM_BYTES:
            self._note("oversized", f"ignored a {len(data)}-byte datagram from {sender} (limit {MAX_DATAGRAM_BYTES})")
            return None
        if is_identification(data):
            return _Identification(sender, parse_init(data))
        if self._client is not None and sender != self._client:
            message = f"ignored a datagram from {sender}, not from the identified client {self._client}"
            self._note("foreign_sender", message)
            return None
        reading = read_action(data)
        for problem in sorted(reading.problems):
            self._note(problem, f"datagram from {sender} had {problem.replace('_', ' ')}: {data[:80]!r}")
        return _Reply(reading.control) if reading.control is not None else None

    def _receive(self, timeout: float) -> tuple[bytes, Address] | None:
        try:
            if timeout <= 0:
                self._socket.setblocking(False)
            else:
                self._socket.settimeout(timeout)
            return self._socket.recvfrom(RECEIVE_BUFFER_BYTES)
        except (BlockingIOError, TimeoutError):
            return None
        except OSError as error:  # e.g. an ICMP error for an earlier send: never fatal for the server
            if self._stop.is_set():
                return None
            self._note("socket_error", f"receive failed: {error}")
            return None

    def _send(self, message: str | bytes) -> None:
        """To the identified client; a C string, like every message of the original server."""
        data = message if isinstance(message, bytes) else (message + "\0").encode("ascii")
        try:
            self._socket.sendto(data, self._client)
        except OSError as error:
            self._note("socket_error", f"send to {self._client} failed: {error}")

    def _note(self, kind: str, message: str, level: int = logging.WARNING) -> None:
        """Count an event and log it the first time its kind occurs."""
        self.stats[kind] += 1
        if kind not in self._logged_kinds:
            self._logged_kinds.add(kind)
            logger.log(level, "%s (further ones are only counted in ScrServer.stats[%r])", message, kind)


def build_server(
    task: str, *, track: str | None, seed: int, host: str, port: int, timeout_us: int, max_steps: int | None
) -> ScrServer:
    """A server for one task's scenario (optionally on another track); ValueError on unknown names."""
    scenario = make_scenario(task, seed)
    if track is not None:
        scenario = dataclasses.replace(scenario, track=track)
    simulator = Simulator(load_track(scenario.track))
    return ScrServer(simulator, scenario, host, port, seed=seed, timeout_us=timeout_us, max_steps=max_steps)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="torcs-scr-server", description=__doc__.split("\n\n")[0])
    parser.add_argument("--port", type=int, default=3001, help="UDP port (TORCS's scr_server uses 3001..3010)")
    parser.add_argument("--host", default="127.0.0.1", help="address to bind; 0.0.0.0 exposes it to the network")
    parser.add_argument("--task", default="lap", help="scenario (torcs_lerobot.tasks.TASKS)")
    parser.add_argument("--track", default=None, help="track instead of the task's (e.g. tl-street, road/brondehach)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout-us", type=int, default=DEFAULT_TIMEOUT_US, help="wait for each client reply (us)")
    parser.add_argument("--max-steps", type=int, default=None, help="end each race after this many control steps")
    parser.add_argument("--once", action="store_true", help="exit after the first race instead of serving the next")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        server = build_server(
            args.task,
            track=args.track,
            seed=args.seed,
            host=args.host,
            port=args.port,
            timeout_us=args.timeout_us,
            max_steps=args.max_steps,
        )
    except (ValueError, OSError) as error:
        parser.error(str(error))
    try:
        if args.once:
            server.serve_race()
            server.close()
        else:
            server.serve_forever()
    except KeyboardInterrupt:
        server.close()


if __name__ == "__main__":
    main()
