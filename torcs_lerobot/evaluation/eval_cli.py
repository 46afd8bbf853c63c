"""`torcs-eval`: drive a checkpoint on the held-out EVAL_SEEDS for each latent code and report.

    torcs-eval --policy.path=OUT/checkpoints/last/pretrained_model --task=pass --episodes=100 --output_dir=EVAL

Success comes first: the judge's verdict on the whole manoeuvre (a pass is done once the ego is ahead
of the slower car and back on its line), then the distance as a fraction of the scripted experts' on
the same seeds, and the collision and off-track rates, per code; then which behaviour each code
showed and the posterior's accuracy on expert pairs. Writes EVAL/eval.json (every measure, per code
and overall), rollout videos per code, a top-down plot of one seed's rollouts per code beside the
experts', and the training curves when the checkpoint's run folder holds metrics.jsonl; prints a table.
`--backend=torcs` (and `--camera=torcs`, TORCS's own pixels) judges the policy on stock TORCS.
"""

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from lerobot.configs import parser
from tqdm import tqdm

from torcs_lerobot.cluster.runtime import check_ray_installed
from torcs_lerobot.commands import run_command
from torcs_lerobot.envs.backends import BACKENDS
from torcs_lerobot.envs.torcs_env import CAMERAS
from torcs_lerobot.evaluation.plots import plot_code_trajectories, plot_training_curves
from torcs_lerobot.evaluation.policy_eval import (
    codes_to_drive,
    drive_policy,
    expert_results,
    make_eval_env,
    posterior_accuracies,
    summarise,
    trained_task,
)
from torcs_lerobot.evaluation.ray_episodes import drive_on_ray
from torcs_lerobot.render import write_mp4
from torcs_lerobot.tasks import EVAL_SEEDS, check_task, family_of, family_tasks, shows_behaviour, task_spec
from torcs_lerobot.tracks import load_track
from torcs_lerobot.training.assignment import best_assignment_accuracy
from torcs_lerobot.training.factory import Batcher, load_policy

LATENT_FAMILIES = ("pass", "turn", "mixed")  # the families whose experts' frames carry latent labels


@dataclass
class PolicyRef:
    path: str = ""  # a pretrained_model folder (torcs-train or lerobot-train checkpoint)
    device: str = "cpu"


@dataclass
class TorcsEvalConfig:
    policy: PolicyRef = field(default_factory=PolicyRef)
    task: str = "pass"
    episodes: int = 100  # per code, on EVAL_SEEDS from first_seed on
    first_seed: int = EVAL_SEEDS.start
    max_frames: int = 60
    fps: int = 10
    backend: str = "embedded"  # embedded, scr (an SCR server) or torcs (stock TORCS through our robot)
    camera: str = "ours"  # ours, or torcs: TORCS's own pixels (--backend=torcs only)
    expert_episodes: int = 20  # per side, expert pairs on evaluation seeds for the posterior's accuracy
    videos: int = 1  # rollout videos per code
    output_dir: str = "outputs/eval"
    vectorization: str = "local"  # local (this process), or ray: the episodes spread over Ray actors (docs/ray.md)
    ray_address: str | None = None  # HOST:PORT of a Ray cluster's head; None: a local Ray instance
    ray_workers: int = 2

    def validate(self) -> range:
        if self.vectorization not in ("local", "ray"):
            raise ValueError(f"--vectorization={self.vectorization}: choose local or ray")
        if self.vectorization == "ray":
            check_ray_installed("--vectorization")
            if self.ray_workers < 1:
                raise ValueError(f"--ray_workers={self.ray_workers}: give 1 or more")
        if not self.policy.path or not (Path(self.policy.path) / "config.json").exists():
            raise ValueError(f"--policy.path={self.policy.path!r} is not a saved policy folder (no config.json)")
        check_task(self.task)
        trained = trained_task(self.policy.path)
        if trained is not None and family_of(trained) != family_of(self.task):
            raise ValueError(
                f"--policy.path={self.policy.path} was trained on {family_of(trained)}, not {family_of(self.task)}: "
                f"pass --task={family_of(trained)}, or a checkpoint trained on {family_of(self.task)}"
            )
        if self.backend not in BACKENDS:
            raise ValueError(f"--backend={self.backend}: choose one of {', '.join(BACKENDS)}")
        if self.camera not in CAMERAS or (self.camera == "torcs" and self.backend != "torcs"):
            raise ValueError(
                f"--camera={self.camera}: choose one of {', '.join(CAMERAS)} (torcs needs --backend=torcs)"
            )
        seeds = range(self.first_seed, self.first_seed + max(self.episodes, self.expert_episodes))
        if seeds.start < EVAL_SEEDS.start or seeds.stop > EVAL_SEEDS.stop:
            raise ValueError(f"seeds {seeds.start}..{seeds.stop - 1} leave EVAL_SEEDS {EVAL_SEEDS}: lower --episodes")
        return seeds


