"""A built wheel carries everything the toolkit reads at run time, not only the editable checkout."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "README.md", "torcs_lerobot", "recording", "datasets_cards")

USE_THE_WHEEL = """
import torcs_lerobot, torcs_recording
from torcs_lerobot.tracks import available_tracks, load_track
from torcs_lerobot.tasks import FAMILIES
from torcs_recording.cards import CARDS_DIR
assert torcs_lerobot.__file__.startswith(sys.argv[1]) and torcs_recording.__file__.startswith(sys.argv[1])
assert {"tl-street", "tl-corners", "tl-dirt"} <= set(available_tracks())
assert round(load_track("tl-street").length, 3) == 2581.283
assert all((CARDS_DIR / f"{family}.md").is_file() for family in {*FAMILIES, "base"})
assert (CARDS_DIR / "citations.bib").is_file()
"""


def test_wheel_ships_tracks_and_card_templates_and_runs_from_them(tmp_path):
    source = tmp_path / "source"  # setuptools builds in the source tree: keep the checkout clean
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.nb[ci]")
    for name in SOURCES:
        if (REPO_ROOT / name).is_dir():
            shutil.copytree(REPO_ROOT / name, source / name, symlinks=True, ignore=ignore)
        else:
            source.mkdir(exist_ok=True)
            shutil.copy2(REPO_ROOT / name, source / name)
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--wheel-dir",
            str(tmp_path),
            str(source),
        ],
        check=True,
        timeout=300,
    )
    (wheel,) = tmp_path.glob("torcs_lerobot-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        archive.extractall(tmp_path / "site")
    assert "torcs_recording/datasets_cards/pass.md" in names
    assert "torcs_lerobot/tracks/data/tl-street.xml" in names
    assert "torcs_lerobot/training/presets/infogail_pass.json" in names  # torcs-train --preset reads it
    entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    scripts = (tmp_path / "site" / entry_points).read_text()
    assert all(name in scripts for name in ("torcs-record", "torcs-hub", "torcs-scr-server", "torcs-demo"))
    site = str(tmp_path / "site")
    subprocess.run(
        [sys.executable, "-c", "import sys; sys.path.insert(0, sys.argv[1])\n" + USE_THE_WHEEL, site],
        check=True,
        timeout=120,
    )


@pytest.mark.parametrize("command", [["check", "--output-format", "concise"], ["format", "--check"]])
def test_the_tree_is_ruff_clean(command):
    """pyproject's [tool.ruff] rules hold over the whole tree, and it is laid out as `ruff format` lays it
    (ruff comes with the test extra): run `ruff check --fix . && ruff format .` to fix either."""
    result = subprocess.run(
        [sys.executable, "-m", "ruff", *command, str(REPO_ROOT)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stdout + result.stderr
