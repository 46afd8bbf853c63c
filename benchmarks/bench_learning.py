"""Learning targets (InfoGAIL, Li, Song, Ermon 2017; Directed-InfoGAIL, Sharma et al. 2019): train on
the embedded backend with torcs-train, evaluate with torcs-eval on EVAL_SEEDS, compare with the targets.

Each run is one torcs-train process with a 28-minute wall budget on this 2-core machine, then
torcs-eval (100 held-out episodes per code, posterior accuracy on expert pairs recorded on evaluation
seeds). The suite runs piecewise: `LEARNING_RUNS=infogail_pass:1,infogail_pass:2 python -m
benchmarks.run learning` runs those (run:training seed) and merges them into results/learning.json,
so each result is kept as it lands; `LEARNING_EVAL_ONLY=1` only evaluates runs already trained.

CPU sizing (every run alike, nothing tuned on evaluation seeds): a 56x100 camera instead of the
brief's 110x200, and small networks (CNN 16/32/32/32, trunk convs 32 instead of 256, MLP 128-64);
the schedule is torcs-train's default (InfoGAIL's official values, scaled down: see config.py).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "outputs" / "bench_learning"
RESULTS = Path(__file__).parent / "results"
BIN = Path(sys.executable).parent
IMAGE = (56, 100)
TIME_LIMIT_MIN = float(os.environ.get("LEARNING_TIME_LIMIT_MIN", 15))  # wall budget of a training run
# Runs with their own budget: 500-frame rollouts, and turn (set when turn was still improving at 15 minutes;
# with the range finders and first-frame BC its rollouts reach code -> behaviour 1.0 within 16 iterations).
MINUTES = {"gail_traffic": 20.0, "infogail_traffic": 20.0, "infogail_turn": 25.0, "infogail_turn_camera": 25.0}
DEMOS = {"pass": ("pass_left", "pass_right"), "turn": ("turn_inside", "turn_outside"), "mixed": ("mixed",),
         "traffic": ("traffic",)}  # fmt: skip
# Demonstrations per setting: 40 (the official InfoGAIL code has 80 per task; 10, the default of
# torcs-record, leaves BC crashing into the car ahead), 20 in traffic (InfoGAIL's Table 2).
DEMO_EPISODES = {"traffic": 20, "mixed": 20}
DEFAULT_DEMO_EPISODES = 40
# What decides the recorded demonstrations: a cached set is recorded again when any of these changed.
DEMO_SOURCES = (
    "torcs_lerobot/experts",
    "torcs_lerobot/sim",
    "torcs_lerobot/tracks",
    "torcs_lerobot/render",
    "torcs_lerobot/tasks.py",
    "torcs_lerobot/driving.py",
    "recording/torcs_recording",
)
POLICY_NETS = ("--policy.cnn_channels=[16,32,32,32]", "--policy.trunk_channels=32", "--policy.hidden_dims=[128,64]")
SMALL_NETS = (*POLICY_NETS, "--policy.critic_channels=[16,32,32]", "--policy.log_std_init=-3.0")
BC_STEPS, BC_LR = 2000, 1e-3  # the BC initialisation of the adversarial runs, and the BC baseline


def loop_args(paths: int = 10) -> tuple[str, ...]:
    """The adversarial schedule: `paths` rollouts per iteration, until the run's wall budget."""
    return ("--loop.iterations=400", f"--loop.paths_per_iteration={paths}", f"--loop.first_paths={paths}",
            f"--loop.bc.steps={BC_STEPS}", f"--loop.bc.lr={BC_LR}",
            "--loop.value_steps=10", "--loop.value_batch=64", "--loop.posterior_steps=20")  # fmt: skip


