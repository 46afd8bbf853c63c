"""Learning targets (InfoGAIL, Li, Song, Ermon 2017; Directed-InfoGAIL, Sharma et al. 2019): train on
the embedded backend with torcs-train, evaluate with torcs-eval on EVAL_SEEDS, compare with the targets.

Each run is one torcs-train process within its preset's wall budget (15-25 minutes) on this 2-core machine, then
torcs-eval (100 held-out episodes per code, posterior accuracy on expert pairs recorded on evaluation
seeds). The suite runs piecewise: `LEARNING_RUNS=infogail_pass:1,infogail_pass:2 python -m
benchmarks.run learning` runs those (run:training seed) and merges them into results/learning.json,
so each result is kept as it lands; `LEARNING_EVAL_ONLY=1` only evaluates runs already trained;
`LEARNING_TORCS_EVAL=1` also evaluates them on stock TORCS (`torcs-eval --backend=torcs`), kept under
"torcs" beside the embedded result.

Every torcs-train run is the preset of the same name (torcs_lerobot/training/presets/<name>.json), run
as a user runs it: `torcs-train --preset=<name> --dataset.root=... --seed=... --output_dir=...`. CPU
sizing (every run alike, nothing tuned on evaluation seeds): a 56x100 camera instead of the 110x200 of
the recordings' default, and small networks (CNN 16/32/32/32, trunk convs 32 instead of 256, MLP
128-64). Demonstrations: torcs-record's default of 10 per setting (20 in traffic, InfoGAIL's Table 2
count); `LEARNING_DEMOS=40` records and trains on 40 instead (reported beside, never in place of, 10).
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

from torcs_lerobot.training.checkpoint import chosen_checkpoint
from torcs_lerobot.training.expert import PERTURBATIONS, record_option
from torcs_lerobot.training.presets import available_presets, preset_path

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "outputs" / "bench_learning"
RESULTS = Path(__file__).parent / "results"
BIN = Path(sys.executable).parent
IMAGE = (56, 100)  # the camera of the lerobot-train runs and of most presets: demonstrations are recorded at
# each run's own (a preset's env.image_size), into datasets named for it where it is not IMAGE
DEMOS = {"pass": ("pass_left", "pass_right"), "turn": ("turn_inside", "turn_outside"), "mixed": ("mixed",),
         "traffic": ("traffic",)}  # fmt: skip
# Demonstrations per setting: the mission's 10 (torcs-record's default), 20 in traffic (InfoGAIL's Table 2).
DEFAULT_DEMO_EPISODES = int(os.environ.get("LEARNING_DEMOS", 10))
DEMO_EPISODES = {"traffic": max(20, DEFAULT_DEMO_EPISODES)}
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
TORCS_EPISODES = int(os.environ.get("LEARNING_TORCS_EPISODES", 50))  # per code on stock TORCS (about 2 s each)
BC_STEPS, BC_LR = 2000, 1e-3  # as the adversarial presets' BC initialisation
# BC: torcs_bc through stock lerobot-train, the same network and steps as the presets' BC initialisation
BC = (*POLICY_NETS, f"--steps={BC_STEPS}", f"--policy.optimizer_lr={BC_LR}")
# Traffic's SCR inputs (the pass preset's trackPos, angle and 36 opponent sectors, and the 19 range finders)
TRAFFIC_SENSORS = ("trackPos", "angle", *(f"track_{i}" for i in range(19)), *(f"opponents_{i}" for i in range(36)))
# BC traffic as chosen on training seeds 9000-9009 (docs/training.md, "BC in traffic"): DART-style
# demonstrations (steering noise of std 0.1 while recording, the intended action stored), the SCR inputs
# and 6,000 steps.
BC_TRAFFIC = (*POLICY_NETS, "--steps=6000", f"--policy.optimizer_lr={BC_LR}",
              f"--policy.state_sensors=[{','.join(TRAFFIC_SENSORS)}]")  # fmt: skip
# lerobot-train runs whose demonstrations are recorded with `torcs-record --perturb-steer` (a dataset
# of their own); a preset names its own (`dataset.perturb_steer`, `dataset.perturb_lane`).
PERTURB_STEER = {"bc_traffic": 0.1}
# how a perturbation shows in its datasets' folder names (traffic_20_perturb0.1_lane25)
PERTURBATION_NAMES = {"perturb_steer": "perturb", "perturb_lane": "lane", "perturb_headway": "headway",
                      "perturb_reaction": "reaction"}  # fmt: skip
# run name -> (policy type, task family, lerobot-train args); every other run is the torcs-train preset
# of its name (torcs_lerobot/training/presets/<name>.json, read when the run is asked for, so that a
# preset added while a bench process runs is found; docs/training.md, "Presets", says why each holds
# what it holds).
LEROBOT_TRAIN_RUNS = {
    "bc_traffic": ("torcs_bc", "traffic", BC_TRAFFIC),
    "bc_mixed": ("torcs_bc", "mixed", BC),
}
# The targets per run: measure -> (">=" or "<=", bound). Success first: the judge's verdict on the whole
# task, the lowest over the codes; distance against the scripted experts' on the same seeds.
PASS_TARGETS = {"success_min_over_codes": (">=", 0.90), "dist_vs_experts": (">=", 0.95),
                "collision_rate": ("<=", 0.05), "code_behaviour_accuracy": (">=", 0.95),
                "posterior_accuracy_expert_pairs": (">=", 0.90)}  # fmt: skip
TARGETS = {
    "infogail_pass": PASS_TARGETS,
    "infogail_pass_camera": PASS_TARGETS,  # the ablation: reported against the same bounds
    "infogail_turn": {"success_min_over_codes": (">=", 0.95), "dist_vs_experts": (">=", 0.90),
                      "collision_rate": ("<=", 0.05), "code_behaviour_accuracy": (">=", 0.95)},
    "infogail_traffic": {"dist_vs_experts": (">=", 0.95), "collision_rate": ("<=", 0.02)},
    "bc_traffic": {"dist_vs_experts": (">=", 0.58)},
    # mixed's scenarios state a side per sub-task that no policy input shows: the codes, chosen by the
    # posterior, pick them; success is both sub-tasks done on those sides (the stated ones: reported)
    "causal_infogail_mixed": {"success_own_sides_min_over_codes": (">=", 0.80), "collision_rate": ("<=", 0.05),
                              "subtask_accuracy_per_frame": (">=", 0.90)},
}  # fmt: skip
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


def run_spec(name: str) -> tuple[str, str, dict | tuple]:
    """(policy type, task family, what it runs: the preset's settings or lerobot-train's args)."""
    if name in LEROBOT_TRAIN_RUNS:
        return LEROBOT_TRAIN_RUNS[name]
    preset = json.loads(preset_path(name).read_text())
    return preset["policy"]["type"], preset["env"]["task"], preset


def perturbations_of(name: str) -> dict[str, float]:
    """torcs-record's perturbations (PERTURBATIONS' keys) for run `name`'s demonstrations: its preset's
    dataset.<key>, or for a lerobot-train run PERTURB_STEER's steering noise; 0 where none is asked."""
    _, _, spec = run_spec(name)
    given = spec.get("dataset", {}) if isinstance(spec, dict) else {"perturb_steer": PERTURB_STEER.get(name, 0.0)}
    return {key: given.get(key) or 0.0 for key in PERTURBATIONS}


