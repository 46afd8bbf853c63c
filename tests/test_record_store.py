"""EpisodeStore and repair(): stock LeRobot loads the dataset at every instant of a save, and repair
keeps every frame it can read, whatever was killed or damaged."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _hub_fixtures import REPO_ROOT, run_python, write_tiny_dataset

# A kill inside a save, at a chosen point: inside LeRobot's finalize (the parquet footers), or after the
# n-th rename: 1 prepares the episode (its video), 2-7 publish it (data, video, episode metadata,
# stats, sidecar, info.json).
KILL_INSIDE_A_SAVE = """
import os, pathlib, sys
sys.path.insert(0, {tests!r})
from _hub_fixtures import write_tiny_dataset
point = {point!r}
if point == "finalize":
    import pyarrow.parquet as pq
    pq.ParquetWriter.close = lambda self, *args, **kwargs: os._exit(9)
else:
    replace, renames = os.replace, []
    def replace_then_die(*args, **kwargs):
        replace(*args, **kwargs)
        renames.append(args)
        if len(renames) == point:
            os._exit(9)
    os.replace = replace_then_die
write_tiny_dataset(pathlib.Path({root!r}), episodes=1)
"""

# LeRobot's own writer killed between save_episode() and finalize(): data and metadata written in place.
KILL_LEROBOT_BEFORE_FINALIZE = """
import os, numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from torcs_recording.schema import Frame, video_encoder
root = {root!r}
dataset = LeRobotDataset.resume("local/tiny", root=root, rgb_encoder=video_encoder(), streaming_encoding=True)
for step in range(6):
    frame = Frame(np.zeros((32, 48, 3), np.uint8), np.zeros(10), np.zeros(79), np.zeros(3), 1, "t")
    dataset.add_frame(frame.as_lerobot())
dataset.save_episode()
os._exit(0)  # as SIGKILL would: no finalize(), no parquet footer, episode metadata never flushed
"""


def _load(root):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset("local/tiny", root=root, video_backend="pyav")
    dataset[len(dataset) - 1]  # the last frame decodes
    return dataset


def _first_pixels(dataset) -> list[float]:
    """The mean of each episode's first image: write_tiny_dataset paints episode i with 40 * i."""
    starts = dataset.meta.episodes["dataset_from_index"]
    return [float(dataset[int(start)]["observation.image"].mean()) * 255 for start in starts]


