"""Does the adversarial critic score the video codec instead of the driving?

    python -m benchmarks.critic_codec [--runs RUN_DIR,...] [--steps 1000] [--output FILE]

The loop's critic compares the dataset's expert frames, decoded from video, with the env's rollout
frames, rendered raw. Two measurements:

- **Separation.** The critic's network (`CriticTrunk`, the presets' sizes), trained with a logistic
  loss to tell raw renders of scripted traffic drives (training seeds from 9100) from the same frames
  after each of torcs-record's `--video` encodings (and after 8-bit 4:4:4 at crf 0), on drives it did
  not train on.
- **Trained critics.** For each finished run (default: the learning bench's `infogail_turn` seeds), its
  critic at several checkpoints on the very same expert frames decoded from the run's demonstrations
  and from `--video exact` recordings of them (recorded here: same task, seeds, noise, states and
  actions), beside the loop's own Wasserstein estimate at that iteration.

Writes benchmarks/results/experiments/critic_sees_the_codec.json unless told otherwise.
"""

from __future__ import annotations

import argparse
import io
import json
import subprocess
import sys
from pathlib import Path

import av
import numpy as np
import torch
from gymnasium.wrappers import RenderCollection

from torcs_lerobot.experts import drive_episode, frame_env, make_expert
from torcs_lerobot.tasks import make_scenario

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "outputs" / "critic_codec"
BENCH = ROOT / "outputs" / "bench_learning"
OUTPUT = Path(__file__).parent / "results" / "experiments" / "critic_sees_the_codec.json"
SIZE = (56, 100)  # the presets' camera
EIGHT_BIT_444 = {"pix_fmt": "yuv444p", "crf": "0", "preset": "ultrafast", "g": "2"}  # 1 level off: learnt too


def encodings() -> dict[str, dict[str, str]]:
    """PyAV stream options per encoding: torcs-record's `--video` modes as LeRobot configures them."""
    from torcs_recording.schema import video_encoder

    modes = {}
    for mode in ("compact", "exact"):
        config = video_encoder(mode)
        modes[mode] = {"pix_fmt": config.pix_fmt, **config.get_codec_options(as_strings=True)}
    return modes | {"8bit_yuv444p_crf0": EIGHT_BIT_444}


def round_trip(frames: np.ndarray, options: dict[str, str]) -> np.ndarray:
    """`frames` (T, H, W, 3) uint8 through an h264 encode and decode."""
    options = dict(options)
    buffer = io.BytesIO()
    with av.open(buffer, "w", format="mp4") as container:
        stream = container.add_stream("libx264", rate=10)
        stream.width, stream.height, stream.pix_fmt = frames.shape[2], frames.shape[1], options.pop("pix_fmt")
        stream.options = options
        for frame in frames:
            container.mux(stream.encode(av.VideoFrame.from_ndarray(frame, format="rgb24")))
        container.mux(stream.encode())
    buffer.seek(0)
    with av.open(buffer) as container:
        return np.stack([frame.to_ndarray(format="rgb24") for frame in container.decode(video=0)])


def expert_renders(seeds: range, frames: int = 200) -> list[np.ndarray]:
    """The camera of the scripted traffic expert's drive on each seed (gymnasium's RenderCollection keeps
    each frame the env renders: drive_episode reads only info["state"])."""
    env = RenderCollection(frame_env("traffic", render_mode="rgb_array", image_size=SIZE, episode_steps=frames))
    drives = []
    for seed in seeds:
        drive_episode(make_expert("scripted", "traffic"), env, make_scenario("traffic", seed), frames, seed)
        drives.append(np.stack(env.render()))
    env.close()
    return drives


def labelled(raw_drives: list[np.ndarray], options: dict[str, str]) -> tuple[torch.Tensor, torch.Tensor]:
    """The drives' raw frames (label 0) and the same frames decoded (label 1), roughly standardised."""
    raw = np.concatenate(raw_drives)
    coded = np.concatenate([round_trip(drive, options) for drive in raw_drives])
    x = torch.as_tensor(np.concatenate([raw, coded])).permute(0, 3, 1, 2).float() / 255.0
    return (x - 0.5) / 0.25, torch.cat([torch.zeros(len(raw)), torch.ones(len(coded))])


def separation(steps: int, drives: list[np.ndarray]) -> dict:
    """Held-out accuracy of a critic-shaped classifier, raw vs decoded, per encoding, by training step."""
    from lerobot_policy_torcs.common.networks import CriticTrunk

    train, held_out = drives[: len(drives) * 2 // 3], drives[len(drives) * 2 // 3 :]
    result = {}
    for name, options in encodings().items():
        (x, y), (x_test, y_test) = labelled(train, options), labelled(held_out, options)
        torch.manual_seed(0)
        net = CriticTrunk((50, 50), (16, 32, 32), 1, 1, 0, (256, 128), 1)
        optimizer = torch.optim.Adam(net.parameters(), lr=5e-5)
        curve = {}
        for step in range(1, steps + 1):
            batch = torch.randint(len(x), (64,))
            logits = net(x[batch], torch.zeros(64, 1), torch.zeros(64, 1)).squeeze(1)
            loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, y[batch])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            if step in (50, 100, 200, 500, 1000, steps):
                with torch.no_grad():
                    logits = net(x_test, torch.zeros(len(x_test), 1), torch.zeros(len(x_test), 1)).squeeze(1)
                curve[step] = round(float(((logits > 0).float() == y_test).float().mean()), 3)
        result[name] = curve
        print(f"separation {name}: {curve}", flush=True)
    return result