def image_size_of(name: str) -> tuple[int, int]:
    """The camera run `name` trains on: its preset's env.image_size, else IMAGE."""
    _, _, spec = run_spec(name)
    return tuple(spec["env"].get("image_size", IMAGE)) if isinstance(spec, dict) else IMAGE


def demonstrations(
    family: str, perturbations: dict[str, float] | None = None, image_size: tuple[int, int] = IMAGE
) -> list[Path]:
    """DEMO_EPISODES expert trajectories per setting, recorded once (training seeds from 0) and again
    when the code that records them changed (demo_fingerprint, kept beside each dataset); with
    `perturbations` (torcs-record's --perturb-* options by PERTURBATIONS' key), recorded DART-style,
    and at an `image_size` other than IMAGE, into datasets of their own."""
    roots, fingerprint = [], demo_fingerprint()
    episodes = DEMO_EPISODES.get(family, DEFAULT_DEMO_EPISODES)
    height, width = image_size
    given = {key: value for key, value in (perturbations or {}).items() if value}
    options = [arg for key, value in given.items() for arg in (record_option(key), str(value))]
    for task in DEMOS[family]:
        name = f"{task}_{episodes}" + "".join(f"_{PERTURBATION_NAMES[key]}{value:g}" for key, value in given.items())
        root = WORK / "datasets" / (name + (f"_{height}x{width}" if tuple(image_size) != IMAGE else ""))
        info, recorded_with = root / "meta" / "info.json", root.parent / f"{root.name}.fingerprint"
        root.parent.mkdir(parents=True, exist_ok=True)
        # Runs started together (LEARNING_RUNS=run:1 and run:2 in two processes) share the datasets: one
        # records them while the others wait here.
        with (root.parent / f"{root.name}.lock").open("w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if (
                not info.exists()
                or json.loads(info.read_text())["total_episodes"] != episodes
                or not recorded_with.exists()
                or recorded_with.read_text() != fingerprint
            ):
                shutil.rmtree(root, ignore_errors=True)
                _console("torcs-record", "--task", task, "--episodes", str(episodes),
                         "--image-size", f"{height}x{width}", *options, "--root", root,
                         "--repo-id", f"local/bench_{task}", log=WORK / "record.log")  # fmt: skip
                recorded_with.write_text(fingerprint)
        roots.append(root)
    return roots


