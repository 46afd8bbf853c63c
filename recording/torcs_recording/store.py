"""A LeRobot dataset that stock `LeRobotDataset` loads at every instant, whatever kills the recorder.

LeRobot writes parquet footers and episode metadata only in `finalize()`, in place: a writer killed
inside a save leaves files that do not load. `EpisodeStore` therefore never lets LeRobot write into
the dataset. Each episode is recorded by LeRobot as a one-episode dataset of its own in
`.staging/episode/`, finalized there, then prepared for the root in `.staging/publish/` (indices
shifted to follow the dataset's episodes, its task ids mapped to the dataset's, the new
meta/episodes row, stats, sidecar and info.json written beside), marked complete, and only then
published: each file is renamed into the root (an atomic step), `meta/info.json` last. Each episode
is its own data, video and episode-metadata file. A kill before the mark loses that episode only (it
was never saved); a kill after it is finished by `repair()`, which `--resume` runs first.

`repair()` also mends damage from outside (a truncated or lost file) and never deletes a frame it
can read: episode metadata is rebuilt from the data and video files where it is missing or
unreadable, later episodes are renumbered over a gap, and every file it cannot read is moved into
`damaged/` (same relative path). It returns what it did, one line each.

Per-episode metadata (task, label, seed, track, backend, expert) lives in a JSON-lines sidecar
under meta/: extra columns in meta/episodes are dropped by LeRobot's dataset tools.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import threading
import uuid
from pathlib import Path
from typing import Any

EPISODES_SIDECAR = "meta/torcs_episodes.jsonl"
RECORDING_INFO = "meta/torcs_recording.json"
STAGING = ".staging"  # the episode being written; published into the root once complete
EPISODE = "episode"  # in STAGING: LeRobot's one-episode dataset of the episode being recorded
PUBLISH = "publish"  # in STAGING: that episode's files as they go into the root, ready to rename
COMPLETE = "COMPLETE"  # in STAGING: PUBLISH is complete, so publish it
TRASH = ".trash"  # published stagings, renamed here to be deleted in the background
DAMAGED = "damaged"  # what repair() could not read, moved aside under its relative path
# Frames LeRobot's streaming encoder may fall behind by: a frame that finds its queue full for 0.1 s
# is dropped with only a log warning (30 by default), leaving the video shorter than the data. Far
# above any episode we record (a lap at 10 fps: about 1,500 frames of 66 kB at 110x200).
ENCODER_QUEUE_FRAMES = 4096
# LeRobot's own per-frame columns: not features a dataset is created with.
LEROBOT_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
RENUMBERED = ("episode_index", "index", "task_index")  # what moving an episode changes (and its stats)
_FILE_NAME = re.compile(r"chunk-(\d+)/file-(\d+)\.(parquet|mp4)$")


def has_dataset(root: str | Path) -> bool:
    return (Path(root) / "meta" / "info.json").exists()


def is_leftover_only(root: str | Path) -> bool:
    """A root holding no episode: what a recorder stopped before its first saved episode leaves."""
    root = Path(root)
    files = {path.relative_to(root).as_posix() for path in root.rglob("*") if path.is_file()}
    return not has_dataset(root) and all(
        name.startswith((f"{STAGING}/", f"{TRASH}/")) or name == RECORDING_INFO for name in files
    )


def read_episode_sidecar(root: str | Path) -> list[dict[str, Any]]:
    """The per-episode metadata records, in episode order."""
    path = Path(root) / EPISODES_SIDECAR
    if not path.exists():
        return []
    records = {}  # the last line of an index wins
    for line in path.read_text().splitlines():
        if line.strip():
            record = json.loads(line)
            records[record["episode_index"]] = record
    return [records[index] for index in sorted(records)]


def read_recording_info(root: str | Path) -> dict[str, Any]:
    """How the dataset was recorded (task, fps, image size, backend, expert, discarded seeds...)."""
    path = Path(root) / RECORDING_INFO
    return json.loads(path.read_text()) if path.exists() else {}


def write_recording_info(root: str | Path, info: dict[str, Any]) -> None:
    _write_atomically(Path(root) / RECORDING_INFO, json.dumps(info, indent=2) + "\n")


def note_discarded(root: str | Path, seed: int, reason: str) -> None:
    """Remember a seed the expert failed, so that --resume does not try it again."""
    info = read_recording_info(root)
    info["discarded"] = [*info.get("discarded", []), {"seed": seed, "reason": reason}]
    write_recording_info(root, info)


_deletions: list[threading.Thread] = []


def _delete_later(root: Path, folder: Path) -> None:
    """Move `folder` out of the way (one rename) and delete it in a background thread. Deleting is
    slow on disks that discard freed blocks at once (about 10 ms per file here) and needs no GIL,
    so the recorder goes on meanwhile; `wait_for_deletions` waits for them, `repair` removes what a
    killed recorder left in TRASH."""
    target = root / TRASH / uuid.uuid4().hex
    target.parent.mkdir(exist_ok=True)
    os.replace(folder, target)
    # Not a daemon: the interpreter waits for it at exit, so no staging is left behind.
    thread = threading.Thread(target=shutil.rmtree, args=(target,), kwargs={"ignore_errors": True})
    thread.start()
    _deletions.append(thread)


def wait_for_deletions() -> None:
    while _deletions:
        _deletions.pop().join()


def _write_atomically(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(text)
    temporary.replace(path)


def open_store(root: str | Path, repo_id: str, recording: dict[str, Any]) -> EpisodeStore:
    """The dataset at `root` (repaired, to append to), or a new one recorded as `recording` says."""
    from torcs_recording.schema import dataset_features

    if has_dataset(root):
        return EpisodeStore.open(root, repo_id)
    features = dataset_features(tuple(recording["image_size"]), recording.get("label_names", ()))
    return EpisodeStore.create(root, repo_id, recording["fps"], features, recording)


class EpisodeStore:
    """Appends episodes to a LeRobot dataset; each `save_episode` is published whole when it returns
    (its staging files are deleted in the background; `close()` waits for that)."""

    def __init__(
        self,
        root: str | Path,
        repo_id: str,
        fps: int,
        features: dict,
        repairs: list[str] | None = None,
        video: str | None = None,
    ) -> None:
        from torcs_recording.schema import DEFAULT_VIDEO

        self.root = Path(root)
        self.repo_id = repo_id
        self.fps = fps
        self.video = video or DEFAULT_VIDEO  # schema.VIDEO_MODES: how the camera is stored
        self.features = {key: feature for key, feature in features.items() if key not in LEROBOT_COLUMNS}
        self.repairs = repairs or []  # what opening had to mend, for the user to read
        self._dataset = None  # LeRobot's dataset of the episode in progress, in STAGING

    @classmethod
    def create(cls, root: str | Path, repo_id: str, fps: int, features: dict, recording: dict) -> EpisodeStore:
        """A new dataset at `root` (which holds no episode yet)."""
        root = Path(root)
        shutil.rmtree(root / STAGING, ignore_errors=True)
        write_recording_info(root, recording)
        return cls(root, repo_id, fps, features, video=recording.get("video"))

    @classmethod
    def open(cls, root: str | Path, repo_id: str) -> EpisodeStore:
        """An existing dataset, repaired first, to append to."""
        from lerobot.datasets.io_utils import load_info

        repairs = repair(root)
        info = load_info(Path(root))
        return cls(root, repo_id, info.fps, info.features, repairs, video=read_recording_info(root).get("video"))

    @property
    def num_episodes(self) -> int:
        return len(read_episode_sidecar(self.root))

    def add_frame(self, frame: dict) -> None:
        if self._dataset is None:
            from lerobot.datasets.lerobot_dataset import LeRobotDataset

            from torcs_recording.schema import video_encoder

            shutil.rmtree(self.root / STAGING, ignore_errors=True)
            self._dataset = LeRobotDataset.create(
                self.repo_id,
                self.fps,
                self.features,
                root=self.root / STAGING / EPISODE,
                rgb_encoder=video_encoder(self.video),
                streaming_encoding=True,
                encoder_queue_maxsize=ENCODER_QUEUE_FRAMES,
            )
        self._dataset.add_frame(frame)

    def save_episode(self, metadata: dict[str, Any]) -> int:
        """Write the buffered frames as a new episode with its metadata and publish it; returns its index."""
        if self._dataset is None or not self._dataset.has_pending_frames():
            raise RuntimeError("save_episode() needs at least one add_frame() first")
        self._dataset.save_episode()
        self._dataset.finalize()
        self._dataset = None
        index = _prepare(self.root, metadata)
        (self.root / STAGING / COMPLETE).touch()
        publish(self.root, delete_later=True)
        return index

    def discard_episode(self) -> None:
        """Drop the frames buffered since the last save (the staging dataset stays for the next try)."""
        if self._dataset is not None:
            self._dataset.clear_episode_buffer()

    def close(self) -> None:
        """Drop any unsaved frames (every saved episode is already published)."""
        if self._dataset is not None:
            self._dataset.clear_episode_buffer()
            self._dataset.finalize()
            self._dataset = None
        shutil.rmtree(self.root / STAGING, ignore_errors=True)
        wait_for_deletions()
        shutil.rmtree(self.root / TRASH, ignore_errors=True)


def _next_file(folder: Path, chunks_size: int) -> tuple[int, int]:
    """The (chunk, file) index after the last file under `folder` (0, 0 for none)."""
    from lerobot.datasets.utils import update_chunk_file_indices

    files = [at for path in folder.glob("chunk-*/file-*") if (at := _indices(path))]
    return update_chunk_file_indices(*max(files), chunks_size) if files else (0, 0)


def _prepare(root: Path, metadata: dict[str, Any]) -> int:
    """Turn the finalized one-episode dataset in STAGING/EPISODE into the files that extend `root`,
    in STAGING/PUBLISH; returns the episode's index in `root`."""
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq
    from lerobot.datasets.compute_stats import aggregate_stats
    from lerobot.datasets.io_utils import load_info, load_stats, load_tasks
    from lerobot.datasets.utils import serialize_dict

    episode, out = root / STAGING / EPISODE, root / STAGING / PUBLISH
    recorded = load_info(episode)
    row_table = pq.read_table(next((episode / "meta" / "episodes").glob("*/*.parquet")))
    row = row_table.to_pylist()[0]
    frames = pq.read_table(episode / recorded.data_path.format(chunk_index=0, file_index=0))
    recorded_tasks = load_tasks(episode)
    if has_dataset(root):
        info, tasks, stats = load_info(root), load_tasks(root), load_stats(root)
        index, start = info.total_episodes, info.total_frames
        new_tasks = [task for task in recorded_tasks.index if task not in tasks.index]
        tasks = pd.concat(
            [
                tasks,
                pd.DataFrame(
                    {"task_index": range(len(tasks), len(tasks) + len(new_tasks))},
                    index=pd.Index(new_tasks, name="task"),
                ),
            ]
        )
    else:  # the first episode: the dataset is the one LeRobot created
        info, tasks, stats, new_tasks = recorded, recorded_tasks, None, list(recorded_tasks.index)
        index, start = 0, 0
    video_keys = [key for key, feature in info.features.items() if feature["dtype"] == "video"]
    if new_tasks:
        (out / "meta").mkdir(parents=True, exist_ok=True)
        tasks.to_parquet(out / "meta" / "tasks.parquet")
    task_ids = {int(i): int(tasks.loc[task, "task_index"]) for task, i in recorded_tasks["task_index"].items()}
    task_names = {int(i): task for task, i in tasks["task_index"].items()}

    data_at = _next_file(root / "data", info.chunks_size)
    frames = _reindex(frames, index, start, task_ids)
    data_path = out / info.data_path.format(chunk_index=data_at[0], file_index=data_at[1])
    data_path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(frames, data_path)
    video_columns = {}
    for key in video_keys:
        at = _next_file(root / "videos" / key, info.chunks_size)
        target = out / info.video_path.format(video_key=key, chunk_index=at[0], file_index=at[1])
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(episode / recorded.video_path.format(video_key=key, chunk_index=0, file_index=0), target)
        video_columns |= {
            f"videos/{key}/chunk_index": at[0],
            f"videos/{key}/file_index": at[1],
            f"videos/{key}/from_timestamp": row[f"videos/{key}/from_timestamp"],
            f"videos/{key}/to_timestamp": row[f"videos/{key}/to_timestamp"],
        }
    new_row = _episode_row(info, frames, index, start, data_at, video_columns, _kept_stats(row), task_names)
    new_row["meta/episodes/chunk_index"], new_row["meta/episodes/file_index"] = meta_at = _next_file(
        root / "meta" / "episodes", info.chunks_size
    )
    meta_path = out / "meta" / "episodes" / f"chunk-{meta_at[0]:03d}" / f"file-{meta_at[1]:03d}.parquet"
    meta_path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist([new_row], schema=row_table.schema), meta_path)

    episode_stats = unflatten_stats(new_row)
    stats = aggregate_stats([stats, episode_stats]) if stats is not None else episode_stats
    (out / "meta" / "stats.json").write_text(json.dumps(serialize_dict(stats), indent=4))
    sidecar = root / EPISODES_SIDECAR
    (out / EPISODES_SIDECAR).write_text(
        (sidecar.read_text() if sidecar.exists() else "") + json.dumps({"episode_index": index, **metadata}) + "\n"
    )
    info.total_episodes, info.total_frames, info.total_tasks = index + 1, start + len(frames), len(tasks)
    info.splits = {"train": f"0:{index + 1}"}
    (out / "meta" / "info.json").write_text(json.dumps(info.to_dict(), indent=4))
    return index