@parser.wrap()
def evaluate(cfg: TorcsEvalConfig) -> dict:
    seeds = cfg.validate()
    out = Path(cfg.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    policy, preprocessor, _ = load_policy(cfg.policy.path, cfg.policy.device)
    batch_of = Batcher(preprocessor, torch.device(cfg.policy.device))
    image = policy.config.input_features.get("observation.image")
    image_size = tuple(image.shape[1:]) if image is not None else (110, 200)
    k = getattr(policy.config, "latent_dim", 0)
    causal = policy.config.type == "causal_infogail"
    codes = codes_to_drive(policy.config)

    # 1. The policy on evaluation seeds, once per code.
    family = family_of(cfg.task)
    env_kwargs = dict(task=cfg.task, max_frames=cfg.max_frames, image_size=image_size, fps=cfg.fps,
                      observe_image=image is not None, backend=cfg.backend, camera=cfg.camera)  # fmt: skip
    jobs = [(seed, code, n < cfg.videos) for code in codes for n, seed in enumerate(seeds[: cfg.episodes])]
    if cfg.vectorization == "ray":
        outcomes = drive_on_ray(cfg.policy.path, env_kwargs, jobs, address=cfg.ray_address, workers=cfg.ray_workers)
    else:
        outcomes = drive_here(make_eval_env(**env_kwargs), policy, batch_of, jobs)
    episodes = {code: [] for code in codes}
    for (seed, code, _), (result, frames) in zip(jobs, outcomes):
        episodes[code].append(result)
        if frames:
            write_mp4(frames, out / f"video_code{code}_seed{seed}.mp4", cfg.fps)
    everything = [e for runs in episodes.values() for e in runs]
    report = {"policy": cfg.policy.path, "type": policy.config.type, "task": cfg.task, "backend": cfg.backend,
              "camera": cfg.camera, "seeds": [seeds.start, seeds.start + cfg.episodes - 1],
              "overall": summarise(everything),
              "per_code": {str(c): summarise(runs) for c, runs in episodes.items()}}  # fmt: skip

    # 2. The scripted experts on the same seeds: the distance a policy is measured against.
    reference = {task: expert_results(task, seeds[: cfg.episodes], cfg.max_frames, cfg.fps, cfg.backend)
                 for task in tqdm(family_tasks(family), desc="experts", unit="task")}  # fmt: skip
    experts_all = summarise([e for runs in reference.values() for e in runs])
    report["experts"] = {"overall": experts_all, "per_task": {t: summarise(runs) for t, runs in reference.items()}}
    for summary in (report["overall"], *report["per_code"].values()):
        summary["dist_vs_experts"] = summary["dist_mean"] / experts_all["dist_mean"]

    # 3. Which behaviour each code produced (the judge), and code -> behaviour under the best assignment.
    if shows_behaviour(family):
        for code, runs in episodes.items():
            shown = np.array([e.behaviour for e in runs])
            report["per_code"][str(code)]["behaviour_counts"] = {str(b): int((shown == b).sum()) for b in (-1, 0, 1)}
        if k and not causal:
            report["code_behaviour_accuracy"] = best_assignment_accuracy(
                [e.code for e in everything], [e.behaviour for e in everything], k
            )

    # 4. The posterior on labelled expert pairs recorded on evaluation seeds (InfoGAIL's Table 1).
    experts = {}
    if k and family in LATENT_FAMILIES:
        accuracies, experts = posterior_accuracies(
            policy, batch_of, family, seeds[: cfg.expert_episodes], cfg.max_frames, image_size, cfg.fps
        )
        report |= accuracies

    # 5. Plots: one seed's rollouts per code beside the experts', and the training curves.
    track = load_track(task_spec(cfg.task).track)
    trajectories = {f"code {c}" if c >= 0 else "policy": np.array(runs[0].trajectory) for c, runs in episodes.items()}
    for task_name, pairs in experts.items():
        trajectories[f"expert {task_name}"] = pairs["xy"][pairs["episodes"] == 0]
    plot_code_trajectories(track, trajectories, out / "trajectories.png", f"{policy.config.type} on seed {seeds.start}")
    metrics = Path(cfg.policy.path).parents[2] / "metrics.jsonl"
    if metrics.exists():
        rows = [json.loads(line) for line in metrics.read_text().splitlines() if line.strip()]
        plot_training_curves(rows, out, policy.config.type)

    report["episodes"] = {str(c): [asdict(e) | {"trajectory": None} for e in runs] for c, runs in episodes.items()}
    (out / "eval.json").write_text(json.dumps(report, indent=2))
    print(format_table(report))
    return report


def drive_here(env, policy, batch_of, jobs: list) -> list:
    """The episodes `jobs` (seed, code, keep video) in this process: (result, frames or None) per job."""
    outcomes = []
    for seed, code, video in tqdm(jobs, desc="episodes", unit="episode"):
        frames = [] if video else None
        outcomes.append((drive_policy(env, policy, batch_of, seed, code, frames), frames))
    env.close()
    return outcomes


def format_table(report: dict) -> str:
    """The readable summary: success first, one line per code, the experts' line, then the accuracies."""
    lines = [f"{report['type']} on {report['task']} ({report.get('backend', 'embedded')}), "
             f"seeds {report['seeds'][0]}..{report['seeds'][1]}",
             f"{'code':>7} {'episodes':>8} {'success':>7} {'dist m':>7} {'vs experts':>10} {'collision':>9} "
             f"{'off track':>9} {'stalled':>7} {'behaviour 0/1/-1':>17}"]  # fmt: skip
    experts = report.get("experts", {}).get("overall")
    rows = {**report["per_code"], "all": report["overall"], **({"experts": experts} if experts else {})}
    for code, s in rows.items():
        counts = s.get("behaviour_counts", {})
        shown = "/".join(str(counts.get(b, "-")) for b in ("0", "1", "-1")) if counts else "-"
        versus = f"{s['dist_vs_experts']:.2f}x" if "dist_vs_experts" in s else "1.00x" if code == "experts" else "-"
        lines.append(f"{code:>7} {s['episodes']:>8} {s['success_rate']:>7.2f} {s['dist_mean']:>7.1f} {versus:>10} "
                     f"{s['collision_rate']:>9.2f} {s['off_track_rate']:>9.2f} {s['stalled_rate']:>7.2f} "
                     f"{shown:>17}")  # fmt: skip
    if report["task"] == "mixed":  # its scenarios state sides that no policy input shows
        own = ", ".join(f"{code} {s.get('success_own_sides_rate', float('nan')):.2f}" for code, s in rows.items())
        lines.append(f"success with the sides the driver chose (both sub-tasks done): {own}")
    for key in ("code_behaviour_accuracy", "posterior_accuracy_expert_pairs", "subtask_accuracy_per_frame"):
        if key in report:
            lines.append(f"{key.replace('_', ' ')}: {report[key]:.3f}")
    return "\n".join(lines)


def main() -> None:
    run_command(evaluate)


if __name__ == "__main__":
    main()
