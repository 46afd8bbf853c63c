"""The README's record -> train -> eval commands run as written, at tiny size, so they cannot drift from
the code: the block after the `readme-test` marker is read from README.md, each command is run in a
fresh folder with a few size arguments appended (the last of a repeated argument wins)."""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
TINY = {
    "torcs-record": ["--episodes", "1"],
    "torcs-train": [
        "--env.num_envs=1", "--env.max_frames=6", "--loop.iterations=1", "--loop.first_paths=2",
        "--loop.paths_per_iteration=2", "--loop.bc.steps=2", "--loop.bc.posterior_steps=2",
        "--loop.critic_steps_first=2", "--loop.posterior_steps=2", "--loop.value_steps=2", "--loop.bc_batch=8",
    ],
    "torcs-eval": ["--episodes=1", "--expert_episodes=1", "--max_frames=6", "--videos=0"],
}  # fmt: skip


def readme_commands() -> list[list[str]]:
    """The commands of the bash block that follows the `readme-test` marker, continuation lines joined."""
    text = (REPO_ROOT / "README.md").read_text()
    block = re.search(r"<!-- readme-test:.*?-->\n```bash\n(.*?)```", text, re.DOTALL)
    assert block, "README.md has no bash block after a `<!-- readme-test: ... -->` marker"
    joined = block.group(1).replace("\\\n", " ")
    return [shlex.split(line) for line in joined.splitlines() if line.strip() and not line.startswith("#")]


def test_the_readme_block_is_record_train_eval():
    names = [command[0] for command in readme_commands()]
    assert names == ["torcs-record", "torcs-record", "torcs-train", "torcs-eval"]


def test_the_readme_commands_run_as_written(tmp_path):
    for command in readme_commands():
        name, *args = command
        result = subprocess.run([str(BIN / name), *args, *TINY[name]], cwd=tmp_path, capture_output=True, text=True,
                                timeout=600)  # fmt: skip
        assert result.returncode == 0, f"{shlex.join(command)}:\n{result.stdout[-2000:]}\n{result.stderr[-3000:]}"
    metrics = (tmp_path / "outputs" / "train" / "infogail_pass" / "metrics.jsonl").read_text().splitlines()
    assert "bc_error_demos" in json.loads(metrics[-1])  # the preset's BC-regularised TRPO step ran
    report = json.loads((tmp_path / "outputs" / "eval" / "infogail_pass" / "eval.json").read_text())
    assert report["task"] == "pass" and set(report["per_code"]) == {"0", "1"}
    assert "success_rate" in report["per_code"]["0"] and "dist_vs_experts" in report["per_code"]["0"]
