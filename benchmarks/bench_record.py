"""Recording and training-read throughput of torcs-lerobot datasets.

- end_to_end: `torcs-record --task pass_left --episodes 10` as a user runs it, process start to exit
  (imports, simulator, 600 frames at 110x200, h264, one published save per episode); target under
  10 s, beside the floor no recorder can beat: a bare interpreter importing LeRobot's dataset writer,
  measured in the same run. Its progress output must be one bar (no `datasets` "Map" bars);
- start-up answers: `--help` and an argument error, against a bare `python -c pass`;
- recording: the same 10 episodes in this process, time split by stage;
- reading: the recorded dataset through a torch DataLoader, as lerobot-train reads it, with the
  pyav and the torchcodec video backends (frames/s).
"""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "recording"))

EPISODES, FRAMES, IMAGE_SIZE = 10, 60, (110, 200)
TARGET_END_TO_END_S = 10.0
TARGET_ANSWER_S = 1.0
TORCS_RECORD = str(Path(sys.executable).with_name("torcs-record"))


def _timed_run(command: list[str]) -> tuple[float, float, subprocess.CompletedProcess]:
    """Wall seconds, CPU seconds (user + system: less sensitive to other load) and the result."""
    before, start = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True, timeout=600)
    wall, after = time.perf_counter() - start, resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime, result


def end_to_end(root: Path) -> dict:
    load = os.getloadavg()[0]
    floor_s, floor_cpu_s, _ = _timed_run([sys.executable, "-c", "import lerobot.datasets.lerobot_dataset"])
    command = [TORCS_RECORD, "--task", "pass_left", "--episodes", str(EPISODES), "--root", str(root)]
    seconds, cpu_s, result = _timed_run(command)
    if result.returncode != 0:
        raise RuntimeError(f"torcs-record failed: {result.stderr[-2000:]}")
    # A tqdm bar is "<desc>: NN%|": every description printed, the "Map" bars of datasets included.
    bars = sorted(set(re.findall(r"(?:^|[\r\n])([^\r\n|]*?): *\d+%\|", result.stderr)))
    return {
        "command": f"torcs-record --task pass_left --episodes {EPISODES}",
        "seconds": round(seconds, 2),
        "target_s": TARGET_END_TO_END_S,
        "meets_target": seconds < TARGET_END_TO_END_S,
        "cpu_s": round(cpu_s, 2),
        "import_lerobot_floor_s": round(floor_s, 2),
        "import_lerobot_floor_cpu_s": round(floor_cpu_s, 2),
        "ratio_to_import_floor": round(seconds / floor_s, 2),
        "load_average_at_start": round(load, 2),  # 1-minute load of the machine: other work inflates wall time
        "progress_bars": bars,
        "one_bar": bars == ["recording pass_left"],
        "summary": result.stdout.strip().splitlines()[0],
    }


def answers() -> dict:
    bare_s, _, _ = _timed_run([sys.executable, "-c", "pass"])
    help_s, _, _ = _timed_run([TORCS_RECORD, "--help"])
    usage_s, _, _ = _timed_run([TORCS_RECORD, "--task", "pass_left", "--episodes", "x"])  # argparse's own error
    task_s, _, result = _timed_run([TORCS_RECORD, "--task", "pass_middle"])  # our check: needs the task list
    assert "unknown --task" in result.stderr, result.stderr[-500:]
    return {
        "bare_python_s": round(bare_s, 3),
        "help_s": round(help_s, 3),
        "usage_error_s": round(usage_s, 3),
        "unknown_task_error_s": round(task_s, 3),
        "target_s": TARGET_ANSWER_S,
        "meets_target": max(help_s, usage_s, task_s) < TARGET_ANSWER_S,
    }


def record(root: Path) -> dict:
    from torcs_lerobot.tasks import task_spec
    from torcs_recording.recorder import EpisodeRecorder, RecordingSummary, Timings, record_episodes
    from torcs_recording.schema import dataset_features
    from torcs_recording.store import EpisodeStore

    start = time.perf_counter()
    recorder = EpisodeRecorder("pass_left", FRAMES, 10, image_size=IMAGE_SIZE)
    recorder.env.reset(seed=0)  # compiles / loads numba kernels and the track once
    labels = task_spec("pass_left").labels
    store = EpisodeStore.create(
        root,
        "bench/pass_left",
        10,
        dataset_features(IMAGE_SIZE, labels),
        {"task": "pass_left", "label_names": list(labels)},
    )
    setup_s = time.perf_counter() - start
    recorder.timings = Timings()  # count the recording only
    summary = record_episodes(recorder, store, EPISODES, 0, RecordingSummary(root))
    store.close()
    frames = sum(result.frames for result in summary.kept)
    return {
        "setup_s": round(setup_s, 3),
        "record_s": round(summary.seconds, 3),
        "frames": frames,
        "discarded_episodes": len(summary.discarded),
        "record_frames_per_s": round(frames / summary.seconds, 1),
        "stage_s": recorder.timings.as_dict(),
    }


def read(root: Path, backend: str, batch_size: int = 32) -> dict:
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset("bench/pass_left", root=root, video_backend=backend)
    loader = torch.utils.data.DataLoader(dataset, batch_size=batch_size, shuffle=True, num_workers=0)
    start = time.perf_counter()
    frames = sum(len(batch["index"]) for batch in loader)
    seconds = time.perf_counter() - start
    return {"frames": frames, "seconds": round(seconds, 3), "frames_per_s": round(frames / seconds, 1)}


def run() -> dict:
    with tempfile.TemporaryDirectory(prefix="bench-record-") as folder:
        results = {"end_to_end": end_to_end(Path(folder) / "cli"), "answers": answers()}
        root = Path(folder) / "pass_left"
        results["recording"] = record(root)
        results["read_pyav"] = read(root, "pyav")
        results["read_torchcodec"] = read(root, "torchcodec")
    return results


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))