def exact_copy(dataset: Path) -> Path:
    """A `--video exact` recording of `dataset` (same task, seeds, size, noise), made once."""
    recording = json.loads((dataset / "meta" / "torcs_recording.json").read_text())
    root = WORK / "datasets" / f"{dataset.name}_exact"
    if not (root / "meta" / "info.json").exists():
        episodes = json.loads((dataset / "meta" / "info.json").read_text())["total_episodes"]
        height, width = recording["image_size"]
        subprocess.run([str(Path(sys.executable).parent / "torcs-record"), "--task", recording["task"],
                        "--episodes", str(episodes), "--image-size", f"{height}x{width}",
                        "--perturb-steer", str(recording.get("perturb_steer", 0.0)), "--video", "exact",
                        "--root", str(root), "--repo-id", f"local/{root.name}"], check=True)  # fmt: skip
    return root


def expert_frames(root: Path) -> dict[str, torch.Tensor]:
    """One frame in 3 of the dataset at `root`, as the loader gives them (before any preprocessor)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset(f"local/{root.name}", root=root, video_backend="pyav")
    items = [dataset[i] for i in range(0, len(dataset), 3)]
    keys = ("observation.image", "observation.state", "observation.sensors", "action")
    return {key: torch.stack([item[key] for item in items]) for key in keys}


def trained_critics(runs: list[Path]) -> dict:
    """Each run's critic on the same expert frames decoded compact and exact, at checkpoints 1, 10, last."""
    from lerobot.policies.factory import get_policy_class
    from lerobot.processor import PolicyProcessorPipeline
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()  # the torcs policy types, for get_policy_class
    result, decoded = {}, {}  # decoded: root -> its frames, shared by every checkpoint and run that reads it
    for run in runs:
        rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
        config = json.loads((run / "checkpoints" / "last" / "pretrained_model" / "train_config.json").read_text())
        datasets = [Path(root) for root in config["dataset"]["root"].split(",")]
        roots = {"compact": datasets, "exact": [exact_copy(root) for root in datasets]}
        for root in datasets + roots["exact"]:
            if root not in decoded:
                decoded[root] = expert_frames(root)
        for checkpoint in ("000001", "000010", "last"):
            path = run / "checkpoints" / checkpoint / "pretrained_model"
            policy_type = json.loads((path / "config.json").read_text())["type"]
            policy = get_policy_class(policy_type).from_pretrained(path).eval()
            preprocessor = PolicyProcessorPipeline.from_pretrained(path, config_filename="policy_preprocessor.json")
            scores = {}
            for name, video_roots in roots.items():
                values = []
                for root in video_roots:
                    batch = preprocessor(dict(decoded[root]))
                    with torch.no_grad():
                        values.append(policy.critic_score(batch, batch["action"]).numpy())
                scores[name] = np.concatenate(values)
            iteration = rows[-1]["iteration"] if checkpoint == "last" else int(checkpoint)
            wasserstein = next(row["wasserstein"] for row in rows if row["iteration"] == iteration)
            entry = {
                "iteration": iteration,
                "loop_wasserstein": round(wasserstein, 5),
                "D_compact_minus_D_exact": round(float(scores["compact"].mean() - scores["exact"].mean()), 5),
                "share_of_frames_scored_higher_compact": round(float((scores["compact"] > scores["exact"]).mean()), 3),
            }
            result[f"{run.name}_{checkpoint}"] = entry
            print(f"{run.name} {checkpoint}: {entry}", flush=True)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--runs", help="finished torcs-train runs, comma-separated (default: the bench's infogail_turn)"
    )
    parser.add_argument("--steps", type=int, default=1000, help="training steps of the separation classifier")
    parser.add_argument("--drives", type=int, default=12, help="expert drives for the separation (2/3 to train)")
    parser.add_argument("--output", type=Path, default=OUTPUT)
    args = parser.parse_args()
    torch.set_num_threads(1)
    runs = [Path(r) for r in args.runs.split(",")] if args.runs else sorted(BENCH.glob("infogail_turn_s[0-9]"))
    report = {
        "what": " ".join(" ".join(__doc__.split("\n\n")[2:4]).split()),  # the two measurements, one line
        "separation_held_out_accuracy_by_step": separation(args.steps, expert_renders(range(9100, 9100 + args.drives))),
        "trained_critics": trained_critics(runs),
    }
    args.output.write_text(json.dumps(report, indent=1) + "\n")
    print(f"written to {args.output}")


if __name__ == "__main__":
    main()