def train(name: str, seed: int, out: Path) -> float:
    """Train run `name` with training seed `seed` into `out`; returns the wall-clock minutes."""
    policy_type, family, spec = run_spec(name)
    roots = demonstrations(family, perturbations_of(name), image_size_of(name))
    out.parent.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    if policy_type == "torcs_bc":
        (root,) = roots  # lerobot-train reads one dataset (merge several with lerobot-edit-dataset)
        _console("lerobot-train", "--policy.type=torcs_bc", "--policy.device=cpu", "--policy.push_to_hub=false",
                 f"--dataset.repo_id=local/bench_{root.name}", f"--dataset.root={root}",
                 "--dataset.video_backend=torchcodec",
                 *spec, "--batch_size=64", "--env_eval_freq=0", "--save_freq=100000", "--num_workers=2",
                 f"--seed={seed}", f"--output_dir={out}", log=out.with_suffix(".log"))  # fmt: skip
        return (time.monotonic() - start) / 60
    _console("torcs-train", f"--preset={name}", f"--dataset.root={','.join(map(str, roots))}", f"--seed={seed}",
             f"--output_dir={out}", log=out.with_suffix(".log"))  # fmt: skip
    return (time.monotonic() - start) / 60


def evaluate_on_torcs(name: str, out: Path, camera: str = "ours") -> dict:
    """torcs-eval of the run's checkpoint (`best` where it selected one) on stock TORCS through our robot
    (`--backend=torcs`; `camera="ours"` renders our camera from TORCS's poses, "torcs" reads TORCS's own
    pixels): how what was learnt in the embedded simulator carries over."""
    _, family, _ = run_spec(name)
    suffix = "_eval_torcs" + ("_camera" if camera == "torcs" else "")
    eval_dir = out.parent / f"{out.name}{suffix}"
    _console("torcs-eval", f"--policy.path={chosen_checkpoint(out) / 'pretrained_model'}", f"--task={family}",
             f"--episodes={TORCS_EPISODES}", "--expert_episodes=20", "--videos=1", "--backend=torcs",
             f"--camera={camera}", f"--output_dir={eval_dir}", log=out.with_suffix(f".{suffix[1:]}.log"))  # fmt: skip
    report = json.loads((eval_dir / "eval.json").read_text())
    keep = ("code_behaviour_accuracy", "posterior_accuracy_expert_pairs")
    return {
        "backend": "torcs", "camera": camera, "eval_seeds": report["seeds"], "overall": _summary(report["overall"]),
        "per_code": {c: _summary(s) for c, s in report["per_code"].items()},
        "experts": _summary(report["experts"]["overall"]), **{k: report[k] for k in keep if k in report},
    }  # fmt: skip


def _summary(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if "histogram" not in k and "edges" not in k}


def evaluate(name: str, out: Path, minutes: float | None) -> dict:
    """torcs-eval of the run's checkpoint (`best` where the loop selected one on held-back training
    seeds, else the last); the numbers kept in learning.json."""
    _, family, _ = run_spec(name)
    frames = {"traffic": 500, "mixed": 140}.get(family, 60)
    eval_dir = out.parent / f"{out.name}_eval"
    checkpoint = chosen_checkpoint(out)
    _console("torcs-eval", f"--policy.path={checkpoint / 'pretrained_model'}", f"--task={family}",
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
        "demonstrations_per_setting": DEMO_EPISODES.get(family, DEFAULT_DEMO_EPISODES),
        **{f"demonstrations_{key}": value for key, value in perturbations_of(name).items()},
        "image_size": list(image_size_of(name)),
        "episodes_trained": last.get("episodes"), "last_training_row": last,
        "evaluated_checkpoint": checkpoint.name, "selection": selection_rows(rows),
        "eval_seeds": report["seeds"], "overall": {k: v for k, v in report["overall"].items() if "histogram" not in k},
        "per_code": {c: _summary(s) for c, s in report["per_code"].items()},
        "experts": _summary(report["experts"]["overall"]),
        **{k: report[k] for k in keep if k in report},
    }  # fmt: skip


def selection_rows(rows: list[dict]) -> list[dict]:
    """The training rows' checkpoint selection drives (training/selection.py): iteration and select_*."""
    return [
        {k: v for k, v in row.items() if k == "iteration" or k.startswith("select_")}
        for row in rows
        if "select_score" in row
    ]


