"""A LeRobot dataset that stock `LeRobotDataset` loads at every instant, whatever kills the recorder.

LeRobot writes parquet footers and episode metadata only in `finalize()`, in place: a writer killed
inside a save leaves files that do not load. `EpisodeStore` therefore writes each episode into a
staging copy of the dataset (`.staging/` in the root: a copy of meta/ that LeRobot is resumed on),
finalizes it there, marks it complete, and only then publishes it: each new file is renamed into the
root (an atomic step), `meta/info.json` last. Each episode is its own data, video and
episode-metadata file. A kill before the mark loses that episode only (it was never saved); a kill
after it is finished by `repair()`, which `--resume` runs first.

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
from pathlib import Path
from typing import Any

EPISODES_SIDECAR = "meta/torcs_episodes.jsonl"
RECORDING_INFO = "meta/torcs_recording.json"
STAGING = ".staging"  # the episode being written; published into the root once complete
COMPLETE = "COMPLETE"  # in STAGING: that episode is saved and finalized, so publish it
DAMAGED = "damaged"  # what repair() could not read, moved aside under its relative path
# meta/ files a save rewrites, staged as copies (meta/episodes files are only ever added: the last one is linked).
REWRITTEN_META = ("meta/info.json", "meta/stats.json", "meta/tasks.parquet", EPISODES_SIDECAR)
_FILE_NAME = re.compile(r"chunk-(\d+)/file-(\d+)\.\w+$")


def has_dataset(root: str | Path) -> bool:
    return (Path(root) / "meta" / "info.json").exists()


def is_leftover_only(root: str | Path) -> bool:
    """A root holding no episode: what a recorder stopped before its first saved episode leaves."""
    root = Path(root)
    files = {path.relative_to(root).as_posix() for path in root.rglob("*") if path.is_file()}
    return not has_dataset(root) and all(name.startswith(f"{STAGING}/") or name == RECORDING_INFO for name in files)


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
    """Appends episodes to a LeRobot dataset; each `save_episode` is published whole when it returns."""

    def __init__(self, root: str | Path, repo_id: str, dataset=None, repairs: list[str] | None = None) -> None:
        self.root = Path(root)
        self.repo_id = repo_id
        self.repairs = repairs or []  # what opening had to mend, for the user to read
        self._dataset = dataset  # open for writing in STAGING, or None between episodes

    @classmethod
    def create(cls, root: str | Path, repo_id: str, fps: int, features: dict, recording: dict) -> EpisodeStore:
        """A new dataset at `root` (which holds no episode yet)."""
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        from torcs_recording.schema import video_encoder

        root = Path(root)
        shutil.rmtree(root / STAGING, ignore_errors=True)
        write_recording_info(root, recording)
        dataset = LeRobotDataset.create(repo_id, fps, features, root=root / STAGING, rgb_encoder=video_encoder(),
                                        streaming_encoding=True)
        return cls(root, repo_id, dataset)

    @classmethod
    def open(cls, root: str | Path, repo_id: str) -> EpisodeStore:
        """An existing dataset, repaired first, to append to."""
        return cls(root, repo_id, repairs=repair(root))

    @property
    def num_episodes(self) -> int:
        return len(read_episode_sidecar(self.root))

    def add_frame(self, frame: dict) -> None:
        if self._dataset is None:
            self._dataset = self._stage()
        self._dataset.add_frame(frame)

    def save_episode(self, metadata: dict[str, Any]) -> int:
        """Write the buffered frames as a new episode with its metadata and publish it; returns its index."""
        if self._dataset is None or not self._dataset.has_pending_frames():
            raise RuntimeError("save_episode() needs at least one add_frame() first")
        staging = self.root / STAGING
        index = self._dataset.meta.total_episodes
        with (staging / EPISODES_SIDECAR).open("a") as sidecar:
            sidecar.write(json.dumps({"episode_index": index, **metadata}) + "\n")
        self._dataset.save_episode()
        self._dataset.finalize()
        self._dataset = None
        (staging / COMPLETE).touch()
        publish(self.root)
        return index

    def discard_episode(self) -> None:
        """Drop the frames buffered since the last save."""
        if self._dataset is not None:
            self._dataset.clear_episode_buffer()

    def close(self) -> None:
        """Drop any unsaved frames (every saved episode is already published)."""
        if self._dataset is not None:
            self._dataset.clear_episode_buffer()
            self._dataset.finalize()
            self._dataset = None
        shutil.rmtree(self.root / STAGING, ignore_errors=True)

    def _stage(self):
        """LeRobot resumed on a staging copy of meta/ (data and videos are only added, never read)."""
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        from torcs_recording.schema import video_encoder

        staging = self.root / STAGING
        shutil.rmtree(staging, ignore_errors=True)
        for relative in REWRITTEN_META:
            if (self.root / relative).exists():
                (staging / relative).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(self.root / relative, staging / relative)
        # LeRobot continues from the last episode's row only, and loading rows costs more the more
        # there are: the staging copy links just the file that holds the last episode.
        last = max((self.root / "meta" / "episodes").glob("*/*.parquet"), key=_indices)
        target = staging / last.relative_to(self.root)
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.link(last, target)
        except OSError:  # a file system without hard links
            shutil.copy2(last, target)
        return LeRobotDataset.resume(self.repo_id, root=staging, rgb_encoder=video_encoder(), streaming_encoding=True)


def publish(root: str | Path) -> None:
    """Rename a complete staged episode's files into the root: data and video first, then the task
    list, the episode metadata, stats and sidecar, meta/info.json last. Each rename is atomic, and a
    loader reads the episodes info.json counts, so the root loads at every step; a kill in between
    is finished by running this again (repair() does)."""
    root = Path(root)
    staging = root / STAGING

    def order(relative: str) -> tuple:
        meta_order = ("meta/tasks.parquet", "meta/episodes/", "meta/stats.json", EPISODES_SIDECAR, "meta/info.json")
        return (next((i for i, prefix in enumerate(meta_order) if relative.startswith(prefix)), -1), relative)

    files = [path.relative_to(staging).as_posix() for path in staging.rglob("*") if path.is_file()]
    for relative in sorted((f for f in files if f.split("/")[0] in ("data", "videos", "meta")), key=order):
        target = root / relative
        if relative.startswith("meta/episodes/") and target.exists():
            continue  # a link to an episode file the root already has
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staging / relative, target)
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


def _indices(path: Path) -> tuple[int, int]:
    chunk, file = _FILE_NAME.search(path.as_posix()).groups()
    return int(chunk), int(file)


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
                chunk, file, len(frames)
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
            videos = [root / info.video_path.format(video_key=key, chunk_index=chunk, file_index=file)
                      for key in video_keys]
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
            frames = _renumber(path, frames, new, start)
        if row is None or renumbered:
            row = _episode_row(root, info, video_keys, path, frames, new, start, row)
            fixes.append(f"rebuilt the metadata of episode {new} from {path.relative_to(root)}" +
                         (f" (was episode {old})" if old != new else ""))
            changed = True
        kept_rows.append(row)
        start += len(frames)
    if changed:
        _write_episode_rows(root, kept_rows, schema, meta_files)
    fixes += _write_totals(root, info, kept_rows, changed)
    fixes += _renumber_sidecar(root, [episode[0] for episode in episodes])
    return fixes


def _renumber(path: Path, frames, episode_index: int, start: int):
    """Rewrite a one-episode data file under a new episode index / first frame index (atomically)."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    n = len(frames)
    for name, values in (("episode_index", np.full(n, episode_index)), ("index", np.arange(start, start + n))):
        position = frames.schema.get_field_index(name)
        field = frames.schema.field(name)
        frames = frames.set_column(position, field, pa.array(values, field.type))
    temporary = path.with_name(path.name + ".tmp")
    pq.write_table(frames, temporary)
    os.replace(temporary, path)
    return frames


