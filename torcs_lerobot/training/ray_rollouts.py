"""Rollouts on a Ray cluster (`--env.vectorization=ray`): actors own the envs, the learner stays here.

    driver (torcs-train)                               Ray actor (any node)
      policy folder (JSON + safetensors), once  ---->    loads the policy, builds its own vector env
      weights (safetensors bytes), once per iteration -> (one object in the store, fetched once per node)
      episode specs (JSON)                      ---->    collect_paths(its envs, the policy, the specs)
      paths (safetensors bytes + JSON)          <----

Each actor holds `envs_per_worker` envs of any backend on its node (the embedded simulator, an SCR
server, TORCS instances there) and drives chunks of `envs_per_worker` episodes. An episode depends only
on the weights and its `EpisodeSpec` (seed, code, noise seed), so a chunk that a lost actor leaves is
driven again, identically, by another (cluster/pool.py). With as many envs per actor as the local
vector env has, an actor's episodes equal the local ones frame for frame; with other batch sizes they
agree to the float rounding of a batched forward pass (about 1e-7 on the actions).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import tempfile
from pathlib import Path

import torch
from safetensors.torch import load as load_tensors
from safetensors.torch import save as save_tensors

from torcs_lerobot.cluster.pool import WorkerPool
from torcs_lerobot.cluster.runtime import connect, disconnect
from torcs_lerobot.cluster.wire import arrays_from_bytes, arrays_to_bytes, folder_files, write_folder
from torcs_lerobot.training.buffer import Path as RolloutPath
from torcs_lerobot.training.factory import Batcher, load_policy
from torcs_lerobot.training.rollout import EpisodeSpec, collect_paths, make_actor, make_vector_env

log = logging.getLogger(__name__)
WorkerEnv = dict  # make_vector_env's keyword arguments but num_envs and vectorization
ARRAY_FIELDS = ("observations", "final_observation", "actions", "env_rewards", "latents")


# -- the wire format of a path ------------------------------------------------------------------------
def path_to_wire(path: RolloutPath) -> tuple[bytes, str]:
    """A path as (safetensors bytes of its arrays, JSON of the rest)."""
    arrays = {f"obs/{key}": value for key, value in path.observations.items()}
    arrays |= {f"final/{key}": value for key, value in path.final_observation.items()}
    arrays |= {"actions": path.actions, "env_rewards": path.env_rewards}
    if path.latents is not None:
        arrays["latents"] = path.latents
    meta = {f.name: getattr(path, f.name) for f in dataclasses.fields(path) if f.name not in ARRAY_FIELDS}
    return arrays_to_bytes(arrays), json.dumps(meta)


def path_from_wire(data: bytes, meta: str) -> RolloutPath:
    arrays = arrays_from_bytes(data)
    part = lambda prefix: {k.removeprefix(prefix): v for k, v in arrays.items() if k.startswith(prefix)}
    return RolloutPath(observations=part("obs/"), final_observation=part("final/"), actions=arrays["actions"],
                       env_rewards=arrays["env_rewards"], latents=arrays.get("latents"),
                       **json.loads(meta))  # fmt: skip


def weights_to_wire(policy: torch.nn.Module) -> bytes:
    return save_tensors({key: value.detach().cpu().contiguous() for key, value in policy.state_dict().items()})


def policy_folder_files(policy, preprocessor, postprocessor) -> dict[str, bytes]:
    """The policy saved as LeRobot saves it (config, processors, weights), as files by name."""
    with tempfile.TemporaryDirectory(prefix="torcs-policy-") as folder:
        policy.save_pretrained(folder)
        preprocessor.save_pretrained(folder)
        postprocessor.save_pretrained(folder)
        return folder_files(Path(folder))


# -- the actor ----------------------------------------------------------------------------------------
class RolloutWorker:
    """A Ray actor: a copy of the policy and its own vector env; drives chunks of episode specs."""

    def __init__(self, files: dict[str, bytes], env: WorkerEnv, num_envs: int, causal: bool) -> None:
        from lerobot.utils.import_utils import register_third_party_plugins

        register_third_party_plugins()  # our policy types register themselves on import
        torch.set_num_threads(1)  # one core per actor; the pool places actors by CPUs
        self.policy, preprocessor, _ = load_policy(write_folder(files), "cpu")
        self.latent_dim = getattr(self.policy.config, "latent_dim", 0)
        self.act = make_actor(self.policy, Batcher(preprocessor, torch.device("cpu")), causal)
        # sync: the actor is one process on one core; its envs step one after another in it
        self.envs = make_vector_env(num_envs=num_envs, vectorization="sync", **env)

    def rollout(self, specs: str, weights: bytes) -> list[tuple[bytes, str]]:
        self.policy.load_state_dict(load_tensors(weights))
        paths = collect_paths(self.envs, self.act, [EpisodeSpec(**s) for s in json.loads(specs)], self.latent_dim)
        return [path_to_wire(path) for path in paths]

    def node(self) -> str:
        import ray

        return ray.get_runtime_context().get_node_id()

    def close(self) -> None:
        self.envs.close()


# -- the driver's side --------------------------------------------------------------------------------
class RayRollouts:
    """`collect(specs)` like the local loop's, driven by `workers` Ray actors of `envs_per_worker` envs."""

    def __init__(self, policy, preprocessor, postprocessor, env: WorkerEnv, num_envs: int, causal: bool, *,
                 address: str | None = None, workers: int = 2, cpus_per_worker: float = 1.0,
                 task_timeout_s: float = 900.0) -> None:  # fmt: skip
        self.ray = connect(address)
        self.policy = policy
        self.envs_per_worker = math.ceil(num_envs / workers)
        files = self.ray.put(policy_folder_files(policy, preprocessor, postprocessor))
        self.pool = WorkerPool(RolloutWorker, workers, (files, env, self.envs_per_worker, causal),
                               cpus_per_worker=cpus_per_worker, task_timeout_s=task_timeout_s)  # fmt: skip
        self.wire: dict = {}  # what crossed in the last collect (metrics rows carry it)
        self._counted_actors: tuple[int, ...] = ()
        self._nodes = 0
        log.info("Ray rollouts: %d workers x %d envs", len(self.pool.workers), self.envs_per_worker)

    def collect(self, specs: list[EpisodeSpec]) -> list[RolloutPath]:
        weights = weights_to_wire(self.policy)
        weights_ref = self.ray.put(weights)  # once per iteration, whatever the number of actors
        chunks = [json.dumps([dataclasses.asdict(s) for s in specs[i : i + self.envs_per_worker]])
                  for i in range(0, len(specs), self.envs_per_worker)]  # fmt: skip
        retried = self.pool.stats.retried_chunks
        results = self.pool.map("rollout", chunks, weights_ref)
        received = [item for chunk in results for item in chunk]
        # The weights cross to each node once (its actors share its object store), the specs to each call.
        nodes = self._node_count()
        self.wire = {"ray_bytes_sent": len(weights) * nodes + sum(map(len, chunks)),
                     "ray_bytes_received": sum(len(data) + len(meta) for data, meta in received),
                     "ray_retried_chunks": self.pool.stats.retried_chunks - retried,
                     "ray_workers": len(self.pool.workers), "ray_nodes": nodes}  # fmt: skip
        if len(self.pool.workers) < self.pool.size:  # replace lost workers where the cluster has room
            self.pool.replenish(timeout_s=10.0)
        return [path_from_wire(data, meta) for data, meta in received]

    def _node_count(self) -> int:
        """Nodes the pool's actors are on, asked again only when the pool's actors changed."""
        actors = tuple(map(id, self.pool.workers))
        if actors != self._counted_actors:
            self._counted_actors, self._nodes = actors, len(set(self.pool.call_all("node")))
        return self._nodes

    def close(self) -> None:
        self.pool.close()
        disconnect()