def measures(result: dict) -> dict:
    """What the targets read from one seed's result: the accuracies as torcs-eval gave them, success
    (the lowest over the codes), the distance against the experts' and the collision rate overall."""
    out = {k: result[k] for k in ("code_behaviour_accuracy", "posterior_accuracy_expert_pairs",
                                  "subtask_accuracy_per_frame") if k in result}  # fmt: skip
    codes = result.get("per_code", {}).values()
    if codes and all("success_rate" in c for c in codes):
        out["success_min_over_codes"] = min(c["success_rate"] for c in codes)
    if codes and all("success_own_sides_rate" in c for c in codes):
        out["success_own_sides_min_over_codes"] = min(c["success_own_sides_rate"] for c in codes)
    overall = result.get("overall", {})
    if "dist_vs_experts" in overall:
        out["dist_vs_experts"] = overall["dist_vs_experts"]
    if "collision_rate" in overall:
        out["collision_rate"] = overall["collision_rate"]
    return out


def _verdicts(name: str, results: dict) -> dict:
    """Each target of the run: the spread over seeds and whether every seed reached it."""
    out = {}
    for key, (direction, bound) in TARGETS.get(name, {}).items():
        values = {seed: measures(r)[key] for seed, r in results.items() if key in measures(r)}
        if values:
            met = [v >= bound if direction == ">=" else v <= bound for v in values.values()]
            out[key] = {"target": f"{direction} {bound}", "per_seed": values, "min": min(values.values()),
                        "max": max(values.values()), "met_on": f"{sum(met)} of {len(met)} seeds",
                        "met": all(met)}  # fmt: skip
    return out


def settings_id(name: str) -> str:
    """A short hash of what run `name` trains with (its preset or arguments and its demonstrations):
    a row holds only the seeds of its current settings."""
    _, family, spec = run_spec(name)
    settings = {"spec": spec, "perturb_steer": perturbations_of(name)["perturb_steer"],
                "demonstrations": DEMO_EPISODES.get(family, DEFAULT_DEMO_EPISODES)}  # fmt: skip
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:12]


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
            policy_type, family, spec = run_spec(name)
            kind, other = ("preset", "args") if isinstance(spec, dict) else ("args", "preset")
            run.pop(other, None)  # a run that became a preset (or left one) keeps no stale settings
            run.update({"type": policy_type, "task": family, kind: spec})
            current = settings_id(name)
            stale = [s for s, r in run["seeds"].items() if r.get("settings_id", current) != current and s != seed]
            for old in stale:  # trained with other settings (git history keeps them)
                del run["seeds"][old]
            run["seeds"][seed] = result | {"settings_id": current}
            run["targets"] = _verdicts(name, run["seeds"])
            path.write_text(json.dumps(document, indent=2, default=float))
        return runs


def parse_runs(wanted: str) -> list[tuple[str, str]]:
    """LEARNING_RUNS ("name:seed,name:seed") as (name, seed) pairs, every one checked before any work."""
    runs, known = [], sorted({*available_presets(), *LEROBOT_TRAIN_RUNS})
    for item in wanted.split(","):
        name, _, seed = item.strip().partition(":")
        if name not in known or not seed.isdigit():
            raise ValueError(f"LEARNING_RUNS={wanted}: bad item {item!r}; give NAME:SEED items (seed a whole number), "
                             f"NAME one of {', '.join(known)}")  # fmt: skip
        runs.append((name, seed))
    return runs


def run() -> dict:
    wanted = os.environ.get("LEARNING_RUNS", "infogail_pass:1,infogail_pass:2,infogail_pass:3")
    eval_only = os.environ.get("LEARNING_EVAL_ONLY") == "1"
    on_torcs = os.environ.get("LEARNING_TORCS_EVAL") == "1"  # also (or, with EVAL_ONLY, only) on stock TORCS
    torcs_camera = os.environ.get("LEARNING_TORCS_CAMERA_EVAL") == "1"  # the same with TORCS's own pixels
    for name, seed in parse_runs(wanted):
        out = WORK / f"{name}_s{seed}"
        recorded = _record(name, seed).get(name, {}).get("seeds", {}).get(seed, {})
        minutes = recorded.get("training_minutes")
        if not eval_only:
            shutil.rmtree(out, ignore_errors=True)
            minutes = train(name, int(seed), out)
        on_torcs_only = eval_only and (on_torcs or torcs_camera) and recorded
        result = recorded if on_torcs_only else evaluate(name, out, minutes)
        if on_torcs:
            result = result | {"torcs": evaluate_on_torcs(name, out)}
        if torcs_camera:
            result = result | {"torcs_camera": evaluate_on_torcs(name, out, camera="torcs")}
        _record(name, seed, result)  # keep each result as it lands
    minutes = {name: run_spec(name)[2]["time_limit_min"] for name in available_presets()}
    return {"runs": _record("", ""), "paper": PAPER, "image_size": list(IMAGE), "minutes_per_run": minutes,
            "measured": "torcs-train (embedded backend, CPU), then torcs-eval on "
            "EVAL_SEEDS from 10000, 100 episodes per code"}  # fmt: skip
