"""A trained policy goes through the hub mirror like a dataset: `torcs-hub push --repo-type model`,
then pulled back by `torcs-hub pull` and by LeRobot's own `from_pretrained(repo_id)`."""

from __future__ import annotations

import hashlib

import lerobot_policy_torcs  # noqa: F401  (registers the policy types and the torcs env)
import torch
from _hub_fixtures import run_cli, run_python, shared_mirror  # noqa: F401  (module fixture)
from _policy_fixtures import MERGED_REPO, pass_datasets  # noqa: F401  (session fixture)


def test_policy_push_pull_through_the_mirror(pass_datasets, shared_mirror, tmp_path):  # noqa: F811
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
    from lerobot.policies.factory import make_policy, make_policy_config

    meta = LeRobotDatasetMetadata(MERGED_REPO, root=pass_datasets["merged"])
    torch.manual_seed(0)
    policy = make_policy(make_policy_config("infogail", device="cpu", push_to_hub=False), ds_meta=meta)
    folder = tmp_path / "infogail"
    policy.save_pretrained(folder)
    weights = (folder / "model.safetensors").read_bytes()

    pushed = run_cli(
        "hub",
        "push",
        folder,
        "--repo-id",
        "local/infogail_pass",
        "--repo-type",
        "model",
        "--mirror",
        shared_mirror.mirrors,
    )
    assert pushed.returncode == 0, pushed.stderr
    dest = tmp_path / "pulled"
    pulled = run_cli(
        "hub", "pull", "local/infogail_pass", dest, "--repo-type", "model", endpoint=shared_mirror.endpoint
    )
    assert pulled.returncode == 0, pulled.stderr
    assert (dest / "model.safetensors").read_bytes() == weights
    loaded = type(policy).from_pretrained(dest)
    expected, got = policy.state_dict(), loaded.state_dict()
    assert expected.keys() == got.keys() and all(torch.equal(expected[k], got[k]) for k in expected)

    # LeRobot's own loader, by repo id, against the mirror (HF_ENDPOINT is read at import).
    code = (
        "import hashlib, lerobot_policy_torcs\n"
        "from lerobot.policies.factory import get_policy_class\n"
        "from safetensors.torch import save\n"
        "p = get_policy_class('infogail').from_pretrained('local/infogail_pass')\n"
        "print(p.config.type, hashlib.sha256(save(p.state_dict())).hexdigest())\n"
    )
    result = run_python(code, endpoint=shared_mirror.endpoint, HF_HOME=str(tmp_path / "hf"))
    assert result.returncode == 0, result.stderr[-3000:]
    from safetensors.torch import save

    expected = hashlib.sha256(save(policy.state_dict())).hexdigest()
    assert result.stdout.split()[-2:] == ["infogail", expected]