def publish(root: str | Path, delete_later: bool = False) -> None:
    """Rename a complete staged episode's files into the root: data and video first, then the task
    list, the episode metadata, stats and sidecar, meta/info.json last. Each rename is atomic, and a
    loader reads the episodes info.json counts, so the root loads at every step; a kill in between
    is finished by running this again (repair() does). Then the staging goes (`delete_later`: in
    the background, see `_delete_later`)."""
    root = Path(root)
    staging, out = root / STAGING, root / STAGING / PUBLISH

    def order(relative: str) -> tuple:
        meta_order = ("meta/tasks.parquet", "meta/episodes/", "meta/stats.json", EPISODES_SIDECAR, "meta/info.json")
        return (next((i for i, prefix in enumerate(meta_order) if relative.startswith(prefix)), -1), relative)

    files = [path.relative_to(out).as_posix() for path in out.rglob("*") if path.is_file()] if out.exists() else []
    for relative in sorted(files, key=order):
        (root / relative).parent.mkdir(parents=True, exist_ok=True)
        os.replace(out / relative, root / relative)
    if delete_later:
        _delete_later(root, staging)
    else:
        shutil.rmtree(staging)


def repair(root: str | Path) -> list[str]:
    """Make a dataset consistent again after a kill or damage; returns what was done, one line each."""
    root = Path(root)
    fixes = []
    staging = root / STAGING
    if (staging / COMPLETE).exists():
        publish(root)
        fixes.append(f"published the episode saved in {STAGING}/ just before the recorder stopped")
    elif staging.exists():
        shutil.rmtree(staging)
        fixes.append(f"removed {STAGING}/: the episode in progress when the recorder stopped (never saved)")
    shutil.rmtree(root / TRASH, ignore_errors=True)  # stagings published before a kill: nothing to report
    for leftover in [*root.glob("tmp*"), root / "images"]:  # temp frames of an unsaved episode (LeRobot in place)
        if leftover.is_dir():
            shutil.rmtree(leftover)
            fixes.append(f"removed {leftover.name}/: frames of an episode that was never saved")
    return fixes + _reconcile(root)


