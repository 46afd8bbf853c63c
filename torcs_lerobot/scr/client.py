"""UDP client for SCR servers: patched TORCS (`scr_server`), vtorcs (gym_torcs) and ours.

The protocol is lock-step: after identifying, the server sends one state per control step and reads
at most one reply to it, so the client answers every state exactly once. A server restarting the
race (`***restart***`) expects a fresh identification; `***shutdown***` ends the session.
"""

from __future__ import annotations

import contextlib
import socket
import struct
import time
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from torcs_lerobot.scr.codec import (
    IDENTIFIED,
    RESTART,
    SHUTDOWN,
    decode_image,
    encode_action,
    encode_init,
    first_numbers,
    message_text,
    read_state,
)
from torcs_lerobot.sim import SNAKEOIL_ANGLES, CarControl, automatic_gear

RESEND_INTERVAL_S = 1.0  # identification resend period, as SnakeOil and the SCR C++ client do
REFUSED_RETRY_S = 0.02  # resend this soon when the port answered "unreachable" (nobody bound yet)
RECEIVE_BUFFER_BYTES = 1 << 16  # one UDP datagram at most: vtorcs's `img` field is 40-50 KB
GEARBOX_FIELDS = ("gear", "rpm", "speedX")  # what the automatic gearbox reads of a state


def shift(gear: float, rpm: float, speed_x: float) -> int:
    """Our automatic gearbox on a state's `gear`, `rpm` (10x rad/s in SCR) and `speedX` (km/h) fields
    (SCR servers have none)."""
    return automatic_gear(int(gear), rpm / 10.0, speed_x / 3.6)


class ScrError(RuntimeError):
    """Base class of the client's errors."""


class ScrShutdown(ScrError):
    """The server ended the session (`***shutdown***`: end of race, or TORCS quit)."""


class ScrTimeout(ScrError, TimeoutError):
    """The server did not answer in time."""


