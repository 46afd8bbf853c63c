"""The recording loop: an expert drives the gym env, every frame goes to an `EpisodeStore`.

The expert acts once per dataset frame and its action is held for `50 / fps` control steps, exactly
as `torcs_lerobot/Torcs-v0` with `control_steps_per_step = 50 / fps` will run a trained policy, so
the observations a policy is trained on are the ones it sees at evaluation. An episode the expert
fails (`judge_episode`, or the env ending it early) is discarded and re-recorded with the next seed.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from torcs_lerobot.driving import CONTROL_HZ, VALID_FPS
from torcs_recording.schema import Frame

MAX_FAILURES_IN_A_ROW = 10


class RecordError(RuntimeError):
    """Recording cannot go on; the message names the fix (exit code 2 on the command line)."""


@dataclass
class EpisodeResult:
    seed: int
    kept: bool
    reason: str
    frames: int


@dataclass
class Timings:
    """Wall time by stage, to see where recording spends it (seconds)."""

    simulation: float = 0.0  # env steps without the camera (physics, traffic, sensors)
    rendering: float = 0.0  # the first-person camera
    expert: float = 0.0
    encoding: float = 0.0  # add_frame: frames to the streaming video encoder (and the reopen of a resumed dataset)
    saving: float = 0.0  # save_episode: encoder flush, parquet, metadata, finalize

    def as_dict(self) -> dict[str, float]:
        return {name: round(value, 4) for name, value in vars(self).items()}


@dataclass
class EpisodeRecorder:
    """Drives one task with one expert on one backend; `record` adds one judged episode."""

    task: str
    frames: int
    fps: int = 10
    backend: str = "embedded"
    expert: str = "scripted"
    image_size: tuple[int, int] = (110, 200)
    backend_kwargs: dict = field(default_factory=dict)
    timings: Timings = field(default_factory=Timings)

    def __post_init__(self) -> None:
        import gymnasium as gym

        import torcs_lerobot  # noqa: F401  (registers the env)
        from torcs_lerobot.experts import make_expert

        if self.fps not in VALID_FPS:
            raise RecordError(f"bad --fps {self.fps}: the 50 Hz control loop needs one of {VALID_FPS} (default 10)")
        self.env = gym.make(
            "torcs_lerobot/Torcs-v0",
            task=self.task,
            backend=self.backend,
            image_size=self.image_size,
            control_steps_per_step=CONTROL_HZ // self.fps,
            observe_image=False,  # rendered here, to time it apart from the simulation
            render_mode="rgb_array",
            backend_kwargs=self.backend_kwargs,
        )
        self.driver = make_expert(self.expert, self.task)

    def begin(self, seed: int) -> dict:
        """Reset into the episode of `seed`. Called once before the dataset is created, it reaches a
        remote backend before anything is written; `record` calls it again right before driving,
        since a real-time SCR server does not wait while the dataset is being set up."""
        observation, _ = self._timed("simulation", lambda: self.env.reset(seed=seed))
        return observation

    def record(self, store, seed: int, on_frame: Callable[[], None] = lambda: None) -> EpisodeResult:
        """Record one episode into `store`; saved if the expert succeeded, else discarded."""
        from torcs_lerobot.evaluation import judge_episode
        from torcs_lerobot.tasks import label_text

        observation = self.begin(seed)
        env = self.env.unwrapped
        self.driver.reset(env.scenario, env.view)
        views = [env.view]
        failure = ""
        for _ in range(self.frames):
            view = env.view
            image = self._timed("rendering", self.env.render)
            control = self._timed("expert", lambda: self.driver.act(view))
            label = int(self.driver.label(view))
            action = np.clip(np.array([control.steer, control.accel, control.brake], dtype=np.float32),
                             env.action_space.low, env.action_space.high)
            frame = Frame(image, observation["agent_pos"], observation["sensors"], action, label,
                          label_text(self.task, label))
            self._timed("encoding", lambda: store.add_frame(frame.as_lerobot()))
            on_frame()
            observation, _, terminated, truncated, info = self._timed("simulation", lambda: self.env.step(action))
            views.append(env.view)
            if terminated or truncated:
                failure = ", ".join(info["events"]) or "episode ended early"
                break
        outcome = judge_episode(self.task, env.scenario, views)
        if failure or not outcome.success:
            store.discard_episode()
            return EpisodeResult(seed, False, failure or outcome.reason, len(views) - 1)
        self._timed("saving", lambda: store.save_episode(self.episode_metadata(env.scenario, seed)))
        return EpisodeResult(seed, True, outcome.reason, self.frames)

    def episode_metadata(self, scenario, seed: int) -> dict:
        """What the sidecar keeps per episode (it survives LeRobot's dataset tools)."""
        from torcs_lerobot.tasks import subtask_id, task_label

        metadata = {"task": self.task, "seed": seed, "track": scenario.track, "backend": self.backend,
                    "expert": self.expert, "frames": self.frames, "scenario": scenario.name}
        if self.task == "mixed":
            subtasks = list(scenario.subtasks)
            metadata.update(label=[subtask_id(name) for name in subtasks], subtasks=subtasks)
        else:
            metadata["label"] = task_label(self.task)
        return metadata

    def _timed(self, stage: str, call: Callable):
        start = time.perf_counter()
        result = call()
        setattr(self.timings, stage, getattr(self.timings, stage) + time.perf_counter() - start)
        return result

    def close(self) -> None:
        self.env.close()


@dataclass
class RecordingSummary:
    root: Path
    kept: list[EpisodeResult] = field(default_factory=list)
    discarded: list[EpisodeResult] = field(default_factory=list)
    seconds: float = 0.0
    interrupted: bool = False

    def lines(self) -> list[str]:
        frames = sum(result.frames for result in self.kept)
        lines = [
            f"{'interrupted: ' if self.interrupted else ''}kept {len(self.kept)} episodes ({frames} frames), "
            f"discarded {len(self.discarded)}, in {self.seconds:.1f} s "
            f"({frames / max(self.seconds, 1e-9):.0f} frames/s)",
        ]
        lines += [f"  discarded seed {r.seed}: {r.reason} (after {r.frames} frames)" for r in self.discarded]
        lines.append(f"dataset: {self.root}" if self.root.exists() else "dataset: none (nothing was kept)")
        return lines


def record_episodes(recorder: EpisodeRecorder, store, episodes: int, first_seed: int, summary: RecordingSummary,
                    on_frame: Callable[[], None] = lambda: None,
                    on_episode: Callable[[EpisodeResult], None] = lambda result: None) -> RecordingSummary:
    """Record until `store` holds `episodes` episodes, re-recording failed seeds with the next one.

    `summary` is filled as episodes finish, so it is complete up to an interruption too.
    """
    start = time.perf_counter()
    seed, failures_in_a_row = first_seed, 0
    try:
        while store.num_episodes < episodes:
            result = recorder.record(store, seed, on_frame)
            (summary.kept if result.kept else summary.discarded).append(result)
            on_episode(result)
            failures_in_a_row = 0 if result.kept else failures_in_a_row + 1
            if failures_in_a_row >= MAX_FAILURES_IN_A_ROW:
                raise RecordError(
                    f"the {recorder.expert} expert failed {failures_in_a_row} episodes in a row (last: "
                    f"{result.reason}): check the task/backend pairing, or record with another expert"
                )
            seed += 1
    finally:
        summary.seconds = time.perf_counter() - start
    return summary
