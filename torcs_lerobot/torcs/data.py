"""A private TORCS data dir: the system's data by symbolic links, plus our shipped tracks.

Our tracks (tl-street, tl-corners, tl-dirt) are TORCS track XML, so TORCS loads them once they sit at
`tracks/<category>/<name>/<name>.xml` of a data dir passed with `-D`. They carry physics only; TORCS's
graphics also want each surface's texture and a 3D model. So the data dir holds a copy of each with
the looks of TORCS's own surfaces of the same name (`data/tracks/surfaces.xml`: colours, textures;
friction and the other physics stay ours) and a `Graphic` section, and, for camera mode, the 3D model
TORCS's `trackgen` builds from it (`<name>.ac`, about 0.2 s, rebuilt when the XML changes).
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from torcs_lerobot.tracks import load_track
from torcs_lerobot.tracks.loading import SHIPPED_DIR


@dataclass(frozen=True)
class RaceTrack:
    """A track as the race file names it."""

    name: str
    category: str
    xml: Path | None  # our shipped track's file, to link into the private data dir; None for TORCS's


def race_track(name: str) -> RaceTrack:
    """Our name of a track ("tl-street", "road/g-track-1", or an XML path) -> TORCS's (name, category)."""
    if "/" in name and not name.endswith(".xml"):
        category, _, track = name.partition("/")
        load_track(name)  # a clear error for unknown names
        return RaceTrack(track, category, None)
    geometry = load_track(name)
    xml = Path(name) if name.endswith(".xml") else SHIPPED_DIR / f"{name}.xml"
    return RaceTrack(xml.stem, geometry.category or "road", xml.resolve())


def _link(target: Path, link: Path) -> None:
    """Create `link` -> `target` unless it exists; safe when several instances race to do it."""
    with contextlib.suppress(FileExistsError):
        link.symlink_to(target)


def ensure_data_dir(data_dir: Path, system_data_dir: Path, track: RaceTrack) -> Path:
    """Make `data_dir` mirror the system's data and hold `track` (if it is one of ours)."""
    tracks = data_dir / "tracks"
    tracks.mkdir(parents=True, exist_ok=True)
    for entry in system_data_dir.iterdir():
        if entry.name != "tracks":
            _link(entry, data_dir / entry.name)
    for entry in (system_data_dir / "tracks").iterdir():
        if not entry.is_dir():
            _link(entry, tracks / entry.name)
            continue
        category = tracks / entry.name
        category.mkdir(exist_ok=True)
        for system_track in entry.iterdir():
            _link(system_track, category / system_track.name)
    if track.xml is not None:
        folder = tracks / track.category / track.name
        folder.mkdir(parents=True, exist_ok=True)
        copy = folder / f"{track.name}.xml"
        text = graphic_track_xml(track.xml, system_data_dir, track.name)
        if copy.is_symlink() or not copy.is_file() or copy.read_text() != text:
            _replace(copy, text.encode())
    return data_dir


TRACK_STEP = 20.0  # m: trackgen's longest piece of straight (it loops for ever without one)
LOOKS = ("color", "texture", "bump")  # surface attributes that only the graphics read


def graphic_track_xml(xml: Path, system_data_dir: Path, name: str) -> str:
    """Our track XML with TORCS's surface looks and a Graphic section (3D model `<name>.ac`)."""
    surfaces_xml = (system_data_dir / "data" / "tracks" / "surfaces.xml").read_text()
    surfaces = ET.fromstring(f"<surfaces>{surfaces_xml.split('?>', 1)[-1]}</surfaces>")  # a fragment: many roots
    looks = {section.get("name"): [a for a in section if a.get("name", "").split(" ")[0] in LOOKS]
             for section in surfaces.iter("section")}
    root = ET.parse(xml).getroot()
    for surface in root.findall("section[@name='Surfaces']/section"):
        have = {a.get("name") for a in surface}
        surface.extend(a for a in looks.get(surface.get("name"), []) if a.get("name") not in have)
    if root.find("section[@name='Graphic']") is None:
        graphic = ET.SubElement(root, "section", name="Graphic")
        ET.SubElement(graphic, "attstr", name="3d description", val=f"{name}.ac")
        for channel, value in zip("RGB", (0.55, 0.65, 0.85)):
            ET.SubElement(graphic, "attnum", name=f"background color {channel}", val=str(value))
        terrain = ET.SubElement(graphic, "section", name="Terrain Generation")
        ET.SubElement(terrain, "attnum", name="track step", unit="m", val=str(TRACK_STEP))
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def ensure_track_model(data_dir: Path, track: RaceTrack, trackgen: Path, libdir: Path,
                       environment: dict[str, str]) -> None:
    """Build `<name>.ac` of one of our tracks with TORCS's trackgen (needs an X display in
    `environment`) unless it is newer than the track XML. TORCS's own tracks ship theirs."""
    if track.xml is None:
        return
    folder = data_dir / "tracks" / track.category / track.name
    model, xml = folder / f"{track.name}.ac", folder / f"{track.name}.xml"
    if model.is_file() and model.stat().st_mtime >= xml.stat().st_mtime:
        return
    with tempfile.TemporaryDirectory(dir=folder) as out:
        result = subprocess.run(
            [str(trackgen), "-L", f"{libdir}/", "-c", track.category, "-n", track.name, "-o", out],
            cwd=data_dir, env=environment, capture_output=True, text=True, timeout=120,
        )
        built = Path(out) / f"{track.name}.ac"
        if result.returncode != 0 or not built.is_file() or built.stat().st_size == 0:
            raise RuntimeError(f"TORCS's trackgen could not build the 3D model of {track.name} "
                               f"(status {result.returncode}): {(result.stdout + result.stderr)[-1500:]}")
        os.replace(built, model)


def _replace(path: Path, data: bytes) -> None:
    """Write `path` atomically (instances may prepare the same data dir at once)."""
    with tempfile.NamedTemporaryFile(dir=path.parent, delete=False) as file:
        file.write(data)
    os.replace(file.name, path)
