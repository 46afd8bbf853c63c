"""Shared fixtures of the recording and hub tests: a real olah mirror on loopback, tiny datasets.

olah runs from `.venv-olah` (made by `make hub-mirror`: it needs huggingface_hub 2.x, which
LeRobot refuses), offline, on a free port, serving a temporary mirrors folder. Test modules import
these fixtures explicitly.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import urllib.request
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
OLAH_CLI = REPO_ROOT / ".venv-olah" / "bin" / "olah-cli"
RECORDING_PATH = str(REPO_ROOT / "recording")


@dataclass
class Mirror:
    """A running olah: pull from `endpoint`, push by git into `mirrors`."""

    endpoint: str
    mirrors: Path
    process: subprocess.Popen

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def olah_missing_reason() -> str | None:
    """None when the olah mirror can run here, else why not and the fix (for skips, as the TORCS tests do)."""
    if not OLAH_CLI.exists():
        return f"{OLAH_CLI} is missing: run `make hub-mirror` (creates .venv-olah with olah)"
    return None


def start_mirror(folder: Path) -> Mirror:
    """Start olah offline on 127.0.0.1 serving `folder/mirrors`; waits until it answers.

    Without `.venv-olah` the test is skipped with the fix (`make hub-mirror`), not failed."""
    if (reason := olah_missing_reason()) is not None:
        pytest.skip(reason)
    port = _free_port()
    mirrors, cache = folder / "mirrors", folder / "olah-cache"
    mirrors.mkdir(parents=True)
    cache.mkdir()
    config = folder / "olah.toml"
    config.write_text(
        "[basic]\n"
        f'host = "127.0.0.1"\nport = {port}\nrepos-path = "{cache}"\n'
        f'mirrors-path = ["{mirrors}"]\n'
        f'mirror-scheme = "http"\nmirror-netloc = "127.0.0.1:{port}"\nmirror-lfs-netloc = "127.0.0.1:{port}"\n'
        "[accessibility]\noffline = true\n"
    )
    log = (folder / "olah.log").open("w")
    process = subprocess.Popen([str(OLAH_CLI), "-c", str(config)], stdout=log, stderr=subprocess.STDOUT, cwd=folder)
    endpoint = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        if process.poll() is not None:
            pytest.fail(f"olah exited with {process.returncode}: {(folder / 'olah.log').read_text()[-2000:]}")
        try:
            urllib.request.urlopen(f"{endpoint}/api/datasets/none/none/revision/main", timeout=1)
            break
        except urllib.error.HTTPError:  # it answers: up
            break
        except OSError:
            time.sleep(0.1)
    else:
        process.kill()
        pytest.fail("olah did not answer within 30 s")
    return Mirror(endpoint, mirrors, process)


@pytest.fixture
def mirror(tmp_path):
    """A real olah mirror for one test, stopped afterwards."""
    running = start_mirror(tmp_path / "hub")
    yield running
    running.stop()


@pytest.fixture(scope="module")
def shared_mirror(tmp_path_factory):
    """One olah for a test module (tests push distinct repo ids to it)."""
    running = start_mirror(tmp_path_factory.mktemp("hub"))
    yield running
    running.stop()


def subprocess_env(endpoint: str | None = None, **extra: str) -> dict[str, str]:
    """Environment for a child Python: our packages importable, the hub endpoint set before import."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([RECORDING_PATH, str(REPO_ROOT), env.get("PYTHONPATH", "")])
    env["HF_HUB_DISABLE_TELEMETRY"] = "1"
    env.pop("HF_HUB_OFFLINE", None)
    if endpoint is not None:
        env["HF_ENDPOINT"] = endpoint
    env.update(extra)
    return env


def run_python(
    code: str, endpoint: str | None = None, timeout: float = 120, **extra: str
) -> subprocess.CompletedProcess:
    """Run `code` in a fresh interpreter (HF_ENDPOINT is read when huggingface_hub is imported)."""
    return subprocess.run(
        [sys.executable, "-c", code],
        env=subprocess_env(endpoint, **extra),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def run_cli(module: str, *args: str, endpoint: str | None = None, timeout: float = 180) -> subprocess.CompletedProcess:
    """Run one of our console scripts as `python -m torcs_recording.<module>`."""
    return subprocess.run(
        [sys.executable, "-m", f"torcs_recording.{module}", *map(str, args)],
        env=subprocess_env(endpoint),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def tree_bytes(root: Path, skip: tuple[str, ...] = (".cache",)) -> dict[str, bytes]:
    """Every file under `root` (relative path -> bytes), for byte-identity checks."""
    return {
        str(path.relative_to(root)): path.read_bytes()
        for path in sorted(root.rglob("*"))
        if path.is_file() and not any(part in skip for part in path.relative_to(root).parts)
    }


def random_policy_folder(folder: Path) -> Path:
    """A policy folder as `save_pretrained` writes it: config.json + model.safetensors."""
    from safetensors.numpy import save_file

    folder.mkdir(parents=True)
    (folder / "config.json").write_text('{"type": "act", "chunk_size": 4}\n')
    save_file(
        {"weight": np.random.default_rng(0).standard_normal((4, 3)).astype(np.float32)},
        str(folder / "model.safetensors"),
    )
    return folder


def write_tiny_dataset(
    root: Path, repo_id: str = "local/tiny", episodes: int = 2, frames: int = 6, task: str = "pass_left"
) -> Path:
    """A small dataset written by our real writer (`EpisodeStore`) from synthetic frames.

    The hub tests need a dataset, not driving: this keeps them independent of the simulator's speed.
    """
    from torcs_recording.cards import write_card
    from torcs_recording.schema import Frame, dataset_features
    from torcs_recording.store import EpisodeStore, read_episode_sidecar

    store = (
        EpisodeStore.open(root, repo_id)
        if (root / "meta" / "info.json").exists()
        else EpisodeStore.create(
            root,
            repo_id,
            10,
            dataset_features((32, 48)),
            {"task": task, "label_names": ["pass right", "pass left"], "task_text": task},
        )
    )
    rng = np.random.default_rng(len(read_episode_sidecar(root)))
    for _ in range(episodes):
        index = store.num_episodes
        for step in range(frames):
            image = np.full((32, 48, 3), 10 * step + 40 * index, dtype=np.uint8)
            store.add_frame(
                Frame(
                    image, rng.standard_normal(10), rng.standard_normal(79), rng.uniform(0, 1, 3), 1, task
                ).as_lerobot()
            )
        store.save_episode({"task": task, "seed": index, "track": "tl-street", "label": 1})
    store.close()
    write_card(root, repo_id)
    return root
