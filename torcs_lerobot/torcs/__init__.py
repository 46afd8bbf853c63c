"""Stock TORCS 1.3.7 as a backend: our SCR robot (torcs/), its build check, race files and launcher,
and TORCS's own camera frames (GUI mode under a private Xvfb)."""

from torcs_lerobot.torcs.camera import FrameBuffer, TorcsCamera
from torcs_lerobot.torcs.data import RaceTrack, ensure_data_dir, race_track
from torcs_lerobot.torcs.display import DisplayError, VirtualDisplay, xvfb_missing_reason
from torcs_lerobot.torcs.install import FIX_HINT, TorcsInstall, TorcsNotInstalled, find_torcs, torcs_missing_reason
from torcs_lerobot.torcs.launcher import RESTART_EXIT_CODE, TorcsError, TorcsInstance, free_udp_port
from torcs_lerobot.torcs.race import RaceSetup, StartingGrid, fit_grid, race_for_scenario

__all__ = [
    "FIX_HINT", "RESTART_EXIT_CODE", "DisplayError", "FrameBuffer", "RaceSetup", "RaceTrack", "StartingGrid",
    "TorcsCamera", "TorcsError", "TorcsInstall", "TorcsInstance", "TorcsNotInstalled", "VirtualDisplay",
    "ensure_data_dir", "find_torcs", "fit_grid", "free_udp_port", "race_for_scenario", "race_track",
    "torcs_missing_reason", "xvfb_missing_reason",
]