def _move_aside(root: Path, path: Path, why: str) -> str:
    relative = path.relative_to(root)
    target = root / DAMAGED / relative
    while target.exists():
        target = target.with_name(target.name + ".1")
    target.parent.mkdir(parents=True, exist_ok=True)
    os.replace(path, target)
    return f"moved {relative} to {target.relative_to(root)}: {why}"


def _indices(path: Path) -> tuple[int, int] | None:
    """(chunk, file) of a LeRobot file path, None for other files (e.g. a temporary one)."""
    match = _FILE_NAME.search(path.as_posix())
    return (int(match.group(1)), int(match.group(2))) if match else None


def _video_seconds(path: Path) -> float | None:
    """The duration of a video file, None if it is missing or unreadable."""
    import av

    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            return float(stream.duration * stream.time_base) if stream.duration else float(container.duration / 1e6)
    except Exception:
        return None


def _reconcile(root: Path) -> list[str]:
    """Episodes = the readable data files with readable videos; metadata, info, stats and sidecar follow."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq
    from lerobot.datasets.io_utils import load_info

    fixes: list[str] = []
    info = load_info(root)
    video_keys = [key for key, feature in info.features.items() if feature["dtype"] == "video"]
    tolerance = 1.5 / info.fps

    rows, meta_files, schema = {}, [], None
    for path in sorted((root / "meta" / "episodes").glob("*/*.parquet")):
        try:
            table = pq.read_table(path)
        except Exception:
            fixes.append(_move_aside(root, path, "unreadable episode metadata (rebuilt from the data files)"))
            continue
        meta_files.append(path)
        schema = table.schema
        rows.update((row["episode_index"], row) for row in table.to_pylist())

    episodes = []  # (old index, data path, frames table, metadata row, rebuilt?)
    claimed_videos: dict[Path, int] = {}
    for path in sorted((root / "data").glob("*/*.parquet")):
        try:
            table = pq.read_table(path)
        except Exception:
            fixes.append(_move_aside(root, path, "unreadable data file (no parquet footer: truncated)"))
            continue
        chunk, file = _indices(path)
        found, videos_ok = [], True
        for old in sorted(set(table.column("episode_index").to_pylist())):
            frames = table.filter(pc.equal(table.column("episode_index"), old))
            row = rows.get(old)
            if row is not None and (row["data/chunk_index"], row["data/file_index"], row["length"]) != (
                chunk,
                file,
                len(frames),
            ):
                row = None  # metadata of another recording of this index: rebuild from what is here
            for key in video_keys:
                where = (row[f"videos/{key}/chunk_index"], row[f"videos/{key}/file_index"]) if row else (chunk, file)
                video = root / info.video_path.format(video_key=key, chunk_index=where[0], file_index=where[1])
                seconds = _video_seconds(video)
                end = row[f"videos/{key}/to_timestamp"] if row else len(frames) / info.fps
                if seconds is None or seconds + tolerance < end or (row is None and video in claimed_videos):
                    videos_ok = False
                else:
                    claimed_videos.setdefault(video, old)
            found.append((old, path, frames, row))
        if not videos_ok:
            videos = [
                root / info.video_path.format(video_key=key, chunk_index=chunk, file_index=file) for key in video_keys
            ]
            fixes.append(_move_aside(root, path, "its video is missing or unreadable"))
            fixes += [_move_aside(root, video, "a damaged video") for video in videos if video.exists()]
            continue
        episodes += found

    episodes.sort(key=lambda episode: episode[0])
    without_frames = sorted(set(rows) - {episode[0] for episode in episodes})
    if without_frames:
        fixes.append(f"dropped the metadata of episodes {without_frames}: no readable frames")
    changed = bool(fixes)
    kept_rows, start = [], 0
    for new, (old, path, frames, row) in enumerate(episodes):
        renumbered = old != new or frames.column("index")[0].as_py() != start
        if renumbered:
            frames = _reindex(frames, new, start)
            temporary = path.with_name(path.name + ".tmp")
            pq.write_table(frames, temporary)
            os.replace(temporary, path)
        if row is None or renumbered:
            row = _rebuilt_row(root, info, video_keys, path, frames, new, start, row)
            fixes.append(
                f"rebuilt the metadata of episode {new} from {path.relative_to(root)}"
                + (f" (was episode {old})" if old != new else "")
            )
            changed = True
        kept_rows.append(row)
        start += len(frames)
    if changed:
        _write_episode_rows(root, kept_rows, schema, meta_files)
    fixes += _write_totals(root, info, kept_rows, changed)
    fixes += _renumber_sidecar(root, [episode[0] for episode in episodes])
    return fixes


def _reindex(frames, episode_index: int, start: int, task_ids: dict[int, int] | None = None):
    """A one-episode frames table under a new episode index and first frame index (task ids mapped)."""
    import numpy as np
    import pyarrow as pa

    n = len(frames)
    columns = {"episode_index": np.full(n, episode_index), "index": np.arange(start, start + n)}
    if task_ids:
        columns["task_index"] = [task_ids[task] for task in frames.column("task_index").to_pylist()]
    for name, values in columns.items():
        field = frames.schema.field(name)
        frames = frames.set_column(frames.schema.get_field_index(name), field, pa.array(values, field.type))
    return frames


def _rebuilt_row(
    root: Path, info, video_keys: list[str], path: Path, frames, episode_index: int, start: int, previous: dict | None
) -> dict:
    """The meta/episodes row of an episode found in `path`: its video columns and stats from the
    `previous` row, or for a lost row from the video file beside (same chunk and file index)."""
    from lerobot.datasets.io_utils import load_tasks

    tasks = load_tasks(root)
    if previous is not None:
        columns = {name: value for name, value in previous.items() if name.startswith("videos/")}
        known_stats = _kept_stats(previous)
    else:
        (chunk, file), columns, known_stats = _indices(path), {}, {}
        for key in video_keys:
            columns |= {
                f"videos/{key}/chunk_index": chunk,
                f"videos/{key}/file_index": file,
                f"videos/{key}/from_timestamp": 0.0,
                f"videos/{key}/to_timestamp": len(frames) / info.fps,
            }
            known_stats[key] = _video_stats(
                root / info.video_path.format(video_key=key, chunk_index=chunk, file_index=file)
            )
    return _episode_row(
        info,
        frames,
        episode_index,
        start,
        _indices(path),
        columns,
        known_stats,
        {int(index): task for task, index in tasks["task_index"].items()},
    )


def _episode_row(
    info,
    frames,
    episode_index: int,
    start: int,
    data_at: tuple[int, int],
    video_columns: dict,
    known_stats: dict,
    task_names: dict[int, str],
) -> dict:
    """A meta/episodes row as LeRobot writes it: indices, data and video locations, per-episode stats
    (those not `known_stats` computed from the frames)."""
    import numpy as np
    from lerobot.datasets.compute_stats import compute_episode_stats
    from lerobot.utils.utils import flatten_dict

    numeric = {
        key: feature
        for key, feature in info.features.items()
        if key not in known_stats
        and feature["dtype"] not in ("video", "image", "string")
        and key in frames.column_names
    }
    stats = compute_episode_stats({key: np.asarray(frames.column(key).to_pylist()) for key in numeric}, numeric)
    row = {"episode_index": episode_index,
           "tasks": [task_names[index] for index in sorted(set(frames.column("task_index").to_pylist()))],
           "length": len(frames), "data/chunk_index": data_at[0], "data/file_index": data_at[1],
           "dataset_from_index": start, "dataset_to_index": start + len(frames), **video_columns,
           **flatten_dict({"stats": stats | known_stats})}  # fmt: skip
    return {key: value.tolist() if isinstance(value, np.ndarray) else value for key, value in row.items()}


def unflatten_stats(row: dict) -> dict:
    """The per-episode stats of a meta/episodes row, as numpy arrays by feature."""
    import numpy as np
    from lerobot.utils.utils import unflatten_dict

    stats = unflatten_dict({key: value for key, value in row.items() if key.startswith("stats/")})["stats"]
    return {key: {name: np.asarray(value) for name, value in feature.items()} for key, feature in stats.items()}


def _kept_stats(row: dict) -> dict:
    """The stats of a row that stay true when its episode is moved (all but those of RENUMBERED)."""
    return {key: stats for key, stats in unflatten_stats(row).items() if key not in RENUMBERED}


def _video_stats(video: Path) -> dict:
    """Per-channel stats of a video's frames in [0, 1], shaped as LeRobot stores them ((3, 1, 1))."""
    import av
    import numpy as np
    from lerobot.datasets.compute_stats import get_feature_stats

    with av.open(str(video)) as container:
        frames = np.stack([frame.to_ndarray(format="rgb24") for frame in container.decode(video=0)])
    stats = get_feature_stats(frames.transpose(0, 3, 1, 2), axis=(0, 2, 3), keepdims=True)
    return {name: value if name == "count" else np.squeeze(value / 255.0, axis=0) for name, value in stats.items()}


