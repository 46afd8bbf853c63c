"""Run stock TORCS with our robot, one process per instance: headless (`-r race.xml`), or in GUI
mode under a private Xvfb when TORCS's own camera frames are wanted (`camera=TorcsCamera()`).

Each `TorcsInstance` has its own local dir (`-l`: config, race and plan files, results) and UDP port,
so several run side by side. A supervisor thread owns the process: it relaunches TORCS when our
robot exits for a restart (`meta 1`), and TORCS dies with it. No orphan is left behind when the
Python side is killed: the child gets SIGKILL through PR_SET_PDEATHSIG (set both here and by the
robot itself), runs in its own process group (killed as a whole on close), and the robot exits on
its own when its parent process goes away.

Camera mode: the supervisor thread also starts the instance's Xvfb (so it too dies with the thread,
by PR_SET_PDEATHSIG), builds a 3D model for our own tracks with TORCS's trackgen when needed, and
runs `torcs-bin` without `-r`, with our `tl_gui.so` preloaded: it starts the race from the race file
without the menus (see torcs/src/tl_gui.cpp). The robot writes each frame into a shared-memory
file (`torcs_lerobot.torcs.camera.FrameBuffer`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
from collections import deque
from pathlib import Path

from torcs_lerobot.torcs.camera import FrameBuffer, TorcsCamera
from torcs_lerobot.torcs.data import ensure_data_dir, ensure_track_model
from torcs_lerobot.torcs.display import VirtualDisplay, die_with_parent
from torcs_lerobot.torcs.install import ROBOT, TorcsInstall, find_torcs
from torcs_lerobot.torcs.race import RaceSetup

RESTART_EXIT_CODE = 3          # our robot's exit status after answering `meta 1` with ***restart***
READY_LINE = f"{ROBOT}: listening on"


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port nobody uses right now (the kernel's pick)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind((host, 0))
        return probe.getsockname()[1]


class TorcsError(RuntimeError):
    """TORCS did not start or stopped unexpectedly; carries the end of its output."""


class TorcsInstance:
    """One TORCS racing our robot; `launch(race)` (re)starts it on `race`. With `camera`, TORCS runs
    its GUI on a private display and our robot writes its frames into `frames`."""

    def __init__(self, install: TorcsInstall | None = None, port: int | None = None,
                 timeout_us: int = 0, start_timeout: float = 20.0, camera: TorcsCamera | None = None):
        self.install = install or find_torcs(gui=camera is not None)
        self.port = port or free_udp_port()
        self.timeout_us = timeout_us      # the robot's wait for each reply; 0 = lock-step
        self.start_timeout = start_timeout
        self.camera = camera
        self.local_dir = Path(tempfile.mkdtemp(prefix=f"tl-torcs-{self.port}-"))
        self.launches = 0                 # processes started so far (restarts included)
        self.frames = FrameBuffer(self.port, camera.width, camera.height) if camera else None
        self.display: VirtualDisplay | None = None
        self._race: RaceSetup | None = None
        self._process: subprocess.Popen | None = None
        self._ready = threading.Event()
        self._exited = threading.Event()
        self._closing = False
        self._switching = False           # the current process is being replaced by a new race
        self._output: deque[str] = deque(maxlen=40)
        self._supervisor: threading.Thread | None = None
        self._prepare_local_dir()

    def _prepare_local_dir(self) -> None:
        (self.local_dir / "config").mkdir()
        shutil.copy(self.install.system_data_dir / "config" / "raceengine.xml", self.local_dir / "config")
        drivers = self.local_dir / "drivers" / ROBOT
        drivers.mkdir(parents=True)
        shutil.copy(self.install.robot_xml, drivers)
        if self.camera is not None:
            self.camera.write_config(self.local_dir)

    @property
    def pid(self) -> int | None:
        process = self._process
        return process.pid if process is not None and process.poll() is None else None

    def launch(self, race: RaceSetup) -> None:
        """Start TORCS on `race` (stopping the current race first) and wait until our robot listens."""
        ensure_data_dir(self.install.data_dir, self.install.system_data_dir, race.track)
        if self.camera is not None:
            race = dataclasses.replace(race, display="normal")  # GUI mode draws only a "normal" race
        self._race = race
        race.write(self.local_dir)
        self._ready.clear()
        if self._supervisor is None or not self._supervisor.is_alive():
            self._exited.clear()
            self._supervisor = threading.Thread(target=self._supervise, name=f"torcs-{self.port}", daemon=True)
            self._supervisor.start()
        else:
            self._switching = True
            self._kill_process()  # the supervisor relaunches on the new race files
        self.wait_ready()

    def wait_ready(self) -> None:
        """Block until the current TORCS process listens for its SCR client."""
        if not self._ready.wait(self.start_timeout) or self._exited.is_set():
            raise TorcsError(f"TORCS on port {self.port} did not start within {self.start_timeout:g} s; "
                             f"its last output:\n{self.output()}")

    def output(self) -> str:
        return "\n".join(self._output)

    def close(self) -> None:
        """Stop TORCS and remove the local dir."""
        self._closing = True
        self._kill_process()
        if self._supervisor is not None:
            self._supervisor.join(timeout=5)
        if self.frames is not None:
            self.frames.close()
        shutil.rmtree(self.local_dir, ignore_errors=True)

    def __enter__(self) -> TorcsInstance:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def _command(self) -> list[str]:
        command = [str(self.install.binary), "-l", str(self.local_dir), "-L", str(self.install.libdir),
                   "-D", str(self.install.data_dir)]
        return command if self.camera is not None else [*command, "-r", str(self.local_dir / "race.xml")]

    def _environment(self) -> dict[str, str]:
        environment = {**self.install.environment(), "TL_SCR_PORT": str(self.port), "TL_SCR_HOST": "127.0.0.1",
                       "TL_SCR_TIMEOUT_US": str(self.timeout_us), "TL_SCR_PLAN": str(self.local_dir / "plan.txt")}
        if self.camera is not None:
            environment.update(self._display_environment(), LD_PRELOAD=str(self.install.gui_library),
                               TL_GUI_RACE=str(self.local_dir / "race.xml"), TL_SCR_FRAME=str(self.frames.path),
                               TL_SCR_FRAME_WIDTH=str(self.camera.width), TL_SCR_FRAME_HEIGHT=str(self.camera.height),
                               TL_SCR_FRAME_EVERY=str(self.camera.every))
        return environment

    def _display_environment(self) -> dict[str, str]:
        return {**self.install.environment(), "DISPLAY": self.display.name, "LIBGL_ALWAYS_SOFTWARE": "1"}

    def _prepare_gui(self) -> None:
        """Camera mode, in the supervisor thread: the display (once) and the track's 3D model."""
        if self.display is None or self.display.pid is None:
            self.display = VirtualDisplay(self.camera.width, self.camera.height)
        ensure_track_model(self.install.data_dir, self._race.track, self.install.system_libdir / "trackgen-bin",
                           self.install.system_libdir, self._display_environment())

    def _supervise(self) -> None:
        """Run TORCS; relaunch after a restart or a new race; end on close or any other exit."""
        try:
            while not self._closing:
                if self.camera is not None:
                    self._prepare_gui()
                process = subprocess.Popen(
                    self._command(), cwd=self.install.data_dir, env=self._environment(), stdin=subprocess.DEVNULL,
                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, errors="replace",
                    preexec_fn=die_with_parent, start_new_session=True,
                )
                self._process = process
                self.launches += 1
                for line in process.stdout:
                    self._output.append(line.rstrip())
                    if line.startswith(READY_LINE):
                        self._ready.set()
                code = process.wait()
                if code == RESTART_EXIT_CODE:
                    self._ready.clear()
                relaunch = code == RESTART_EXIT_CODE or self._switching
                self._switching = False
                if not relaunch:
                    self._output.append(f"[torcs exited with status {code}]")
                    break
        except Exception as error:  # noqa: BLE001 - Xvfb or trackgen: reported through wait_ready
            self._output.append(f"[{type(error).__name__}: {error}]")
        finally:
            if self.display is not None:
                self.display.close()
                self.display = None
            self._exited.set()
            self._ready.set()  # wake waiters; they see _exited

    def _kill_process(self) -> None:
        process = self._process
        if process is not None and process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