LOOP = loop_args()
# pass and turn: Q fitted to the demonstrations' inferred codes only. Fitted to the rollouts' codes as
# well, it followed a collapse (training seed 3: both codes passed right, Q on demonstrations 0.92).
DEMO_Q = ("--loop.posterior_rollout_weight=0",)
BC = (*POLICY_NETS, f"--steps={BC_STEPS}", f"--policy.optimizer_lr={BC_LR}")
# the official code's turn reward: 1.2 + 0.2 D + log Q; codes that mean the same lane in left- and
# right-hand corners (the mirrored k-means start, bc_init.py)
TURN = (
    SMALL_NETS
    + LOOP
    + DEMO_Q
    + (
        "--loop.reward.survival_bonus=1.2",
        "--loop.reward.critic_weight=0.2",
        "--loop.bc.kmeans=mirrored",
        "--loop.bc.first_frames=3",
    )
)
TRAFFIC = (*SMALL_NETS, *loop_args(paths=4), "--env.max_frames=500")  # 500-frame rollouts: 4 per iteration
# run name -> (policy type, task family of the demonstrations and rollouts, extra torcs-train args)
RUNS = {
    # BC: torcs_bc through stock lerobot-train, the same network and steps as the BC initialisation
    "bc_traffic": ("torcs_bc", "traffic", BC),
    "bc_mixed": ("torcs_bc", "mixed", BC),
    "infogail_pass": ("infogail", "pass", SMALL_NETS + LOOP + DEMO_Q),
    # Turn with the 19 track range finders in the auxiliary vector: the corner ahead, whose direction
    # decides which lane is the inside one, lies within about 2 pixel rows of the horizon of the 56x100
    # camera (docs/training.md). Range finders and the first-frame BC emphasis of TURN together: code ->
    # behaviour 1.00 on 3 of 3 seeds; either alone: 0.75 (range finders, an earlier build), 0.50
    # (first frames: infogail_turn_camera, the camera and InfoGAIL's auxiliary inputs only).
    "infogail_turn": ("infogail", "turn", TURN + (
        f"--policy.state_sensors=[{','.join(f'track_{i}' for i in range(19))}]",)),
    "infogail_turn_camera": ("infogail", "turn", TURN),
    "gail_traffic": ("gail", "traffic", TRAFFIC),
    "infogail_traffic": ("infogail", "traffic", TRAFFIC),
    # 4 codes for the 4 sub-tasks (pass left / right, inside / outside lane), a code per frame found by
    # segmental k-means of the demonstrations (2 runs each: segments.py), Q anchored on them. The VAE
    # pre-training (Directed-InfoGAIL's, --loop.bc.codes=vae) collapsed to one code for every frame
    # (sub-task accuracy 0.353, the one-code floor).
    "causal_infogail_mixed": ("causal_infogail", "mixed", SMALL_NETS + LOOP + DEMO_Q + (
        "--env.max_frames=140", "--policy.latent_dim=4")),
    "ddpg_traffic": ("ddpg", "traffic", ("--env.max_frames=500", "--ddpg.steps=200000")),
    "ddpg_pass": ("ddpg", "pass", ("--ddpg.steps=200000", "--ddpg.log_every=2000")),
}  # fmt: skip
TARGETS = {
    "infogail_pass": {"code_behaviour_accuracy": 0.95, "posterior_accuracy_expert_pairs": 0.90},
    "infogail_turn": {"code_behaviour_accuracy": 0.95, "posterior_accuracy_expert_pairs": 0.90},
    "causal_infogail_mixed": {"subtask_accuracy_per_frame": 0.90},
}
PAPER = {"infogail_pass": {"posterior_accuracy_expert_pairs": 0.819, "supervised_cnn": 0.908},
         "traffic_distance": {"bc": 701.83, "gail": 914.45, "infogail": 1226.68, "human": 1203.51}}  # fmt: skip


# One torch thread per process: with two, OpenMP's spinning threads made a BC step 20x slower (1.2
# against 26 steps/s) as soon as any other process ran on the 2 cores; runs also go two at a time.
THREADS = {"OMP_NUM_THREADS": "1"}


def _console(script: str, *args: str, log: Path) -> None:
    with log.open("a") as out:
        subprocess.run([str(BIN / script), *map(str, args)], stdout=out, stderr=subprocess.STDOUT, check=True, cwd=ROOT,
                       env=os.environ | THREADS)  # fmt: skip


def demo_fingerprint() -> str:
    """A digest of the code and tracks that decide what the experts record (DEMO_SOURCES)."""
    digest = hashlib.sha256()
    for source in DEMO_SOURCES:
        path = ROOT / source
        for file in sorted(path.rglob("*")) if path.is_dir() else [path]:
            if file.suffix in (".py", ".xml") and "__pycache__" not in file.parts:
                digest.update(file.relative_to(ROOT).as_posix().encode() + b"\0" + file.read_bytes())
    return digest.hexdigest()[:16]


def demonstrations(family: str) -> list[Path]:
    """DEMO_EPISODES expert trajectories per setting, recorded once (training seeds from 0) and again
    when the code that records them changed (demo_fingerprint, kept beside each dataset)."""
    roots, fingerprint = [], demo_fingerprint()
    for task in DEMOS[family]:
        root = WORK / "datasets" / task
        episodes = DEMO_EPISODES.get(family, DEFAULT_DEMO_EPISODES)
        info, recorded_with = root / "meta" / "info.json", root.parent / f"{task}.fingerprint"
        if (
            not info.exists()
            or json.loads(info.read_text())["total_episodes"] != episodes
            or not recorded_with.exists()
            or recorded_with.read_text() != fingerprint
        ):
            shutil.rmtree(root, ignore_errors=True)
            root.parent.mkdir(parents=True, exist_ok=True)
            _console("torcs-record", "--task", task, "--episodes", str(episodes),
                     "--image-size", f"{IMAGE[0]}x{IMAGE[1]}",
                     "--root", root, "--repo-id", f"local/bench_{task}", log=WORK / "record.log")  # fmt: skip
            recorded_with.write_text(fingerprint)
        roots.append(root)
    return roots