def _truncate(path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


@pytest.mark.parametrize("point", ["finalize", 1, 3, 6])
def test_a_kill_inside_a_save_leaves_a_loadable_dataset(tmp_path, point):
    from torcs_recording.store import read_episode_sidecar, repair

    root = write_tiny_dataset(tmp_path / "tiny", episodes=1)
    killed = run_python(KILL_INSIDE_A_SAVE.format(tests=str(REPO_ROOT / "tests"), point=point, root=str(root)))
    assert killed.returncode == 9, killed.stderr[-2000:]
    assert _load(root).num_episodes in (1, 2)  # stock LeRobot, before any repair

    fixes = repair(root)
    saved = point not in ("finalize", 1)  # complete once prepared for publishing
    assert any(("published" if saved else "removed .staging/") in fix for fix in fixes), fixes
    dataset = _load(root)
    assert (dataset.num_episodes, len(dataset)) == ((2, 12) if saved else (1, 6))
    assert [record["episode_index"] for record in read_episode_sidecar(root)] == list(range(dataset.num_episodes))
    assert repair(root) == []


def test_lost_episode_metadata_is_rebuilt_from_the_data(tmp_path):
    from torcs_recording.store import read_episode_sidecar, repair

    root = write_tiny_dataset(tmp_path / "tiny", episodes=4)
    before = _load(root)
    expected = [before[i]["observation.state"] for i in range(len(before))]
    _truncate(root / "meta" / "episodes" / "chunk-000" / "file-001.parquet")

    fixes = repair(root)
    assert any("moved meta/episodes/chunk-000/file-001.parquet to damaged/" in fix for fix in fixes), fixes
    assert any("rebuilt the metadata of episode 1" in fix for fix in fixes), fixes
    assert (root / "damaged" / "meta" / "episodes" / "chunk-000" / "file-001.parquet").exists()
    dataset = _load(root)
    assert (dataset.num_episodes, len(dataset)) == (4, 24)  # not one frame lost
    assert all(np.array_equal(dataset[i]["observation.state"], expected[i]) for i in range(24))
    assert np.allclose(_first_pixels(dataset), [0, 40, 80, 120], atol=3)
    assert dataset.meta.stats["action"]["count"].item() == 24
    assert [record["seed"] for record in read_episode_sidecar(root)] == [0, 1, 2, 3]
    assert repair(root) == []


def test_a_truncated_data_file_is_moved_aside_and_the_rest_renumbered(tmp_path):
    from torcs_recording.store import read_episode_sidecar, repair

    root = write_tiny_dataset(tmp_path / "tiny", episodes=3)
    _truncate(root / "data" / "chunk-000" / "file-001.parquet")

    fixes = repair(root)
    assert any("moved data/chunk-000/file-001.parquet to damaged/" in fix and "truncated" in fix for fix in fixes)
    assert any("rebuilt the metadata of episode 1" in fix and "(was episode 2)" in fix for fix in fixes), fixes
    assert (root / "damaged" / "data" / "chunk-000" / "file-001.parquet").exists()
    dataset = _load(root)
    assert (dataset.num_episodes, len(dataset)) == (2, 12)
    assert np.allclose(_first_pixels(dataset), [0, 80], atol=3)  # episode 2's frames, now episode 1
    assert [int(dataset[i]["episode_index"]) for i in (5, 6)] == [0, 1] and int(dataset[11]["index"]) == 11
    assert [record["seed"] for record in read_episode_sidecar(root)] == [0, 2]
    assert json.loads((root / "damaged" / "torcs_episodes.jsonl").read_text())["seed"] == 1
    assert repair(root) == []
    write_tiny_dataset(root, episodes=1)  # and the store appends to it again
    assert _load(root).num_episodes == 3


def test_repair_after_lerobot_was_killed_between_save_and_finalize(tmp_path):
    from torcs_recording.store import read_episode_sidecar, repair

    root = write_tiny_dataset(tmp_path / "tiny", episodes=2)
    killed = run_python(KILL_LEROBOT_BEFORE_FINALIZE.format(root=str(root)))
    assert killed.returncode == 0, killed.stderr[-2000:]
    with pytest.raises(Exception):  # noqa: B017  (whichever of pyarrow's or datasets' errors comes first)
        _load(root)  # the trap of writing in place: an unfinalized dataset does not load

    fixes = repair(root)
    assert any("info.json: 3 -> 2" in fix for fix in fixes), fixes
    assert any("moved data/chunk-000/file-002.parquet to damaged/" in fix for fix in fixes), fixes
    dataset = _load(root)
    assert (dataset.num_episodes, len(dataset)) == (2, 12)
    assert [record["episode_index"] for record in read_episode_sidecar(root)] == [0, 1]
    assert dataset.meta.stats["action"]["count"].item() == 12
    assert repair(root) == []


def test_repair_removes_the_unsaved_episode_of_a_kill_mid_episode(tmp_path):
    from torcs_recording.store import repair

    root = write_tiny_dataset(tmp_path / "tiny", episodes=1)
    (root / ".staging" / "tmpabc123").mkdir(parents=True)
    (root / ".staging" / "tmpabc123" / "observation.image_streaming.mp4").write_bytes(b"partial")
    assert repair(root) == ["removed .staging/: the episode in progress when the recorder stopped (never saved)"]
    assert _load(root).num_episodes == 1


def test_save_without_frames_is_refused(tmp_path):
    from torcs_recording.store import EpisodeStore

    store = EpisodeStore.open(write_tiny_dataset(tmp_path / "tiny", episodes=1), "local/tiny")
    with pytest.raises(RuntimeError, match="add_frame"):
        store.save_episode({"seed": 9})
