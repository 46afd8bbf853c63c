"""TORCS's own camera frames: the window and view settings, and the shared-memory frame buffer.

In camera mode TORCS runs its GUI (under a private Xvfb) in a `width` x `height` window showing the
ego car's road view from its bonnet (the car itself not drawn, as in ours) with every overlay turned
off (local config files `screen.xml`, `graph.xml`, `sound.xml`). Our robot draws the frame of each
state it sends and copies it into a shared-memory file (`/dev/shm/tl-torcs-<port>-<pid>.frame`): 16
header bytes (uint64 index of the state since the hand-over, float64 race time), then the RGB rows
bottom-up. A 320x240 frame is 230 KB: a file read is far cheaper than pushing that through UDP text
(vtorcs's `img` field).
"""

from __future__ import annotations

import glob
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FRAME_HEADER = 16
SHM_DIR = Path("/dev/shm") if Path("/dev/shm").is_dir() else Path(tempfile.gettempdir())  # memory-backed on Linux
EGO_DRIVER = "tl_scr ego"   # our robot's interface 0, as tl_scr.xml names it
DRIVER_VIEW = (0, 4)        # ssggraph camera list 0, camera 4: the road view from the bonnet, own car not drawn


@dataclass(frozen=True)
class TorcsCamera:
    """TORCS's window (`width` x `height`) and the crop handed out: rows from `crop_top` down.

    The defaults are InfoGAIL's (Li, Song, Ermon 2017): 320x240 frames, of which the part below the
    top 40 of 150 rows (at 200x150) is kept: rows 64..240, 176x320, the 110x200 crop's aspect ratio.
    `every`: render every n-th control step only (TorcsBackend sets it from its `frame_every`).
    """

    width: int = 320
    height: int = 240
    crop_top: int = 64
    fov_deg: float = 67.5   # ssggraph's vertical field of view of this camera
    every: int = 1

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16 or not 0 <= self.crop_top < self.height - 8:
            raise ValueError(f"bad TORCS camera {self}: need width, height >= 16 and 0 <= crop_top < height - 8")
        if self.every < 1:
            raise ValueError(f"TorcsCamera.every must be >= 1, got {self.every}")

    def write_config(self, local_dir: Path) -> None:
        """screen.xml (window size), graph.xml (ego driver's view, no overlays), sound.xml (off)."""
        config = local_dir / "config"
        config.mkdir(parents=True, exist_ok=True)
        head = '<?xml version="1.0" encoding="UTF-8"?>\n<!DOCTYPE params SYSTEM "params.dtd">\n'
        (config / "screen.xml").write_text(
            f'{head}<params name="screen" type="param" mode="mw"><section name="Screen Properties">'
            f'<attnum name="x" val="{self.width}"/><attnum name="y" val="{self.height}"/>'
            f'<attnum name="window width" val="{self.width}"/><attnum name="window height" val="{self.height}"/>'
            '<attnum name="bpp" val="24"/><attstr name="fullscreen" val="no"/></section></params>\n')
        head_list, camera = DRIVER_VIEW
        off = "".join(f'<attnum name="{name}" val="0"/>' for name in (
            "enable mirror", "driver board", "driver counter", "leader board", "debug info", "G graph", "arcade"))
        (config / "graph.xml").write_text(
            f'{head}<params name="graph" type="param" mode="mw">'
            '<section name="Graphic"><attnum name="smoke value" val="0"/><attnum name="skid value" val="0"/>'
            '<attnum name="fov factor" val="1.0"/></section>'
            f'<section name="Display Mode"><section name="0"><attstr name="current driver" val="{EGO_DRIVER}"/>'
            f'<attnum name="camera head list" val="{head_list}"/><attnum name="camera" val="{camera}"/>'
            f'<attnum name="fovy-{head_list}-{camera}" val="{self.fov_deg}"/>'
            f'<attnum name="map mode" val="1"/>{off}</section><attnum name="number of screens" val="1"/></section>'
            '</params>\n')
        (config / "sound.xml").write_text(
            f'{head}<params name="sound" type="param" mode="mw">'
            '<section name="Sound Settings"><attstr name="state" val="disabled"/></section></params>\n')


class FrameBuffer:
    """The shared-memory file our robot writes each frame into, named per instance."""

    def __init__(self, port: int, width: int, height: int) -> None:
        _remove_stale_buffers()
        self.width, self.height = width, height
        self.path = SHM_DIR / f"tl-torcs-{port}-{os.getpid()}.frame"
        with open(self.path, "wb") as file:
            file.truncate(FRAME_HEADER + width * height * 3)
        self._map = np.memmap(self.path, dtype=np.uint8, mode="r+")
        self._map[:8] = np.frombuffer(np.uint64(2**64 - 1).tobytes(), dtype=np.uint8)  # no frame yet

    def read(self, index: int, crop_top: int) -> np.ndarray:
        """The frame of state `index` (top row first), cropped; an error if the robot wrote another."""
        written = int(self._map[:8].view(np.uint64)[0])
        if written != index:
            raise RuntimeError(f"TORCS frame buffer {self.path} holds the frame of state {written}, not {index}: "
                               "is the robot's TL_SCR_FRAME_EVERY the backend's camera.every?")
        rows = self._map[FRAME_HEADER:].reshape(self.height, self.width, 3)
        return np.ascontiguousarray(rows[self.height - 1 - crop_top :: -1])

    def race_time(self) -> float:
        return float(self._map[8:16].view(np.float64)[0])

    def close(self) -> None:
        del self._map
        self.path.unlink(missing_ok=True)


def _remove_stale_buffers() -> None:
    """Frame files of Python processes that were killed before they could remove them."""
    for name in glob.glob(str(SHM_DIR / "tl-torcs-*-*.frame")):
        pid = int(name.rsplit("-", 1)[1].split(".")[0])
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            Path(name).unlink(missing_ok=True)
        except PermissionError:
            pass
