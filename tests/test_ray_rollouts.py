"""Rollouts and evaluation on a Ray cluster of two nodes on 127.0.0.1, started and stopped here.

torcs-train runs a tiny iteration on the cluster and resumes; Ray actors drive the same episodes as
the local vector env, frame for frame; a node killed in the middle of an iteration loses no episode
and counts none twice; torcs-eval gives the same report on Ray as locally; nothing is left running.
"""

from __future__ import annotations

import itertools
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import lerobot_policy_torcs  # noqa: F401  (registers the policy types and the torcs env)
import numpy as np
import pytest
import torch
from _policy_fixtures import IMAGE_SIZE, pass_datasets, run_console  # noqa: F401
from test_training_loop import TINY_LOOP, TINY_NETS, common, metrics_of

from torcs_lerobot.cluster.local_cluster import LocalCluster, processes_of
from torcs_lerobot.cluster.runtime import disconnect
from torcs_lerobot.training.factory import Batcher, load_policy
from torcs_lerobot.training.ray_rollouts import RayRollouts
from torcs_lerobot.training.rollout import LocalRollouts, episode_specs, make_actor, make_vector_env

ENV = dict(task="pass", backend="embedded", fps=10, max_frames=6, image_size=IMAGE_SIZE)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    cluster = LocalCluster(tmp_path_factory.mktemp("ray_cluster"), nodes=2, cpus_per_node=1)
    with cluster.driver_environment():  # this process is a driver too
        yield cluster
        disconnect()
    cluster.stop()
    assert not cluster.leftover_processes()


@pytest.fixture(scope="module")
def trained(cluster, pass_datasets, tmp_path_factory):  # noqa: F811
    """torcs-train: one iteration with its rollouts on the cluster's two nodes, then a resumed second."""
    out = tmp_path_factory.mktemp("ray_train") / "run"
    ray_args = ("--env.vectorization=ray", f"--env.ray_address={cluster.address}", "--env.ray_workers=2",
                "--env.num_envs=2")  # fmt: skip
    args = (*common("infogail", pass_datasets["merged"], out), *TINY_NETS, *TINY_LOOP, *ray_args)
    run_console("torcs-train", *args, "--loop.iterations=1", env=cluster.env)
    run_console("torcs-train", *args, "--loop.iterations=2", "--resume=true", env=cluster.env)
    return out


def test_training_iteration_on_two_nodes_and_resume(trained, cluster):
    rows = metrics_of(trained)
    assert [row["iteration"] for row in rows] == [1, 2]
    assert all(row["ray_nodes"] == 2 and row["ray_workers"] == 2 for row in rows)
    assert all(row["ray_retried_chunks"] == 0 and row["ray_bytes_received"] > 0 for row in rows)
    # the weights crossed once per node and iteration, the episodes once back
    weights = (trained / "checkpoints/last/pretrained_model/model.safetensors").stat().st_size
    assert all(1.9 * weights <= row["ray_bytes_sent"] < 2.1 * weights + 10_000 for row in rows)
    episodes = [json.loads(line) for line in (trained / "episodes.jsonl").read_text().splitlines()]
    assert len(episodes) == rows[-1]["episodes"] == 4  # 2 paths per iteration, none lost, none twice
    time.sleep(2)  # the run's actors end with its driver
    actors = [line for line in cluster.leftover_processes() if "RolloutWorker" in line]
    assert not actors, actors


def _policy(trained):
    policy, preprocessor, postprocessor = load_policy(trained / "checkpoints/last/pretrained_model")
    return policy, preprocessor, postprocessor, Batcher(preprocessor, torch.device("cpu"))


def _specs(n: int, first_episode: int = 0):
    return episode_specs(n, iter(range(9100, 9200)), itertools.cycle([0, 1]), run_seed=7, first_episode=first_episode)


def _local_paths(trained, specs, num_envs: int, max_frames: int):
    policy, _, _, batch_of = _policy(trained)
    env = ENV | {"max_frames": max_frames}
    local = LocalRollouts(make_vector_env(num_envs=num_envs, **env), make_actor(policy, batch_of, False), 2)
    try:
        return local.collect(specs)
    finally:
        local.close()


