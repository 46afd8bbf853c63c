"""Rollouts through Ray against the local vector env, as ratios measured in one run.

A policy of the `infogail_pass` preset's shape (one torcs-train iteration on the recorded pass
demonstrations, no BC steps: the speed does not depend on what it learnt) drives ITERATIONS rounds
of one iteration's rollouts, PATHS episodes of 60 frames on NUM_ENVS envs, three ways:

- local: `make_vector_env` (the torcs vectorization) with NUM_ENVS envs, the policy in this process;
- Ray, 1 node: a local Ray instance, WORKERS actors of NUM_ENVS / WORKERS envs each;
- Ray, 2 nodes: a two-node cluster on 127.0.0.1 (`ray start` twice, one CPU per node), one actor on each.

Reported: env steps per second of each, each Ray figure as a ratio to the local one, Ray's overhead
per iteration (its extra seconds over the local loop's, as a share of the local loop's; goal: at most
10 % at 16 envs) and the bytes that cross between driver and workers per iteration. The rounds
alternate local and Ray, and the medians are compared. This machine has 2 cores: both ways share them.
"""

from __future__ import annotations

import itertools
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch
from lerobot.utils.import_utils import register_third_party_plugins

from benchmarks.bench_learning import demonstrations
from torcs_lerobot.cluster.local_cluster import LocalCluster
from torcs_lerobot.cluster.runtime import disconnect
from torcs_lerobot.training.factory import Batcher, load_policy
from torcs_lerobot.training.ray_rollouts import RayRollouts
from torcs_lerobot.training.rollout import LocalRollouts, episode_specs, make_actor, make_vector_env

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "outputs" / "bench_ray"
NUM_ENVS = int(os.environ.get("RAY_BENCH_ENVS", 16))
PATHS = int(os.environ.get("RAY_BENCH_PATHS", 16))  # one iteration's rollouts
ITERATIONS = int(os.environ.get("RAY_BENCH_ITERATIONS", 3))
WORKERS = 2
ENV = dict(task="pass", backend="embedded", fps=10, max_frames=60, image_size=(56, 100))
OVERHEAD_GOAL = 0.10


def preset_policy() -> Path:
    """One torcs-train iteration of the infogail_pass preset, no BC steps: a policy of its shape."""
    out = WORK / "policy"
    model = out / "checkpoints/last/pretrained_model"
    if not model.exists():
        shutil.rmtree(out, ignore_errors=True)
        roots = ",".join(map(str, demonstrations("pass")))
        subprocess.run([str(Path(sys.executable).parent / "torcs-train"), "--preset=infogail_pass",
                        f"--dataset.root={roots}", f"--output_dir={out}", "--loop.iterations=1", "--loop.bc.steps=0",
                        "--loop.bc.posterior_steps=0"],
                       check=True, capture_output=True)  # fmt: skip
    return model


def timed(collect, iteration: int) -> tuple[float, int, dict]:
    specs = episode_specs(PATHS, iter(range(9000 + PATHS * iteration, 9100 + PATHS * iteration)),
                          itertools.cycle([0, 1]), run_seed=1, first_episode=PATHS * iteration)  # fmt: skip
    start = time.perf_counter()
    paths, wire = collect(specs)
    return time.perf_counter() - start, sum(map(len, paths)), wire


def measure(make_ray, policy, batch_of) -> dict:
    """Alternate rounds of the local loop and of Ray's; medians of seconds per iteration and steps/s."""
    local = LocalRollouts(make_vector_env(num_envs=NUM_ENVS, **ENV), make_actor(policy, batch_of, False), 2)
    ray_rollouts = make_ray()
    rounds = {"local": [], "ray": []}
    try:
        timed(lambda s: (local.collect(s), {}), 99)  # warm-up: worker processes, first frames
        timed(lambda s: (ray_rollouts.collect(s), ray_rollouts.wire), 98)
        for i in range(ITERATIONS):
            rounds["local"].append(timed(lambda s: (local.collect(s), {}), i))
            rounds["ray"].append(timed(lambda s: (ray_rollouts.collect(s), ray_rollouts.wire), i))
    finally:
        local.close()
        ray_rollouts.close()
    seconds = {k: statistics.median(r[0] for r in v) for k, v in rounds.items()}
    steps = {k: statistics.median(r[1] / r[0] for r in v) for k, v in rounds.items()}
    wire = rounds["ray"][-1][2]
    return {
        "local_steps_per_s": steps["local"], "ray_steps_per_s": steps["ray"],
        "ray_vs_local_steps": steps["ray"] / steps["local"],
        "local_s_per_iteration": seconds["local"], "ray_s_per_iteration": seconds["ray"],
        "ray_overhead": seconds["ray"] / seconds["local"] - 1.0,
        "bytes_sent_per_iteration": wire.get("ray_bytes_sent"),
        "bytes_received_per_iteration": wire.get("ray_bytes_received"),
        "nodes": wire.get("ray_nodes"), "workers": wire.get("ray_workers"),
    }  # fmt: skip


def measure_mode(mode: str) -> dict:
    """One configuration, in a process of its own: Ray keeps one cluster's credentials per process."""
    register_third_party_plugins()
    torch.set_num_threads(1)
    policy, preprocessor, postprocessor = load_policy(preset_policy())
    batch_of = Batcher(preprocessor, torch.device("cpu"))
    args = (policy, preprocessor, postprocessor, ENV, NUM_ENVS, False)
    if mode == "one_node":
        try:
            return measure(lambda: RayRollouts(*args, workers=WORKERS), policy, batch_of)
        finally:
            disconnect()
    cluster = LocalCluster(Path(tempfile.mkdtemp(prefix="bench-ray-")), nodes=2, cpus_per_node=1)
    try:
        with cluster.driver_environment():
            try:
                return measure(lambda: RayRollouts(*args, address=cluster.address, workers=WORKERS), policy, batch_of)
            finally:
                disconnect()
    finally:
        cluster.stop()


def run() -> dict:
    preset_policy()  # trained once, before the measurements
    results = {}
    for mode in ("one_node", "two_nodes"):
        out = subprocess.run([sys.executable, "-m", "benchmarks.bench_ray", mode], check=True, capture_output=True,
                             text=True, cwd=ROOT)  # fmt: skip
        results[mode] = json.loads(out.stdout.strip().splitlines()[-1])
    overhead = results["one_node"]["ray_overhead"]
    return {
        **results,
        "targets": {"ray_overhead_at_most": OVERHEAD_GOAL, "met": overhead <= OVERHEAD_GOAL},
        "settings": {
            "num_envs": NUM_ENVS,
            "paths_per_iteration": PATHS,
            "iterations": ITERATIONS,
            "workers": WORKERS,
            **ENV,
        },  # fmt: skip
        "measured": "local make_vector_env (torcs) against RayRollouts on the same policy, specs and env count, "
        "rounds alternated, medians; ratios only compare within this run",
    }


if __name__ == "__main__":
    print(json.dumps(measure_mode(sys.argv[1])))
