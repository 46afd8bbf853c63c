"""A private virtual X display (Xvfb, Mesa's software OpenGL) for TORCS's GUI mode.

Each camera-mode `TorcsInstance` gets its own display: Xvfb picks a free display number itself
(`-displayfd`), so instances never collide. Xvfb gets SIGKILL through PR_SET_PDEATHSIG when the
thread that started it ends (the instance's supervisor thread, or the whole Python process).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import select
import shutil
import signal
import subprocess
import tempfile

PR_SET_PDEATHSIG = 1
XVFB_FIX = "install Xvfb and Mesa's software OpenGL: `sudo apt-get install xvfb libgl1-mesa-dri` (or `sudo make torcs`)"


class DisplayError(RuntimeError):
    """Xvfb is missing or did not start."""


def die_with_parent() -> None:
    """preexec_fn: SIGKILL this child when the thread that started it goes away."""
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def xvfb_missing_reason() -> str | None:
    """None when Xvfb can run here, else why not (for pytest skips)."""
    return None if shutil.which("Xvfb") else f"Xvfb is not installed: {XVFB_FIX}"


class VirtualDisplay:
    """`Xvfb :N` with one screen of `width` x `height` x 24 bits; `name` is the DISPLAY value."""

    def __init__(self, width: int, height: int, start_timeout: float = 10.0) -> None:
        if shutil.which("Xvfb") is None:
            raise DisplayError(f"Xvfb is not installed: {XVFB_FIX}")
        read_end, write_end = os.pipe()
        # Xvfb's messages: a file never blocks it as a full pipe would; closed with the display
        self._log = tempfile.TemporaryFile()  # noqa: SIM115
        try:
            self.process = subprocess.Popen(
                ["Xvfb", "-displayfd", str(write_end), "-screen", "0", f"{width}x{height}x24", "-nolisten", "tcp",
                 "-noreset"],
                pass_fds=(write_end,), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=self._log,
                preexec_fn=die_with_parent, start_new_session=True,
            )
            os.close(write_end)
            write_end = -1
            number = self._read_display_number(read_end, start_timeout)
        finally:
            os.close(read_end)
            if write_end >= 0:
                os.close(write_end)
        self.name = f":{number}"

    def _read_display_number(self, fd: int, timeout: float) -> int:
        """Xvfb writes its display number and a newline to the -displayfd pipe once it accepts clients."""
        text = b""
        while not text.endswith(b"\n"):
            ready, _, _ = select.select([fd], [], [], timeout)
            chunk = os.read(fd, 64) if ready else b""
            if not chunk:
                self.process.kill()
                self.process.wait()
                self._log.seek(0)
                error = self._log.read().decode(errors="replace")[-2000:].strip()
                self.close()
                raise DisplayError(f"Xvfb did not start within {timeout:g} s: {error or 'no output'}")
            text += chunk
        return int(text)

    @property
    def pid(self) -> int | None:
        return self.process.pid if self.process.poll() is None else None

    def close(self) -> None:
        if self.process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait()
        self._log.close()