def assert_same_paths(expected, got) -> None:
    assert [(p.seed, p.code) for p in got] == [(p.seed, p.code) for p in expected]
    for a, b in zip(expected, got):
        assert len(a) == len(b) and a.dist_raced == b.dist_raced and a.behaviour == b.behaviour
        np.testing.assert_array_equal(a.actions, b.actions)
        np.testing.assert_array_equal(a.latents, b.latents)
        for key in a.observations:  # every frame, camera included
            np.testing.assert_array_equal(a.observations[key], b.observations[key], err_msg=key)


def test_ray_actors_drive_the_local_episodes_frame_for_frame(trained, cluster):
    policy, preprocessor, postprocessor, _ = _policy(trained)
    specs = _specs(8)
    expected = _local_paths(trained, specs, num_envs=2, max_frames=6)  # the local vector env (torcs)
    rollouts = RayRollouts(policy, preprocessor, postprocessor, ENV, 4, False, address=cluster.address, workers=2)
    try:
        got = rollouts.collect(specs)
        assert rollouts.wire["ray_nodes"] == 2
    finally:
        rollouts.pool.close()
    assert_same_paths(expected, got)
    assert len({p.actions.tobytes() for p in got}) == len(got)  # every episode has noise of its own


def test_a_node_killed_mid_iteration_loses_no_episode(trained, tmp_path):
    """A second cluster, so that the node killed here is no other test's."""
    cluster = LocalCluster(tmp_path / "cluster", nodes=2, cpus_per_node=1)
    env = {key: cluster.env[key] for key in ("RAY_TMPDIR", "RAY_AUTH_TOKEN_PATH")}
    script = f"""
import itertools, json, sys, threading, time
import numpy as np, torch
from lerobot.utils.import_utils import register_third_party_plugins
register_third_party_plugins()
sys.path.insert(0, {str(Path(__file__).parent)!r})
from test_ray_rollouts import ENV, _policy, _specs, _local_paths, assert_same_paths
from torcs_lerobot.training.ray_rollouts import RayRollouts
from pathlib import Path
trained = Path({str(trained)!r})
policy, pre, post, _ = _policy(trained)
specs = _specs(60)
env = ENV | {{"max_frames": 60}}
rollouts = RayRollouts(policy, pre, post, env, 2, False, address={cluster.address!r}, workers=2)
print("READY", flush=True)
sys.stdin.readline()  # the test kills node 1 a moment after this collect starts
got = rollouts.collect(specs)
print(json.dumps(rollouts.wire), flush=True)
assert_same_paths(_local_paths(trained, specs, num_envs=1, max_frames=60), got)
rollouts.close()
print("SAME", flush=True)
"""
    driver = subprocess.Popen([sys.executable, "-c", script], env={**cluster.env, **env}, stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)  # fmt: skip
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(driver.stdout.readline, "")), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 240
        while not any(line.startswith("READY") for line in lines):
            assert driver.poll() is None and time.monotonic() < deadline, "".join(lines)[-3000:]
            time.sleep(0.2)
        driver.stdin.write("go\n")
        driver.stdin.flush()
        # Both workers are driving: 60 episodes of 60 frames take several seconds even on a fast, idle machine
        # (20 were once over before the node was down, and nothing was left to retry).
        time.sleep(1.0)
        cluster.kill_node(1)
        driver.wait(timeout=300)  # never hangs: the lost chunk goes to the worker left
        reader.join(timeout=10)
        output = "".join(lines)
        assert driver.returncode == 0 and "SAME" in output, output[-3000:]
        wire = json.loads(next(line for line in lines if line.startswith("{")))
        assert wire["ray_retried_chunks"] >= 1 and wire["ray_workers"] == 1, wire
    finally:
        if driver.poll() is None:
            driver.kill()
        cluster.stop()
    assert not cluster.leftover_processes()