class ScrClient:
    """One SCR driver connection.

    Usage: `client.connect()`, `state = client.first_state()`, then `state = client.step(control)`
    once per control step. States are `{field: [values]}` mappings as sent (each field's numbers are
    converted when first read: `codec.read_state`); `client.image` holds the decoded
    vtorcs `img` field when the server sends one. `timeout` (s) bounds the identification and the
    wait for each state.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 3001,
        track_angles: Sequence[float] = SNAKEOIL_ANGLES,
        timeout: float = 10.0,
        bot_id: str = "SCR",
    ):
        self.host = host
        self.port = port
        self.timeout = timeout
        self.init_message = encode_init(list(track_angles), bot_id)
        self.image: np.ndarray | None = None
        self.race_restarted = False  # True when the last state returned is the first of a restarted race
        self._socket: socket.socket | None = None
        self._kernel_timeout = 0.0
        self._state: Mapping[str, list[float]] | None = None  # the received state not answered yet
        self.stale_states = 0  # states skipped because a newer one was already queued
        self._refused = False  # the last receive saw "port unreachable"
        self._last_command: tuple | None = None  # the last action sent, as CarControl's fields, and its bytes
        self._last_action = b""

    def __enter__(self) -> ScrClient:
        self.connect()
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    @property
    def address(self) -> str:
        return f"{self.host}:{self.port}"

    def connect(self) -> None:
        """Identify, resending about once a second until `***identified***` or `timeout` seconds.

        The automatic gearbox is loaded first: its first call loads compiled code (about 0.5 s), and
        once identified, a server with a reply timeout (real TORCS) drives on without a late client."""
        shift(1, 0.0, 0.0)
        if self._socket is None:
            self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * RECEIVE_BUFFER_BYTES)
            self._socket.connect((self.host, self.port))  # only the server's datagrams get through
            self._socket.settimeout(None)  # blocking whatever socket.setdefaulttimeout says: see _receive_text
            self._kernel_timeout = 0.0  # the socket's SO_RCVTIMEO: none yet
        self._state = None
        deadline = time.monotonic() + self.timeout
        while True:
            self._send(self.init_message)
            resend_at = min(time.monotonic() + RESEND_INTERVAL_S, deadline)
            self._refused = False
            while (remaining := resend_at - time.monotonic()) > 0 and not self._refused:
                text = self._receive_text(remaining)
                if text is None:
                    continue
                if text.startswith(IDENTIFIED):
                    return
                if text.startswith(SHUTDOWN):
                    raise ScrShutdown(f"SCR server {self.address} shut down during identification")
                # anything else (a state of a race we are not part of, a restart notice): keep trying
            if time.monotonic() >= deadline:
                raise ScrTimeout(
                    f"no SCR server answered at {self.address} within {self.timeout:g} s: start one "
                    f"(`torcs-scr-server --port {self.port}`, or TORCS racing an scr_server driver on that "
                    "port; gym_torcs's vtorcs uses 3101), or pass the right host/port"
                )

    def first_state(self) -> Mapping[str, list[float]]:
        """The state to answer next (the first one after identifying)."""
        if self._state is None:
            self._state = self._receive_state()
        return self._state

    def step(self, control: CarControl) -> Mapping[str, list[float]]:
        """Answer the current state with `control` and return the next state.

        `gear=None` picks the gear with our automatic gearbox from the current state (SCR servers
        have none). If the server restarts the race meanwhile, the client identifies again and
        returns the new race's first state with `race_restarted` set. Raises ScrShutdown at the end
        of the race."""
        self.send(control)
        return self.first_state()

    def send(self, control: CarControl) -> None:
        """Answer the current state with `control` without waiting for the next one (`step` without its
        receive; `first_state` then waits for it): work done in between overlaps the server's step."""
        state = self.first_state()
        self._answer(control, (state[name][0] for name in GEARBOX_FIELDS))

    def answer_next(self, control: CarControl) -> Mapping[str, list[float]]:
        """Answer the next state with `control` and return that state: what a held action does with
        the states in between (`ScrBackend.hold`). The oldest queued state is taken (no drain: the same
        command answers each in turn), and the answer goes out before the state is converted, the
        gearbox reading its three fields straight from the text, so that the conversion overlaps the
        server's next step."""
        if self._state is not None:  # already taken by `first_state`
            state = self._state
            self.send(control)
            return state
        return self._receive_state(answer=control)

    def _answer(self, control: CarControl, gearbox_inputs: Iterable[float]) -> None:
        """Send `control`; without a gear of its own, the gearbox picks one from `gearbox_inputs`
        (the state's GEARBOX_FIELDS, read only then)."""
        gear = shift(*gearbox_inputs) if control.gear is None else control.gear
        command = (control.steer, control.accel, control.brake, gear, control.clutch, control.focus, control.meta)
        if command != self._last_command:  # a 10 Hz env holds one command for 5 steps: encode it once
            steer, accel, brake, gear, clutch, focus, meta = command
            self._last_action = encode_action(CarControl(steer, accel, brake, gear, clutch, focus, meta))
            self._last_command = command
        self._send(self._last_action)
        self._state = None
        self.race_restarted = False

    def restart(self) -> Mapping[str, list[float]]:
        """Ask for a race restart (`meta 1`), identify again and return the new race's first state.

        The identification goes out right behind `meta 1` instead of waiting for `***restart***`:
        a client whose socket overflowed with states while it was busy may never see that notice,
        and a server waiting for identification ignores actions."""
        self.first_state()  # the state that `meta 1` answers
        self._send(encode_action(CarControl(meta=1)))
        self.connect()
        self.race_restarted = True
        return self.first_state()

    def close(self) -> None:
        if self._socket is not None:
            self._socket.close()
            self._socket = None
        self._state = None

    def _receive_state(self, answer: CarControl | None = None) -> Mapping[str, list[float]]:
        """The newest state message; handles restarts (identify again) and shutdown. With `answer`,
        the oldest queued state instead, answered with it (`answer_next`).

        A server with a reply timeout (the original's 10 ms) goes on without a slow client, so
        several states can be queued: answering the oldest would keep the client behind for the
        rest of the race, so the queue is drained and only the newest state is answered
        (`stale_states` counts the skipped ones)."""
        deadline = time.monotonic() + self.timeout
        state: Mapping[str, list[float]] | None = None
        while True:
            remaining = deadline - time.monotonic()
            if state is None and remaining <= 0:
                raise ScrTimeout(
                    f"SCR server {self.address} sent no state for {self.timeout:g} s: is the race paused or "
                    "over? Raise `timeout` for slow servers (real TORCS loading a race)"
                )
            text = self._receive_text(0.0 if state is not None else remaining)
            if text is None:
                if state is not None:
                    return state  # nothing newer queued
                continue  # a refused send: wait on
            if text.startswith(IDENTIFIED):
                continue  # a late duplicate of the handshake
            if text.startswith(SHUTDOWN):
                raise ScrShutdown(f"SCR server {self.address} ended the race (***shutdown***)")
            if text.startswith(RESTART):
                self.connect()
                self.race_restarted = True
                state = None
                deadline = time.monotonic() + self.timeout
                continue
            if answer is not None and (inputs := first_numbers(text, GEARBOX_FIELDS)) is not None:
                self._answer(answer, inputs)
                return self._converted(text)  # after the answer: while the server steps
            parsed = self._converted(text)
            if parsed:
                if state is not None:
                    self.stale_states += 1
                state = parsed
                if answer is not None:  # a state whose gearbox fields are not plainly in its text
                    self._state = state
                    self.send(answer)
                    return state

    def _converted(self, text: str) -> Mapping[str, list[float]]:
        """`read_state`; a state's vtorcs camera frame (its `img` field) goes to `image`."""
        state = read_state(text)
        if state:
            self.image = decode_image(state["img"]) if "img" in state else None
        return state

    def _send(self, message: bytes) -> None:
        # An ICMP "port unreachable" from an earlier send: nobody listens yet, retry later.
        with contextlib.suppress(ConnectionRefusedError):
            self._require_socket().send(message)

    def _receive_text(self, timeout: float) -> str | None:
        """One datagram as text, or None on timeout or when nothing listens on the port.
        `timeout` 0 only takes what is already queued.

        The socket stays blocking and the kernel times the wait (SO_RCVTIMEO, changed only when
        the wait asked for is much shorter or longer than the one set): one system call per
        receive. A Python socket timeout costs a poll() before each receive and a mode switch
        each time it changes, three more calls per control step with the drain of `_receive_state`."""
        sock = self._require_socket()
        try:
            if timeout > 0:
                if not 0.9 * self._kernel_timeout <= timeout <= 1.5 * self._kernel_timeout:
                    seconds, micros = divmod(max(1, round(timeout * 1e6)), 1_000_000)
                    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("ll", seconds, micros))
                    self._kernel_timeout = timeout
                data = sock.recv(RECEIVE_BUFFER_BYTES)
            else:
                data = sock.recv(RECEIVE_BUFFER_BYTES, socket.MSG_DONTWAIT)
        except (TimeoutError, BlockingIOError):
            return None
        except ConnectionRefusedError:
            # the port is closed (not bound yet, or a server restarting): resend soon, not in a second
            self._refused = True
            time.sleep(min(timeout, REFUSED_RETRY_S))
            return None
        return message_text(data)

    def _require_socket(self) -> socket.socket:
        if self._socket is None:
            raise ScrError(f"SCR client for {self.address} is not connected: call connect() first")
        return self._socket
