"""Push to and pull from a real olah mirror: byte-identical round trips, idempotent pushes, errors.

Pushes run in this process (git needs no HF_ENDPOINT); pulls run in a child process, since
huggingface_hub reads HF_ENDPOINT when it is imported.
"""

from __future__ import annotations

import json
import shutil
import subprocess

import _hub_fixtures
import pytest
from _hub_fixtures import random_policy_folder, run_cli, run_python, tree_bytes, write_tiny_dataset

mirror, shared_mirror = _hub_fixtures.mirror, _hub_fixtures.shared_mirror  # fixtures, requested by name


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return write_tiny_dataset(tmp_path_factory.mktemp("tiny") / "tiny")


def push(*args) -> None:
    from torcs_recording.hub import main

    assert main(["push", *map(str, args)]) == 0


def _git(mirror, repo: str, *args: str) -> str:
    git_dir = mirror.mirrors / "datasets" / repo
    return subprocess.run(["git", f"--git-dir={git_dir}", *args], capture_output=True, text=True, check=True).stdout


def test_pushed_dataset_pulls_byte_identical_and_loads(shared_mirror, tiny, tmp_path):
    push(tiny, "--repo-id", "local/tiny", "--mirror", shared_mirror.mirrors)
    tagged, branch = (_git(shared_mirror, "local/tiny", "rev-parse", ref) for ref in ("v3.0", "main"))
    assert tagged == branch

    dest = tmp_path / "pulled"
    pulled = run_cli("hub", "pull", "local/tiny", dest, endpoint=shared_mirror.endpoint)
    assert pulled.returncode == 0, pulled.stderr
    assert tree_bytes(dest) == tree_bytes(tiny)

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset("local/tiny", root=dest, video_backend="pyav")
    assert (dataset.num_episodes, len(dataset)) == (2, 12)
    assert tuple(dataset[len(dataset) - 1]["observation.image"].shape) == (3, 32, 48)


def test_lerobot_dataset_pulls_through_hf_endpoint(shared_mirror, tiny, tmp_path):
    push(tiny, "--repo-id", "local/direct", "--mirror", shared_mirror.mirrors)
    dest = tmp_path / "direct"
    loaded = run_python(
        "from lerobot.datasets.lerobot_dataset import LeRobotDataset\n"
        f"ds = LeRobotDataset('local/direct', root={str(dest)!r})\n"
        "print(ds.num_episodes, ds.meta.info.codebase_version)",
        endpoint=shared_mirror.endpoint,
    )
    assert loaded.returncode == 0, loaded.stderr
    assert loaded.stdout.split()[-2:] == ["2", "v3.0"]
    sidecar = "meta/torcs_episodes.jsonl"
    assert (dest / sidecar).read_bytes() == (tiny / sidecar).read_bytes()


def test_pushing_again_is_idempotent_and_an_update_moves_the_tag(shared_mirror, tiny, tmp_path):
    root = shutil.copytree(tiny, tmp_path / "growing")
    for _ in range(2):
        push(root, "--repo-id", "local/growing", "--mirror", shared_mirror.mirrors)
    assert len(_git(shared_mirror, "local/growing", "rev-list", "main").split()) == 1

    write_tiny_dataset(root, repo_id="local/growing", episodes=1)  # append a third episode
    (root / "images").mkdir()  # LeRobot's temporary frames: never pushed
    (root / "images" / "frame.png").write_bytes(b"x")
    push(root, "--repo-id", "local/growing", "--mirror", shared_mirror.mirrors)
    assert len(_git(shared_mirror, "local/growing", "rev-list", "main").split()) == 2
    tagged, branch = (_git(shared_mirror, "local/growing", "rev-parse", ref) for ref in ("v3.0", "main"))
    assert tagged == branch
    files = _git(shared_mirror, "local/growing", "ls-tree", "-r", "--name-only", "v3.0").split()
    assert "README.md" in files and "meta/torcs_episodes.jsonl" in files
    assert not any(name.startswith(("images/", "tmp")) for name in files)

    dest = tmp_path / "updated"
    assert run_cli("hub", "pull", "local/growing", dest, endpoint=shared_mirror.endpoint).returncode == 0
    assert json.loads((dest / "meta" / "info.json").read_text())["total_episodes"] == 3
    shutil.rmtree(root / "images")
    assert tree_bytes(dest) == tree_bytes(root)


def test_policy_round_trip_as_a_model_repo(shared_mirror, tmp_path):
    policy = random_policy_folder(tmp_path / "policy")
    push(policy, "--repo-id", "local/policy", "--repo-type", "model", "--mirror", shared_mirror.mirrors)
    dest = tmp_path / "pulled-policy"
    pulled = run_cli("hub", "pull", "local/policy", dest, "--repo-type", "model", endpoint=shared_mirror.endpoint)
    assert pulled.returncode == 0, pulled.stderr
    assert tree_bytes(dest) == tree_bytes(policy)


def test_bad_inputs_give_one_line_errors(shared_mirror, tiny, tmp_path, capsys):
    from torcs_recording.hub import main

    to_mirror = ["--mirror", str(shared_mirror.mirrors)]
    cases = [
        (["push", str(tiny), "--repo-id", "not a repo", *to_mirror], "bad repo id"),
        (["push", str(tmp_path), "--repo-id", "local/x", *to_mirror], "not a LeRobot dataset"),
        (
            ["push", str(tmp_path), "--repo-id", "local/x", "--repo-type", "model", *to_mirror],
            "missing config.json, model.safetensors",
        ),
        (["pull", "local/tiny", str(tiny)], "is not empty"),
    ]
    for argv, expected in cases:
        assert main(argv) == 2
        error = capsys.readouterr().err.strip()
        assert error.startswith("torcs-hub: error: ") and expected in error and "\n" not in error, error

    missing = run_cli("hub", "pull", "local/missing", tmp_path / "a", endpoint=shared_mirror.endpoint)
    assert missing.returncode == 2
    assert "no dataset 'local/missing'" in missing.stderr and "push it first" in missing.stderr
    assert not (tmp_path / "a").exists()

    upload = run_cli("hub", "push", tiny, "--repo-id", "local/tiny", "--endpoint", shared_mirror.endpoint)
    assert upload.returncode == 2  # olah has no write routes: the error points at git
    assert f"upload to {shared_mirror.endpoint} failed" in upload.stderr and "--mirror DIR" in upload.stderr


def test_stopped_server(mirror, tmp_path):
    mirror.stop()
    down = run_cli("hub", "pull", "local/tiny", tmp_path / "b", endpoint=mirror.endpoint)
    assert down.returncode == 2
    assert "cannot reach the hub" in down.stderr and len(down.stderr.strip().splitlines()) == 1


def test_record_with_push_lands_in_the_mirror(shared_mirror, tmp_path):
    from torcs_recording.cli import main

    root = tmp_path / "lap"
    assert (
        main(
            [
                "--task",
                "lap",
                "--episodes",
                "1",
                "--frames",
                "20",
                "--image-size",
                "32x48",
                "--root",
                str(root),
                "--repo-id",
                "local/lap",
                "--push",
                "--mirror",
                str(shared_mirror.mirrors),
            ]
        )
        == 0
    )
    dest = tmp_path / "pulled"
    assert run_cli("hub", "pull", "local/lap", dest, endpoint=shared_mirror.endpoint).returncode == 0
    assert tree_bytes(dest) == tree_bytes(root)