def train(name: str, seed: int, out: Path) -> float:
    """Train run `name` with training seed `seed` into `out`; returns the wall-clock minutes."""
    policy_type, family, extra = RUNS[name]
    roots = demonstrations(family)
    out.parent.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    if policy_type == "torcs_bc":
        (root,) = roots  # lerobot-train reads one dataset (merge several with lerobot-edit-dataset)
        _console("lerobot-train", "--policy.type=torcs_bc", "--policy.device=cpu", "--policy.push_to_hub=false",
                 f"--dataset.repo_id=local/bench_{root.name}", f"--dataset.root={root}",
                 "--dataset.video_backend=torchcodec",
                 *extra, "--batch_size=64", "--env_eval_freq=0", "--save_freq=100000", "--num_workers=2",
                 f"--seed={seed}", f"--output_dir={out}", log=out.with_suffix(".log"))  # fmt: skip
        return (time.monotonic() - start) / 60
    _console("torcs-train", f"--policy.type={policy_type}", "--policy.device=cpu", "--policy.push_to_hub=false",
             f"--dataset.root={','.join(map(str, roots))}", f"--env.task={family}",
             f"--env.image_size=[{IMAGE[0]},{IMAGE[1]}]",
             *extra, f"--seed={seed}", f"--time_limit_min={MINUTES.get(name, TIME_LIMIT_MIN)}", "--save_freq=5",
             f"--output_dir={out}",
             log=out.with_suffix(".log"))  # fmt: skip
    return (time.monotonic() - start) / 60


def evaluate(name: str, out: Path, minutes: float | None) -> dict:
    """torcs-eval of the run's last checkpoint; the numbers kept in learning.json."""
    _, family, _ = RUNS[name]
    frames = {"traffic": 500, "mixed": 140}.get(family, 60)
    eval_dir = out.parent / f"{out.name}_eval"
    _console("torcs-eval", f"--policy.path={out / 'checkpoints/last/pretrained_model'}", f"--task={family}",
             "--episodes=100", "--expert_episodes=20", f"--max_frames={frames}", f"--output_dir={eval_dir}",
             log=out.with_suffix(".eval.log"))  # fmt: skip
    report = json.loads((eval_dir / "eval.json").read_text())
    metrics = out / "metrics.jsonl"  # torcs-train's (lerobot-train writes none)
    rows = [json.loads(line) for line in metrics.read_text().splitlines() if line.strip()] if metrics.exists() else []
    last = rows[-1] if rows else {}
    plots = RESULTS / "learning" / out.name
    plots.mkdir(parents=True, exist_ok=True)
    for png in eval_dir.glob("*.png"):
        shutil.copy(png, plots / png.name)
    keep = (
        "code_behaviour_accuracy",
        "posterior_accuracy_expert_pairs",
        "subtask_accuracy_per_frame",
        "subtask_accuracy_one_code",
    )
    return {
        "training_minutes": minutes, "iterations": last.get("iteration"),
        "episodes_trained": last.get("episodes"), "last_training_row": last,
        "eval_seeds": report["seeds"], "overall": {k: v for k, v in report["overall"].items() if "histogram" not in k},
        "per_code": {c: {k: v for k, v in s.items() if "histogram" not in k and "bin_edges" not in k}
                     for c, s in report["per_code"].items()},
        **{k: report[k] for k in keep if k in report},
    }  # fmt: skip


def _verdicts(name: str, results: dict) -> dict:
    """Each target of the run: the spread over seeds and whether every seed reached it."""
    out = {}
    for key, target in TARGETS.get(name, {}).items():
        values = [r[key] for r in results.values() if key in r]
        if values:
            out[key] = {"target": target, "per_seed": values, "min": min(values), "max": max(values),
                        "met": all(v >= target for v in values)}  # fmt: skip
    return out


def _record(name: str, seed: str, result: dict | None = None) -> dict:
    """Merge one run's result into results/learning.json under a file lock and return every run:
    runs of the suite may go in parallel processes (two at a time on 2 cores), each keeping its
    results as they land."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    with (RESULTS / ".learning.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        path = RESULTS / "learning.json"
        document = json.loads(path.read_text()) if path.exists() else {}
        runs = document.setdefault("runs", {})
        if result is not None:
            run = runs.setdefault(name, {"seeds": {}})
            run.update({"type": RUNS[name][0], "task": RUNS[name][1], "args": list(RUNS[name][2])})
            run["seeds"][seed] = result
            run["targets"] = _verdicts(name, run["seeds"])
            path.write_text(json.dumps(document, indent=2, default=float))
        return runs


def run() -> dict:
    wanted = os.environ.get("LEARNING_RUNS", "infogail_pass:1,infogail_pass:2,infogail_pass:3")
    eval_only = os.environ.get("LEARNING_EVAL_ONLY") == "1"
    for item in wanted.split(","):
        name, seed = item.split(":")
        out = WORK / f"{name}_s{seed}"
        minutes = _record(name, seed).get(name, {}).get("seeds", {}).get(seed, {}).get("training_minutes")
        if not eval_only:
            shutil.rmtree(out, ignore_errors=True)
            minutes = train(name, int(seed), out)
        _record(name, seed, evaluate(name, out, minutes))  # keep each result as it lands
    return {"runs": _record("", ""), "paper": PAPER, "image_size": list(IMAGE), "time_limit_min": TIME_LIMIT_MIN,
            "minutes_per_run": MINUTES, "measured": "torcs-train (embedded backend, CPU), then torcs-eval on "
            "EVAL_SEEDS from 10000, 100 episodes per code"}  # fmt: skip