def _write_episode_rows(root: Path, rows: list[dict], schema, old_files: list[Path]) -> None:
    """All rows into one meta/episodes file (written aside, then renamed over the old ones)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    for row in rows:
        row["meta/episodes/chunk_index"], row["meta/episodes/file_index"] = 0, 0
    table = pa.Table.from_pylist(rows, schema=schema) if schema is not None and rows else pa.Table.from_pylist(rows)
    temporary = root / "meta" / "episodes.rebuilt.parquet"  # outside meta/episodes/*/, which loaders read
    pq.write_table(table, temporary)
    for path in old_files:
        path.unlink()  # superseded: every row it held whose frames still exist is in the new file
    target = root / "meta" / "episodes" / "chunk-000" / "file-000.parquet"
    target.parent.mkdir(parents=True, exist_ok=True)
    os.replace(temporary, target)


def _write_totals(root: Path, info, rows: list[dict], changed: bool) -> list[str]:
    """info.json's counts and stats.json, from the episode rows."""
    from lerobot.datasets.compute_stats import aggregate_stats
    from lerobot.datasets.utils import serialize_dict

    frames = sum(row["length"] for row in rows)
    counted = (info.total_episodes, info.total_frames) == (len(rows), frames)
    if counted and not changed:
        return []
    fixes = [] if counted else [f"meta/info.json: {info.total_episodes} -> {len(rows)} episodes ({frames} frames)"]
    info.total_episodes, info.total_frames = len(rows), frames
    info.splits = {"train": f"0:{len(rows)}"}
    if rows:
        stats = aggregate_stats([unflatten_stats(row) for row in rows])
        _write_atomically(root / "meta" / "stats.json", json.dumps(serialize_dict(stats), indent=4))
    else:
        (root / "meta" / "stats.json").unlink(missing_ok=True)
    _write_atomically(root / "meta" / "info.json", json.dumps(info.to_dict(), indent=4))
    return fixes


def _renumber_sidecar(root: Path, old_indices: list[int]) -> list[str]:
    """Sidecar records follow their episodes; those of lost episodes go to damaged/."""
    records = {record["episode_index"]: record for record in read_episode_sidecar(root)}
    task = read_recording_info(root).get("task")
    kept = [
        {**records.get(old, {"task": task, "recovered": True}), "episode_index": new}
        for new, old in enumerate(old_indices)
    ]
    lost = [record for index, record in records.items() if index not in old_indices]
    if kept == list(records.values()):
        return []
    _write_atomically(root / EPISODES_SIDECAR, "".join(json.dumps(record) + "\n" for record in kept))
    fixes = [f"{EPISODES_SIDECAR}: {len(records)} -> {len(kept)} records"]
    if lost:
        with (root / DAMAGED / "torcs_episodes.jsonl").open("a") as aside:
            aside.writelines(json.dumps(record) + "\n" for record in lost)
        fixes.append(f"moved the records of {len(lost)} lost episodes to {DAMAGED}/torcs_episodes.jsonl")
    return fixes
