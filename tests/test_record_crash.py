"""Killing torcs-record loses at most the episode in progress; --resume continues the dataset."""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import time

import pytest
from _hub_fixtures import subprocess_env, write_tiny_dataset

ARGS = ("--task", "lap", "--frames", "20", "--image-size", "32x48")


def _start(root, episodes: int) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "torcs_recording.cli", *ARGS, "--episodes", str(episodes), "--root", str(root)],
        env=subprocess_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_episodes(root, count: int, process: subprocess.Popen, timeout: float = 120) -> None:
    sidecar = root / "meta" / "torcs_episodes.jsonl"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if sidecar.exists() and len(sidecar.read_text().splitlines()) >= count:
            return
        assert process.poll() is None, process.communicate()[1][-3000:]
        time.sleep(0.02)
    pytest.fail(f"no {count} episodes within {timeout} s")


def _load(root):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset("local/crash", root=root, video_backend="pyav")
    dataset[len(dataset) - 1]  # the last frame decodes
    return dataset


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT, signal.SIGTERM], ids=["SIGKILL", "SIGINT", "SIGTERM"])
def test_kill_mid_recording_then_resume(tmp_path, sig, capsys):
    root = tmp_path / "crash"
    process = _start(root, episodes=50)
    _wait_for_episodes(root, 2, process)
    time.sleep(0.15)  # into the next episode
    process.send_signal(sig)
    stdout, stderr = process.communicate(timeout=60)
    if sig == signal.SIGKILL:
        assert process.returncode == -signal.SIGKILL
    else:  # a graceful stop at the next frame, whatever the recorder was doing when the signal came
        assert process.returncode == 128 + sig, stderr[-2000:]
        # The command to paste repeats every option the run was given.
        command = shlex.join(["torcs-record", *ARGS, "--episodes", "50", "--root", str(root), "--resume"])
        assert f"continue with: {command}" in stdout

    from torcs_recording.store import read_episode_sidecar

    kept = _load(root).num_episodes  # stock LeRobot loads it as the kill left it, before any repair
    assert 2 <= kept < 50
    assert [record["episode_index"] for record in read_episode_sidecar(root)] == list(range(kept))

    from torcs_recording.cli import main

    staging = root / ".staging"
    unfinished = staging.exists() and not (staging / "COMPLETE").exists()  # the episode in progress: dropped
    assert sig == signal.SIGKILL or not staging.exists()  # a graceful stop leaves no staging behind
    assert main([*ARGS, "--episodes", str(kept + 2), "--root", str(root), "--resume"]) == 0
    assert ("repair: removed .staging/" in capsys.readouterr().out) == unfinished
    dataset = _load(root)
    assert dataset.num_episodes == kept + 2 and len(dataset) == 20 * (kept + 2)
    records = read_episode_sidecar(root)
    assert [record["episode_index"] for record in records] == list(range(kept + 2))
    seeds = [record["seed"] for record in records]
    assert len(set(seeds)) == len(seeds)  # resume never re-records a seed
    assert not list(root.glob("tmp*"))


# The recorder killed when an episode is complete but not yet published (what repair publishes).
KILL_BEFORE_PUBLISHING = """
import os, sys
import torcs_recording.store as store
store.publish = lambda *args, **kwargs: os._exit(9)
from torcs_recording.cli import main
main({args!r})
"""


def test_resume_after_a_kill_before_publishing_records_the_next_seed(tmp_path, capsys):
    from torcs_recording.cli import main
    from torcs_recording.store import read_episode_sidecar

    root = tmp_path / "crash"
    assert main([*ARGS, "--episodes", "2", "--root", str(root)]) == 0
    args = [*ARGS, "--episodes", "3", "--root", str(root), "--resume"]
    killed = subprocess.run(
        [sys.executable, "-c", KILL_BEFORE_PUBLISHING.format(args=args)],
        env=subprocess_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert killed.returncode == 9, killed.stderr[-2000:]
    assert (root / ".staging" / "COMPLETE").exists()
    assert main([*ARGS, "--episodes", "4", "--root", str(root), "--resume"]) == 0
    assert "repair: published" in capsys.readouterr().out
    assert [record["seed"] for record in read_episode_sidecar(root)] == [0, 1, 2, 3]
    assert _load(root).num_episodes == 4


def test_ctrl_c_during_start_up_exits_130_without_a_traceback(tmp_path):
    root = tmp_path / "startup"
    process = _start(root, episodes=1)
    time.sleep(0.5)  # loading torch, numba kernels and the simulator (seconds), before any frame
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr[-2000:]
    assert "Traceback" not in stderr and "torcs-record: interrupted" in stderr, stderr[-2000:]
    assert not root.exists()  # nothing half-created


# Start-up replaced by a stand-in that waits for the Ctrl-C where numba and scipy were when one went wrong.
STAND_IN_START_UP = """
import sys, time, torcs_recording.cli as cli
def loading(_as_command):
    print("loading", flush=True)
    {body}
cli.quiet_datasets = loading
sys.exit(cli.main())
"""
IN_EVAL = "eval('time.sleep(60)')"  # seen in CI: CPython then made the exit death by SIGINT
SWALLOWED = "try: time.sleep(60)\n    except KeyboardInterrupt: pass"  # as numba's ctypes callbacks do


@pytest.mark.parametrize("body", [IN_EVAL, SWALLOWED], ids=["in_eval", "swallowed"])
def test_ctrl_c_wherever_start_up_is_exits_130_having_written_nothing(tmp_path, body):
    (tmp_path / "stand_in.py").write_text(STAND_IN_START_UP.format(body=body))
    env = subprocess_env()
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), env["PYTHONPATH"]])
    root = tmp_path / "startup"  # run with -m, as the other tests run torcs-record: the eval case needs it
    process = subprocess.Popen(
        [sys.executable, "-m", "stand_in", *ARGS, "--episodes", "1", "--root", str(root)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert process.stdout.readline() == "loading\n"
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr[-2000:]
    assert "torcs-record: interrupted" in stderr and "Traceback" not in stderr, stderr[-2000:]
    assert not root.exists()


def test_resume_prints_what_repair_did_and_keeps_the_readable_episodes(tmp_path, capsys):
    from torcs_recording.cli import main

    root = write_tiny_dataset(tmp_path / "damaged", episodes=3)
    data = root / "data" / "chunk-000" / "file-001.parquet"
    data.write_bytes(data.read_bytes()[:100])  # truncated: no parquet footer
    assert (
        main(["--task", "pass_left", "--episodes", "2", "--image-size", "32x48", "--root", str(root), "--resume"]) == 0
    )  # the two readable episodes are all that was asked for
    out = capsys.readouterr().out
    assert "repair: moved data/chunk-000/file-001.parquet to damaged/" in out and "truncated" in out
    assert (root / "damaged" / "data" / "chunk-000" / "file-001.parquet").exists()
    assert _load(root).num_episodes == 2
