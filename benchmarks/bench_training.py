"""Training speed: iterations per minute of the adversarial loop, this code against an earlier commit,
side by side in one run (absolute speeds on these machines move 2x from day to day; the ratio does not).

Both run the `infogail_pass` preset's settings (networks, camera, schedule) on the same 10 + 10
recorded demonstrations for `ITERATIONS` iterations after the preset's BC initialisation (the loop's
speed is measured; the BC initialisation's is reported apart). The earlier commit `OLD_REF` (the last one
before the speed work of docs/training.md, "Where an iteration's time goes") runs from a `git
archive` of itself with the preset's settings as arguments, and its own default of 2 envs; ours
runs the preset as it is (its 10 envs: one per path of an iteration). Runs alternate old, new, old,
new; the ratio is taken per round and its median is the result. Each phase's seconds per iteration
come from our metrics rows (`seconds_*`).
"""

from __future__ import annotations

import io
import json
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
from pathlib import Path

from benchmarks.bench_learning import demonstrations
from torcs_lerobot.training.presets import preset_path

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "outputs" / "bench_training"
PRESET = "infogail_pass"
OLD_REF = os.environ.get("TRAINING_OLD_REF", "c92d891")  # before the speed work
ITERATIONS = int(os.environ.get("TRAINING_ITERATIONS", 12))
ROUNDS = int(os.environ.get("TRAINING_ROUNDS", 2))
TARGET = 2.0
# The preset's whole BC initialisation: a policy that drives its 60 frames, as in a learning run (after a
# short one most rollouts crash within a few frames, and an iteration times far fewer env steps).
SHORT = {"loop.iterations": ITERATIONS, "time_limit_min": None}
# Settings OLD_REF does not know: both run without them (the BC-regularised step costs a forward pass more).
NEWER = {"bc_weight": 0.0, "bc_batch": 128}
THREADS = {"OMP_NUM_THREADS": "1"}  # as the learning benchmark runs: one torch thread per process


def flat_args(settings: dict, prefix: str = "") -> list[str]:
    """A draccus config as `--a.b=value` arguments (what an older torcs-train without presets takes),
    less the settings OLD_REF does not know and the env count (OLD_REF's own default)."""
    args = []
    for key, value in settings.items():
        if isinstance(value, dict):
            args += flat_args(value, f"{prefix}{key}.")
        elif key not in NEWER and key != "num_envs":
            text = "null" if value is None else json.dumps(value).replace(" ", "") if isinstance(value, list) else value
            args.append(f"--{prefix}{key}={str(text).lower() if isinstance(value, bool) else text}")
    return args


def old_tree() -> Path:
    """The files of OLD_REF (a `git archive`, no work tree needed), and the PYTHONPATH that runs them."""
    tree = WORK / f"old_{OLD_REF}"
    if not (tree / "torcs_lerobot").exists():
        shutil.rmtree(tree, ignore_errors=True)
        archive = subprocess.run(["git", "archive", "--format=tar", OLD_REF], cwd=ROOT, capture_output=True, check=True)
        with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
            tar.extractall(tree, filter="data")
    return tree


def train(label: str, roots: list[Path], round_: int) -> dict:
    out = WORK / f"{label}_{round_}"
    shutil.rmtree(out, ignore_errors=True)
    settings = json.loads(preset_path(PRESET).read_text())
    common = [f"--dataset.root={','.join(map(str, roots))}", f"--output_dir={out}", "--seed=1"]
    env = os.environ | THREADS
    if label == "old":
        tree = old_tree()
        env["PYTHONPATH"] = os.pathsep.join(str(tree / p) for p in (".", "recording", "policies/lerobot_policy_torcs"))
        args = [*flat_args(settings), *common, *flat_args(SHORT)]
        command = [sys.executable, "-c", "from torcs_lerobot.training.cli import main; main()", *args]
        cwd = tree
    else:
        args = [f"--preset={PRESET}", *common, *flat_args(SHORT), *(f"--loop.{k}={v}" for k, v in NEWER.items())]
        command = [sys.executable, "-c", "from torcs_lerobot.training.cli import main; main()", *args]
        cwd = ROOT
    with (WORK / f"{label}_{round_}.log").open("w") as log:
        subprocess.run(command, cwd=cwd, env=env, stdout=log, stderr=subprocess.STDOUT, check=True)
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines() if line.strip()]
    loop_minutes = rows[-1]["minutes"] - rows[0]["minutes"]  # after the first iteration (its longer critic fit)
    result = {"iterations_per_minute": (len(rows) - 1) / loop_minutes, "bc_and_first_iteration_min": rows[0]["minutes"],
              "env_steps_per_iteration": statistics.mean(r["env_steps"] for r in rows[1:])}  # fmt: skip
    phases = sorted({key for row in rows[1:] for key in row if key.startswith("seconds_")})
    if phases:
        result["seconds_per_iteration"] = {p[8:]: statistics.median(r.get(p, 0.0) for r in rows[1:]) for p in phases}
        result["seconds_bc_init"] = rows[0].get("seconds_bc_init")
    return result


def run() -> dict:
    WORK.mkdir(parents=True, exist_ok=True)
    roots = demonstrations("pass")
    rounds = []
    for round_ in range(ROUNDS):
        old, new = train("old", roots, round_), train("new", roots, round_)
        rounds.append({"old": old, "new": new, "ratio": new["iterations_per_minute"] / old["iterations_per_minute"]})
    ratio = statistics.median(r["ratio"] for r in rounds)
    return {
        "preset": PRESET, "old_ref": OLD_REF, "iterations": ITERATIONS, "rounds": rounds,
        "iterations_per_minute_ratio": ratio, "target": TARGET, "met": ratio >= TARGET,
        "method": __doc__.split("\n\n")[1].replace("\n", " "),
    }  # fmt: skip
