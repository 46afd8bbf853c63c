"""`torcs-hub push` / `torcs-hub pull`: datasets and policies through a Hugging Face hub or a mirror.

Two ways up, one way down:
- push to a git-backed mirror such as olah (`--mirror DIR`, its mirrors-path, or `--git-url URL`):
  the folder is committed with a git dir kept outside it (images/ and temp folders left out, as
  `push_to_hub` does), datasets tagged `v3.0`; pushing unchanged content again makes no commit;
- push to an uploadable hub (`--endpoint`, default `HF_ENDPOINT`): `LeRobotDataset.push_to_hub` on
  huggingface.co; elsewhere the same uploads without its card validation, which is hard-wired to
  huggingface.co (the card is already in the folder's README.md);
- pull through huggingface_hub and `LeRobotDataset`, from `HF_ENDPOINT` (read when huggingface_hub
  is imported, so `main` sets it before importing anything that imports it).
Policies are model repos: a folder with config.json and model.safetensors.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

DATASET_TAG = "v3.0"  # LeRobot's CODEBASE_VERSION: what LeRobotDataset pulls by default
# What no loader reads: temp and set-aside files.
LEFT_OUT = ["images/", "tmp*/", "*.tmp", ".staging/", ".trash/", "damaged/"]
POLICY_FILES = ("config.json", "model.safetensors")
REPO_ID_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,95}/[A-Za-z0-9][A-Za-z0-9_.-]{0,95}")
GIT_IDENTITY = ["-c", "user.name=torcs-hub", "-c", "user.email=torcs-hub@localhost"]


class HubError(RuntimeError):
    """A push or pull that cannot go ahead; the message names the fix."""


def check_repo_id(repo_id: str) -> tuple[str, str]:
    """'org/name' -> (org, name)."""
    if not REPO_ID_PATTERN.fullmatch(repo_id) or ".." in repo_id or "--" in repo_id or repo_id.endswith(".git"):
        raise HubError(
            f"bad repo id {repo_id!r}: write ORG/NAME with letters, digits, '-', '_' or '.', e.g. local/pass_left"
        )
    org, name = repo_id.split("/")
    return org, name


def check_folder(root: Path, repo_type: str) -> None:
    """A dataset has meta/info.json; a policy has config.json and model.safetensors."""
    if repo_type == "dataset":
        if not (root / "meta" / "info.json").exists():
            raise HubError(f"{root} is not a LeRobot dataset (no meta/info.json): pass the dataset's root folder")
    else:
        missing = [name for name in POLICY_FILES if not (root / name).exists()]
        if missing:
            raise HubError(
                f"{root} is not a policy folder (missing {', '.join(missing)}): pass a pretrained_model folder"
            )


# -- push -------------------------------------------------------------------------------------------
def push(
    root: str | Path,
    repo_id: str,
    *,
    repo_type: str = "dataset",
    mirror: str | Path | None = None,
    git_url: str | None = None,
    private: bool | None = None,
) -> str:
    """Push a dataset or policy folder; returns where it went."""
    root = Path(root).resolve()
    org, name = check_repo_id(repo_id)
    check_folder(root, repo_type)
    if repo_type == "dataset":
        from torcs_recording.cards import write_card

        write_card(root, repo_id)
    if mirror is not None:
        git_url = str(Path(mirror).resolve() / f"{repo_type}s" / org / name)
    if git_url is not None:
        return git_push(root, git_url, tag=DATASET_TAG if repo_type == "dataset" else None)
    return http_push(root, repo_id, repo_type=repo_type, private=private)


def _git(*args: str, git_dir: Path | None = None, work_tree: Path | None = None, check: bool = True):
    command = ["git", *GIT_IDENTITY]
    if git_dir is not None:
        command.append(f"--git-dir={git_dir}")
    if work_tree is not None:
        command.append(f"--work-tree={work_tree}")
    result = subprocess.run([*command, *args], capture_output=True, text=True, cwd=work_tree)
    if check and result.returncode != 0:
        raise HubError(f"git {args[0]} failed: {result.stderr.strip().splitlines()[-1:] or result.returncode}")
    return result


def git_push(root: Path, url: str, tag: str | None) -> str:
    """Commit `root` on top of the remote's main (no commit if nothing changed), tag, push.

    The git dir is a temporary one outside `root`, so the dataset folder stays a plain folder.
    A local target that does not exist yet is created as a bare repository.
    """
    is_local = "://" not in url and not re.match(r"^[\w.-]+@[\w.-]+:", url)
    if is_local and not Path(url).exists():
        Path(url).parent.mkdir(parents=True, exist_ok=True)
        _git("init", "-q", "--bare", "-b", "main", url)
    with tempfile.TemporaryDirectory(prefix="torcs-hub-git-") as temporary:
        git_dir = Path(temporary) / "git"
        _git("init", "-q", "-b", "main", "--bare", str(git_dir))
        (git_dir / "info" / "exclude").write_text("\n".join(LEFT_OUT) + "\n")
        run = lambda *args, check=True: _git(*args, git_dir=git_dir, work_tree=root, check=check)  # noqa: E731
        run("config", "core.bare", "false")
        fetched = run("fetch", "-q", url, "main:refs/remotes/origin/main", check=False)
        if fetched.returncode != 0 and "couldn't find remote ref" not in fetched.stderr:
            raise HubError(f"cannot reach git remote {url}: {fetched.stderr.strip()}")
        has_main = fetched.returncode == 0
        if has_main:
            run("update-ref", "refs/heads/main", "refs/remotes/origin/main")  # index stays empty
        run("add", "-A", ".")
        changed = not has_main or run("diff", "--cached", "--quiet", "refs/remotes/origin/main", check=False).returncode
        if changed:
            run("commit", "-q", "-m", f"Upload {root.name} with torcs-hub")
        refs = ["main"]
        if tag is not None:
            run("tag", "-f", tag, "HEAD")
            refs.append(f"+refs/tags/{tag}:refs/tags/{tag}")
        run("push", "-q", url, *refs)
    return url


def http_push(root: Path, repo_id: str, *, repo_type: str, private: bool | None) -> str:
    """Upload through huggingface_hub to `HF_ENDPOINT` (needs a hub with write routes)."""
    from huggingface_hub import HfApi, constants

    on_huggingface = constants.ENDPOINT.rstrip("/") == "https://huggingface.co"
    try:
        if repo_type == "dataset" and on_huggingface:
            from lerobot.datasets.lerobot_dataset import LeRobotDataset

            from torcs_recording.cards import card_kwargs

            LeRobotDataset(repo_id, root=root).push_to_hub(private=private, **card_kwargs(root))
        else:
            api = HfApi()
            api.create_repo(repo_id, repo_type=repo_type, private=private, exist_ok=True)
            api.upload_folder(repo_id=repo_id, repo_type=repo_type, folder_path=root, ignore_patterns=LEFT_OUT)
            if repo_type == "dataset":
                from huggingface_hub.errors import RevisionNotFoundError

                with contextlib.suppress(RevisionNotFoundError):
                    api.delete_tag(repo_id, tag=DATASET_TAG, repo_type=repo_type)
                api.create_tag(repo_id, tag=DATASET_TAG, repo_type=repo_type)
    except Exception as error:  # huggingface_hub raises many kinds; the endpoint is the common fix
        raise HubError(
            f"upload to {constants.ENDPOINT} failed ({type(error).__name__}: {str(error).splitlines()[0]}): "
            "check HF_ENDPOINT and your token, or push to a git-backed mirror with --mirror DIR"
        ) from error
    return f"{constants.ENDPOINT}/{'datasets/' if repo_type == 'dataset' else ''}{repo_id}"


# -- pull -------------------------------------------------------------------------------------------
def pull(repo_id: str, dest: str | Path, *, repo_type: str = "dataset", revision: str | None = None) -> Path:
    """Download a dataset (checked by loading it with `LeRobotDataset`) or a policy into empty `dest`."""
    check_repo_id(repo_id)
    dest = Path(dest).resolve()
    if dest.exists() and any(dest.iterdir()):
        raise HubError(f"{dest} is not empty: pull into a new or empty folder")
    import httpx
    from huggingface_hub import constants, snapshot_download
    from huggingface_hub.errors import HfHubHTTPError, LocalEntryNotFoundError, RepositoryNotFoundError

    wanted = os.environ.get("HF_ENDPOINT", constants.ENDPOINT).rstrip("/")
    if constants.ENDPOINT.rstrip("/") != wanted:
        raise HubError(
            f"huggingface_hub was imported with HF_ENDPOINT={constants.ENDPOINT}, not {wanted}: "
            "set HF_ENDPOINT before the process starts (or use the torcs-hub command)"
        )
    endpoint = constants.ENDPOINT
    try:
        if repo_type == "dataset":
            from lerobot.datasets.lerobot_dataset import LeRobotDataset

            LeRobotDataset(repo_id, root=dest, revision=revision)
        else:
            snapshot_download(repo_id, repo_type="model", revision=revision, local_dir=dest)
    except (RepositoryNotFoundError, HfHubHTTPError) as error:
        _remove_empty(dest)
        if isinstance(error, HfHubHTTPError) and error.response is not None and error.response.status_code >= 500:
            raise HubError(f"{endpoint} answered {error.response.status_code} for {repo_id}: retry later") from error
        raise HubError(
            f"no {repo_type} {repo_id!r} at {endpoint}: check the repo id and HF_ENDPOINT, or push it first "
            "(torcs-hub push)"
        ) from error
    except (LocalEntryNotFoundError, httpx.TransportError, ConnectionError) as error:
        _remove_empty(dest)
        raise HubError(
            f"cannot reach the hub at {endpoint}: start the mirror or point HF_ENDPOINT at a running hub"
        ) from error
    return dest


def _remove_empty(folder: Path) -> None:
    """Leave no empty folder behind after a failed pull."""
    for path in sorted(folder.rglob("*"), reverse=True) if folder.exists() else []:
        if path.is_dir() and not any(path.iterdir()):
            path.rmdir()
    if folder.exists() and not any(folder.iterdir()):
        folder.rmdir()


# -- command line -----------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="torcs-hub", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    push_cmd = commands.add_parser("push", help="push a dataset root or a policy folder")
    push_cmd.add_argument("root", type=Path, help="the dataset root (meta/info.json) or policy folder")
    push_cmd.add_argument("--repo-id", required=True, help="ORG/NAME")
    where = push_cmd.add_mutually_exclusive_group()
    where.add_argument("--mirror", type=Path, help="a git-backed mirror's mirrors-path (olah): push by git")
    where.add_argument("--git-url", help="any git remote (path, file://, ssh) to push to")
    where.add_argument("--endpoint", help="an uploadable hub (sets HF_ENDPOINT; default: HF_ENDPOINT)")
    push_cmd.add_argument("--private", action="store_true", default=None)
    pull_cmd = commands.add_parser("pull", help="pull a dataset or policy into an empty folder")
    pull_cmd.add_argument("repo_id", help="ORG/NAME")
    pull_cmd.add_argument("dest", type=Path, help="a new or empty folder")
    pull_cmd.add_argument("--endpoint", help="the hub or mirror URL (sets HF_ENDPOINT; default: HF_ENDPOINT)")
    pull_cmd.add_argument("--revision", help="branch, tag or commit (default: the v3.0 tag for datasets)")
    for command in (push_cmd, pull_cmd):
        command.add_argument(
            "--repo-type",
            choices=("dataset", "model"),
            default="dataset",
            help="dataset, or model for a policy (config.json + model.safetensors)",
        )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.endpoint and "huggingface_hub" not in sys.modules:
        os.environ["HF_ENDPOINT"] = args.endpoint  # read when huggingface_hub is imported
    try:
        if args.command == "push":
            where = push(
                args.root,
                args.repo_id,
                repo_type=args.repo_type,
                mirror=args.mirror,
                git_url=args.git_url,
                private=args.private,
            )
            print(f"pushed {args.root} as {args.repo_type} {args.repo_id} to {where}")
        else:
            dest = pull(args.repo_id, args.dest, repo_type=args.repo_type, revision=args.revision)
            print(f"pulled {args.repo_type} {args.repo_id} into {dest}")
    except HubError as error:
        print(f"torcs-hub: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