def _episode_row(root: Path, info, video_keys: list[str], path: Path, frames, episode_index: int, start: int,
                 previous: dict | None) -> dict:
    """meta/episodes row of one episode from its data file (and its video's, for a lost row)."""
    import numpy as np
    from lerobot.datasets.compute_stats import compute_episode_stats
    from lerobot.datasets.io_utils import load_tasks
    from lerobot.utils.utils import flatten_dict

    chunk, file = _indices(path)
    n = len(frames)
    tasks = load_tasks(root)
    names = {int(index): task for task, index in zip(tasks.index, tasks["task_index"], strict=True)}
    numeric = {key: feature for key, feature in info.features.items()
               if feature["dtype"] not in ("video", "image", "string") and key in frames.column_names}
    stats = compute_episode_stats({key: np.asarray(frames.column(key).to_pylist()) for key in numeric}, numeric)
    row = {"episode_index": episode_index,
           "tasks": [names[index] for index in sorted(set(frames.column("task_index").to_pylist()))],
           "length": n, "data/chunk_index": chunk, "data/file_index": file,
           "dataset_from_index": start, "dataset_to_index": start + n}  # fmt: skip
    for key in video_keys:
        if previous is not None:
            row.update({name: value for name, value in previous.items() if name.startswith(f"videos/{key}/")})
            stats[key] = _row_stats(previous, key)
        else:
            video = root / info.video_path.format(video_key=key, chunk_index=chunk, file_index=file)
            row.update({f"videos/{key}/chunk_index": chunk, f"videos/{key}/file_index": file,
                        f"videos/{key}/from_timestamp": 0.0, f"videos/{key}/to_timestamp": n / info.fps})
            stats[key] = _video_stats(video)
    row.update(flatten_dict({"stats": stats}))
    return {key: value.tolist() if isinstance(value, np.ndarray) else value for key, value in row.items()}


def _row_stats(row: dict, key: str) -> dict:
    import numpy as np

    prefix = f"stats/{key}/"
    return {name[len(prefix):]: np.asarray(value) for name, value in row.items() if name.startswith(prefix)}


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
    from lerobot.utils.utils import unflatten_dict

    frames = sum(row["length"] for row in rows)
    counted = (info.total_episodes, info.total_frames) == (len(rows), frames)
    if counted and not changed:
        return []
    fixes = [] if counted else [f"meta/info.json: {info.total_episodes} -> {len(rows)} episodes ({frames} frames)"]
    info.total_episodes, info.total_frames = len(rows), frames
    info.splits = {"train": f"0:{len(rows)}"}
    per_episode = [unflatten_dict({k: v for k, v in row.items() if k.startswith("stats/")})["stats"] for row in rows]
    if per_episode:
        import numpy as np

        stats = aggregate_stats([{key: {name: np.asarray(value) for name, value in feature.items()}
                                  for key, feature in episode.items()} for episode in per_episode])
        _write_atomically(root / "meta" / "stats.json", json.dumps(serialize_dict(stats), indent=4))
    else:
        (root / "meta" / "stats.json").unlink(missing_ok=True)
    _write_atomically(root / "meta" / "info.json", json.dumps(info.to_dict(), indent=4))
    return fixes


def _renumber_sidecar(root: Path, old_indices: list[int]) -> list[str]:
    """Sidecar records follow their episodes; those of lost episodes go to damaged/."""
    records = {record["episode_index"]: record for record in read_episode_sidecar(root)}
    task = read_recording_info(root).get("task")
    kept = [{**records.get(old, {"task": task, "recovered": True}), "episode_index": new}
            for new, old in enumerate(old_indices)]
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
