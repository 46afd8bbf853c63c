"""Where stock TORCS and our robot live, and a clear error when a piece is missing.

`make torcs` (mk/torcs.mk -> torcs/build.sh) builds our `tl_scr` robot into a private folder
(default `build/torcs/`, or `$TL_TORCS_BUILD`): `lib/` is a TORCS libdir that links the system's
lib/, modules/ and drivers/* and adds `drivers/tl_scr/`; `data/` is a TORCS data dir that links the
system's and adds our shipped tracks. Nothing of the system's TORCS install is changed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from torcs_lerobot.torcs.display import xvfb_missing_reason

ROBOT = "tl_scr"
REPO_ROOT = Path(__file__).resolve().parents[2]
BUILD_ENV = "TL_TORCS_BUILD"
SYSTEM_LIBDIRS = (Path("/usr/lib/x86_64-linux-gnu/torcs"), Path("/usr/lib/torcs"), Path("/usr/lib/games/torcs"))
SYSTEM_DATA_DIR = Path("/usr/share/games/torcs")
FIX_HINT = "run `make torcs` (as root it apt-installs torcs, torcs-data and libplib-dev, then builds our robot)"


class TorcsNotInstalled(RuntimeError):
    """TORCS, its data or our robot is missing; the message names the command that fixes it."""


@dataclass(frozen=True)
class TorcsInstall:
    binary: Path          # torcs-bin (the /usr/games/torcs wrapper script only sets paths we set ourselves)
    system_libdir: Path   # the system's TORCS libdir (lib/, modules/, drivers/)
    system_data_dir: Path
    libdir: Path          # ours: the system's modules plus drivers/tl_scr
    build_dir: Path

    @property
    def robot_xml(self) -> Path:
        return self.libdir / "drivers" / ROBOT / f"{ROBOT}.xml"

    @property
    def robot_library(self) -> Path:
        return self.libdir / "drivers" / ROBOT / f"{ROBOT}.so"

    @property
    def gui_library(self) -> Path:
        """Preloaded into torcs-bin in camera mode: starts the race without menus (torcs/src/tl_gui.cpp)."""
        return self.libdir / "tl_gui.so"

    @property
    def data_dir(self) -> Path:
        """Private data dir (see `torcs_lerobot.torcs.data`), created on demand."""
        return self.build_dir / "data"

    def environment(self) -> dict[str, str]:
        """What torcs-bin needs to find its shared libraries."""
        paths = [str(self.system_libdir / "lib"), os.environ.get("LD_LIBRARY_PATH", "")]
        return {**os.environ, "LD_LIBRARY_PATH": ":".join(p for p in paths if p)}


def build_dir() -> Path:
    return Path(os.environ.get(BUILD_ENV, REPO_ROOT / "build" / "torcs"))


def find_torcs(gui: bool = False) -> TorcsInstall:
    """The TORCS install and our robot build (with `gui`: also what camera mode needs);
    TorcsNotInstalled (naming the fix) if incomplete."""
    system_libdir = next((d for d in SYSTEM_LIBDIRS if (d / "torcs-bin").is_file()), None)
    if system_libdir is None:
        searched = ", ".join(map(str, SYSTEM_LIBDIRS))
        raise TorcsNotInstalled(f"TORCS is not installed (no torcs-bin in {searched}): {FIX_HINT}")
    if not (SYSTEM_DATA_DIR / "cars" / "car1-trb1").is_dir():
        raise TorcsNotInstalled(f"TORCS's data (torcs-data) is missing in {SYSTEM_DATA_DIR}: {FIX_HINT}")
    built = build_dir()
    install = TorcsInstall(system_libdir / "torcs-bin", system_libdir, SYSTEM_DATA_DIR, built / "lib", built)
    if not install.robot_library.is_file() or not install.robot_xml.is_file():
        raise TorcsNotInstalled(f"our TORCS robot is not built ({install.robot_library} missing): {FIX_HINT}")
    if gui:
        if not install.gui_library.is_file():
            raise TorcsNotInstalled(f"our TORCS GUI start-up library is not built ({install.gui_library} missing): "
                                    f"{FIX_HINT}")
        missing = xvfb_missing_reason()
        if missing:
            raise TorcsNotInstalled(missing)
    return install


def torcs_missing_reason(gui: bool = False) -> str | None:
    """None when real TORCS (with `gui`: its camera mode too) can run here, else why not (for pytest skips)."""
    try:
        find_torcs(gui)
    except TorcsNotInstalled as error:
        return str(error)
    return None
