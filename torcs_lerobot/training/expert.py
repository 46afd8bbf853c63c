"""Expert demonstrations from one or more LeRobot datasets, held in memory for batch sampling.

The datasets are small (the brief's 10 trajectories of 60 frames per setting), so every frame is
decoded once and kept as uint8; critic and posterior phases then sample batches without touching
the video decoder. `latent_label` is kept apart (`labels`) and never enters a policy batch: it is
only read by evaluation (posterior accuracy).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from lerobot.datasets.compute_stats import aggregate_stats
from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata

from torcs_lerobot.tasks import family_of
from torcs_lerobot.training.buffer import IMAGE_KEY
from torcs_recording.store import read_episode_sidecar, read_recording_info

log = logging.getLogger(__name__)
LABEL_KEY = "latent_label"
OBSERVATION_KEYS = (IMAGE_KEY, "observation.state", "observation.sensors")


@dataclass
class ExpertData:
    observations: dict[str, np.ndarray]  # (N, ...) per key; images (N, 3, H, W) uint8
    actions: np.ndarray  # (N, 3)
    labels: np.ndarray  # (N,) latent labels, evaluation only
    episode_index: np.ndarray  # (N,) episode of each frame, numbered across the datasets
    seeds: list[int]  # scenario seeds the datasets used
    meta: object  # LeRobotDatasetMetadata of the first dataset (features, fps) for make_policy
    stats: dict  # normalisation stats aggregated over the datasets

    def __len__(self) -> int:
        return len(self.actions)

    def sample(self, n: int, rng: np.random.Generator) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """`n` expert (observation, action) pairs drawn uniformly."""
        index = rng.integers(0, len(self), size=n)
        return {key: value[index] for key, value in self.observations.items()}, self.actions[index]


def parse_roots(root: str) -> list[Path]:
    """`--dataset.root=a,b`: one or more dataset folders, comma-separated."""
    roots = [Path(part.strip()) for part in root.split(",") if part.strip()]
    if not roots:
        raise ValueError("--dataset.root is empty: give one or more recorded dataset folders, comma-separated")
    for path in roots:
        if not (path / "meta" / "info.json").exists():
            raise ValueError(
                f"--dataset.root {path} is not a LeRobot dataset (no meta/info.json): record one with torcs-record"
            )
    return roots


# torcs-record's perturbations a preset names (dataset.<key>), and what each gives its demonstrations
PERTURBATIONS = {
    "perturb_steer": "DART: the expert recovering from drift",
    "perturb_lane": "DART on the traffic lane change: the expert pulling out from close behind a slower car",
    "perturb_headway": "DART on following: the expert dropping back from a car followed too close",
    "perturb_reaction": "DART on following: the expert braking hard behind a slower car it came up on fast",
}


def record_option(key: str) -> str:
    """torcs-record's option for PERTURBATIONS' `key` (perturb_lane -> --perturb-lane)."""
    return "--" + key.replace("_", "-")


def check_demonstrations(
    root: str,
    task: str,
    image_size: tuple[int, int] | None,
    fps: int,
    perturbations: dict[str, float | None] | None = None,
) -> None:
    """Refuse, before any long work, demonstrations the run cannot learn from: another task family, or
    another camera size (None: not checked) or frame rate than the env's. Read from each dataset's
    meta/info.json and torcs-record's recording info, nothing decoded (a dataset from elsewhere has no
    recorded task). Demonstrations recorded with another perturbation (PERTURBATIONS' keys: torcs-record's
    --perturb-steer, --perturb-lane, --perturb-headway, --perturb-reaction) than the one a preset was measured with
    (`perturbations`; None or a key left out: not checked) are a warning: they can be learnt from, but
    the preset's results were not measured on them."""
    for path in parse_roots(root):
        info = json.loads((path / "meta" / "info.json").read_text())
        image = info["features"].get(IMAGE_KEY)
        if image is not None and image_size is not None and tuple(image["shape"][:2]) != tuple(image_size):
            height, width = image["shape"][:2]
            raise ValueError(
                f"--dataset.root {path} holds {height}x{width} camera frames, but --env.image_size="
                f"[{image_size[0]},{image_size[1]}]: pass --env.image_size=[{height},{width}]"
            )
        if int(info["fps"]) != fps:
            raise ValueError(f"--dataset.root {path} was recorded at {info['fps']} fps, but --env.fps={fps}: "
                             f"pass --env.fps={info['fps']}")  # fmt: skip
        recording = read_recording_info(path)
        recorded = recording.get("task")
        if recorded is not None and family_of(recorded) != family_of(task):
            raise ValueError(
                f"--dataset.root {path} holds {recorded} demonstrations, but --env.task={task}: pass "
                f"--env.task={family_of(recorded)}, or the {family_of(task)} datasets"
            )
        for key, wanted in (perturbations or {}).items():
            got = recording.get(key, 0.0) if recording else None
            if wanted is None or got is None or got == wanted:
                continue
            option = record_option(key)
            log.warning(
                "--dataset.root %s was recorded with %s %g, but these settings were measured on demonstrations "
                "recorded with %s %g (%s): record them with torcs-record %s %g, or pass --dataset.%s=%g to say "
                "this is meant", path, option, got, option, wanted, PERTURBATIONS[key], option, wanted, key, got,
            )  # fmt: skip


def load_dataset_meta(root: str) -> tuple[object, dict]:
    """(metadata of the first dataset, stats over all of them): the features and normalisation a
    policy is built with, without decoding any video (DDPG learns from the env, not the frames)."""
    metas = [LeRobotDatasetMetadata(f"local/{path.name}", root=path) for path in parse_roots(root)]
    return metas[0], aggregate_stats([meta.stats for meta in metas])


def load_expert_data(root: str, video_backend: str = "pyav") -> ExpertData:
    """Decode every frame of the datasets at `root` (comma-separated folders)."""
    columns: dict[str, list[np.ndarray]] = {key: [] for key in (*OBSERVATION_KEYS, "action", LABEL_KEY)}
    episodes, seeds, stats, meta, offset = [], [], [], None, 0
    for path in parse_roots(root):
        dataset = LeRobotDataset(f"local/{path.name}", root=path, video_backend=video_backend)
        meta = meta or dataset.meta
        stats.append(dataset.meta.stats)
        loader = torch.utils.data.DataLoader(dataset, batch_size=64, shuffle=False, num_workers=0)
        for batch in loader:
            for key in columns:
                if key not in batch:
                    continue
                value = batch[key]
                if key == IMAGE_KEY:
                    value = (value * 255.0).round().to(torch.uint8)
                columns[key].append(value.numpy())
            episodes.append(batch["episode_index"].numpy() + offset)
        offset += dataset.meta.total_episodes
        seeds += _recorded_seeds(path)
    arrays = {key: np.concatenate(parts) for key, parts in columns.items() if parts}
    labels = arrays.pop(LABEL_KEY, np.full(len(arrays["action"]), -1)).reshape(-1)
    actions = arrays.pop("action").astype(np.float32)
    return ExpertData(arrays, actions, labels, np.concatenate(episodes), seeds, meta, aggregate_stats(stats))


def _recorded_seeds(root: Path) -> list[int]:
    """Seeds torcs-record wrote in its per-episode sidecar (none for datasets from elsewhere)."""
    return [int(record["seed"]) for record in read_episode_sidecar(root) if "seed" in record]
