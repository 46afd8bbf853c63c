"""torcs-eval's episodes on a Ray cluster (`--vectorization=ray`): the same episodes, spread out.

The checkpoint folder travels once as its files (JSON and safetensors); each actor loads it, builds
its own eval env on its node (any backend there) and drives chunks of (seed, code) episodes with
`drive_policy`, the loop torcs-eval drives locally. Results come back as JSON, video frames as
safetensors bytes. Evaluation episodes follow the policy's mean, so each is the same wherever it runs.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from torcs_lerobot.cluster.pool import WorkerPool
from torcs_lerobot.cluster.runtime import connect, disconnect
from torcs_lerobot.cluster.wire import arrays_from_bytes, arrays_to_bytes, folder_files, write_folder
from torcs_lerobot.evaluation.policy_eval import EpisodeResult, drive_policy, make_eval_env
from torcs_lerobot.training.factory import Batcher, load_policy

Job = tuple[int, int, bool]  # seed, code, whether to keep its video frames
EPISODES_PER_CALL = 5


class EvalWorker:
    """A Ray actor: the checkpoint's policy and one eval env; drives chunks of jobs."""

    def __init__(self, files: dict[str, bytes], env: dict) -> None:
        from lerobot.utils.import_utils import register_third_party_plugins

        register_third_party_plugins()
        torch.set_num_threads(1)
        self.policy, preprocessor, _ = load_policy(write_folder(files), "cpu")
        self.batch_of = Batcher(preprocessor, torch.device("cpu"))
        self.env = make_eval_env(**env)

    def drive(self, jobs: str) -> list[tuple[str, bytes]]:
        out = []
        for seed, code, video in json.loads(jobs):
            frames = [] if video else None
            result = drive_policy(self.env, self.policy, self.batch_of, seed, code, frames)
            out.append((json.dumps(asdict(result)), arrays_to_bytes({"frames": np.stack(frames)}) if frames else b""))
        return out

    def close(self) -> None:
        self.env.close()


def drive_on_ray(policy_path: str | Path, env: dict, jobs: list[Job], *, address: str | None, workers: int,
                 cpus_per_worker: float = 1.0) -> list[tuple[EpisodeResult, list | None]]:  # fmt: skip
    """The episodes `jobs` driven by `workers` Ray actors: (result, video frames or None) per job, in order."""
    ray = connect(address)
    try:
        files = ray.put(folder_files(Path(policy_path)))
        pool = WorkerPool(EvalWorker, workers, (files, env), cpus_per_worker=cpus_per_worker)
        chunks = [json.dumps(jobs[i : i + EPISODES_PER_CALL]) for i in range(0, len(jobs), EPISODES_PER_CALL)]
        try:
            results = [item for chunk in pool.map("drive", chunks) for item in chunk]
        finally:
            pool.close()
    finally:
        disconnect()
    return [(EpisodeResult(**json.loads(result)), list(arrays_from_bytes(frames)["frames"]) if frames else None)
            for result, frames in results]  # fmt: skip
