"""Find and load tracks: ours (shipped in tracks/data/), TORCS's (torcs-data) or any XML file."""

from __future__ import annotations

import functools
import os
from pathlib import Path

from torcs_lerobot.tracks.geometry import TrackGeometry
from torcs_lerobot.tracks.layout import build_layout
from torcs_lerobot.tracks.params import read_params

SHIPPED_DIR = Path(__file__).parent / "data"
DEFAULT_TORCS_DATA_DIR = Path("/usr/share/games/torcs")
TORCS_DATA_ENV = "TORCS_DATA_DIR"  # points at TORCS's data dir, the one holding tracks/
INSTALL_HINT = "install TORCS's data with `apt-get install torcs-data` (or `make setup` as root)"


def torcs_tracks_dir() -> Path:
    """Where TORCS's tracks live: $TORCS_DATA_DIR/tracks, else /usr/share/games/torcs/tracks."""
    return Path(os.environ.get(TORCS_DATA_ENV, DEFAULT_TORCS_DATA_DIR)) / "tracks"


def shipped_tracks() -> list[str]:
    return sorted(path.stem for path in SHIPPED_DIR.glob("*.xml"))


def torcs_tracks() -> list[str]:
    """ "<category>/<name>" of every TORCS track installed (empty without torcs-data)."""
    root = torcs_tracks_dir()
    if not root.is_dir():
        return []
    return sorted(
        f"{xml.parent.parent.name}/{xml.stem}" for xml in root.glob("*/*/*.xml") if xml.stem == xml.parent.name
    )


def available_tracks() -> list[str]:
    """Names load_track accepts: our tracks by bare name, then TORCS's as "<category>/<name>"."""
    return shipped_tracks() + torcs_tracks()


def parse_track_xml(path: str | Path) -> TrackGeometry:
    """Parse a TORCS track XML file (version 3 or 4) into a sampled TrackGeometry."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"track file {path} does not exist")
    return TrackGeometry.from_layout(build_layout(read_params(path), name=path.stem))


def track_path(name: str) -> Path:
    """The XML file behind a track name (see load_track); ValueError listing the names if unknown."""
    if name.endswith(".xml") or (os.sep in name and Path(name).exists()):
        path = Path(name).expanduser()
        if not path.is_file():
            raise ValueError(f"track file {path} does not exist")
        return path
    if "/" in name:
        category, _, track = name.partition("/")
        root = torcs_tracks_dir()
        if not root.is_dir():
            raise ValueError(
                f"TORCS track {name!r} requested but {root} does not exist: {INSTALL_HINT}, "
                f"or set {TORCS_DATA_ENV} to TORCS's data directory"
            )
        path = root / category / track / f"{track}.xml"
        if path.is_file():
            return path
    else:
        path = SHIPPED_DIR / f"{name}.xml"
        if path.is_file():
            return path
    raise ValueError(
        f"unknown track {name!r}; available: {', '.join(available_tracks())}"
        + ("" if torcs_tracks() else f" (TORCS's tracks need torcs-data: {INSTALL_HINT})")
    )


@functools.cache
def _load_cached(path: Path) -> TrackGeometry:
    return parse_track_xml(path)


def load_track(name: str | Path) -> TrackGeometry:
    """A track by name ("tl-street", "road/brondehach") or XML path; parsed once, then cached."""
    return _load_cached(track_path(str(name)).resolve())
