"""Shared data of the policy tests: tiny pass_left / pass_right datasets recorded by the real
`torcs-record`, merged by the real `lerobot-edit-dataset`, made once per test session.

The datasets live under pytest's session base temp folder, so every test module that imports the
fixture reuses them (a module-level fixture imported into several modules would record twice). Under
pytest-xdist (`make test`) each worker has a base temp folder of its own; the datasets then go to
their common parent, recorded by whichever worker comes first while the other waits on a file lock.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from filelock import FileLock
from lerobot.configs.policies import PreTrainedConfig
from lerobot.utils.import_utils import register_third_party_plugins

BIN = Path(sys.executable).parent
IMAGE_SIZE = (32, 48)  # height, width: the recorder's smallest useful camera
RECORD_ARGS = ("--episodes", "2", "--frames", "60", "--image-size", f"{IMAGE_SIZE[0]}x{IMAGE_SIZE[1]}", "--seed", "0")
MERGED_REPO = "local/torcs_pass"


def tiny_infogail_config(**overrides) -> PreTrainedConfig:
    """An infogail config with networks a few channels wide: the real classes at test size."""
    register_third_party_plugins()
    return PreTrainedConfig.get_choice_class("infogail")(
        device="cpu", push_to_hub=False, cnn_channels=(4, 4, 4, 4), trunk_channels=4, hidden_dims=(16,),
        critic_channels=(4, 4), critic_image_size=(16, 16), critic_hidden_dims=(8,), **overrides,
    )  # fmt: skip


def run_console(script: str, *args: str, timeout: float = 300, env: dict | None = None) -> subprocess.CompletedProcess:
    """Run an installed console script of the venv (torcs-record, lerobot-train, ...); fail with its output."""
    result = subprocess.run([str(BIN / script), *map(str, args)], capture_output=True, text=True, timeout=timeout,
                            env=env)  # fmt: skip
    if result.returncode != 0:
        pytest.fail(f"{script} exited with {result.returncode}:\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}")
    return result


@pytest.fixture(scope="session")
def pass_datasets(tmp_path_factory) -> dict[str, Path]:
    """{"pass_left": root, "pass_right": root, "merged": root} (2 episodes x 60 frames each, 32x48)."""
    session = tmp_path_factory.getbasetemp()
    base = (session.parent if os.environ.get("PYTEST_XDIST_WORKER") else session) / "policy_datasets"
    roots = {task: base / task for task in ("pass_left", "pass_right")} | {"merged": base / "merged"}
    with FileLock(f"{base}.lock"):
        if (roots["merged"] / "meta" / "info.json").exists():
            return roots
        for task in ("pass_left", "pass_right"):
            repo = f"local/{task}"
            run_console("torcs-record", "--task", task, *RECORD_ARGS, "--root", roots[task], "--repo-id", repo)
        run_console(
            "lerobot-edit-dataset", f"--new_repo_id={MERGED_REPO}", f"--new_root={roots['merged']}",
            "--operation.type=merge", "--operation.repo_ids=['local/pass_left', 'local/pass_right']",
            f"--operation.roots=['{roots['pass_left']}', '{roots['pass_right']}']",
        )  # fmt: skip
    return roots