def test_torcs_eval_on_ray_gives_the_local_report(trained, cluster, tmp_path):
    policy = trained / "checkpoints/last/pretrained_model"
    args = ("torcs-eval", f"--policy.path={policy}", "--task=pass", "--episodes=3", "--expert_episodes=1",
            "--max_frames=6", "--videos=1")  # fmt: skip
    run_console(*args, f"--output_dir={tmp_path / 'local'}")
    run_console(*args, f"--output_dir={tmp_path / 'ray'}", "--vectorization=ray", f"--ray_address={cluster.address}",
                env=cluster.env)  # fmt: skip
    local, ray = (json.loads((tmp_path / name / "eval.json").read_text()) for name in ("local", "ray"))
    assert ray["episodes"] == local["episodes"] and ray["per_code"] == local["per_code"]
    assert sorted(p.name for p in (tmp_path / "ray").glob("*.mp4")) == sorted(
        p.name for p in (tmp_path / "local").glob("*.mp4")
    )


def test_torcs_eval_starts_and_stops_a_local_ray_instance(trained, tmp_path):
    """Without --ray_address: a Ray instance of its own, gone when torcs-eval ends."""
    folder = Path(tempfile.mkdtemp(prefix="ray-"))  # short: Ray's socket paths may not exceed 107 bytes
    env = {**os.environ, "RAY_TMPDIR": str(folder)}
    env.pop("RAY_AUTH_TOKEN_PATH", None)
    run_console("torcs-eval", f"--policy.path={trained / 'checkpoints/last/pretrained_model'}", "--task=pass",
                "--episodes=1", "--expert_episodes=1", "--max_frames=4", "--videos=0", "--vectorization=ray",
                "--ray_workers=1", f"--output_dir={tmp_path / 'eval'}", env=env)  # fmt: skip
    assert (tmp_path / "eval" / "eval.json").exists()
    time.sleep(2)
    left = processes_of(folder)
    shutil.rmtree(folder, ignore_errors=True)
    assert not left, left


def test_without_ray_one_line_says_how_to_install(pass_datasets, tmp_path):  # noqa: F811
    """Ray hidden from the interpreter: torcs-train and torcs-eval stop at start-up with the install line."""
    train = [*common("infogail", pass_datasets["merged"], tmp_path / "t"), "--env.vectorization=ray"]
    for module, args in (("torcs_lerobot.training.cli", train),
                         ("torcs_lerobot.evaluation.eval_cli", ["--vectorization=ray"])):  # fmt: skip
        code = f"import sys; sys.modules['ray'] = None; sys.argv = ['x', *{args!r}]; import {module} as m; m.main()"
        result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
        assert result.returncode != 0
        last = result.stderr.strip().splitlines()[-1]
        assert "=ray needs Ray" in last and last.endswith("pip install 'torcs-lerobot[ray]' (or: pip install ray)")


def test_a_call_that_never_answers_is_driven_again_elsewhere(tmp_path):
    """The pool never hangs: a call past task_timeout_s counts as lost (its actor is killed) and its chunk
    goes to another actor. The work is a stand-in that hangs once; the pool is the real one."""
    script = f"""
import json, os, sys, time
from pathlib import Path
from torcs_lerobot.cluster.pool import WorkerPool
from torcs_lerobot.cluster.runtime import connect, disconnect

class HangsOnce:
    def work(self, chunk):
        flag = Path({str(tmp_path / "hung")!r})
        if chunk == 3 and not flag.exists():
            flag.write_text(str(os.getpid()))
            time.sleep(3600)
        return chunk * 10

    def close(self):
        pass

connect(None, num_cpus=2)
pool = WorkerPool(HangsOnce, 2, cpus_per_worker=0.5, task_timeout_s=5)
start = time.monotonic()
results = pool.map("work", list(range(6)))
print(json.dumps({{"results": results, "retried": pool.stats.retried_chunks, "lost": pool.stats.lost_workers,
                  "seconds": time.monotonic() - start}}))
pool.close()
disconnect()
"""
    folder = Path(tempfile.mkdtemp(prefix="ray-"))
    env = {**os.environ, "RAY_TMPDIR": str(folder)}
    env.pop("RAY_AUTH_TOKEN_PATH", None)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr[-3000:]
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["results"] == [0, 10, 20, 30, 40, 50]
    assert report["retried"] == 1 and report["lost"] == 1 and report["seconds"] < 120
    hung = int((tmp_path / "hung").read_text())
    time.sleep(1)
    assert not Path(f"/proc/{hung}").exists() or "Z" in (Path(f"/proc/{hung}") / "stat").read_text().split()[2]
    assert not processes_of(folder)
    shutil.rmtree(folder, ignore_errors=True)
