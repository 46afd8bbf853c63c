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

import gymnasium as gym
import numpy as np

from torcs_lerobot.driving import DrivingView, control_steps_per_frame
from torcs_lerobot.episodes import behaviour_of, judge_episode
from torcs_lerobot.experts import make_expert
from torcs_lerobot.experts.scripted import FOLLOW_HEADWAY, FOLLOW_REACH, TRAFFIC_LOOKAHEAD
from torcs_lerobot.tasks import family_of, family_text, make_scenario, shows_behaviour, subtask_id, task_label
from torcs_lerobot.tracks import load_track
from torcs_recording.errors import RecordError
from torcs_recording.schema import Frame

MAX_FAILURES_IN_A_ROW = 10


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
    """Drives one task with one expert on one backend; `record` adds one judged episode.

    Everything it knows of the race comes through the env's API: observations, `render()` and the
    per-step `info["state"]` (rebuilt into `DrivingView`s for the expert and the judge), never
    `env.unwrapped`, so the same loop runs over any wrapper or a vector env's sub-env.
    """

    task: str
    frames: int
    fps: int = 10
    backend: str = "embedded"
    expert: str = "scripted"
    image_size: tuple[int, int] = (110, 200)
    backend_kwargs: dict = field(default_factory=dict)
    camera: str = "ours"
    # DART (Laskey et al. 2017): the steering driven is the expert's plus N(0, perturb_steer^2), seeded by
    # the episode's seed; the frame stores the action the expert intended, so that a policy learns from
    # states off the expert's own line how it gets back (behaviour cloning's covariate shift).
    perturb_steer: float = 0.0
    # DART on the expert's traffic decisions (traffic, scripted expert): each episode the expert driven
    # decides its lane changes up to `perturb_lane` m late and follows the car ahead with up to
    # `perturb_headway` s less headway (each drawn uniformly, seeded by the episode's seed), so that it
    # comes closer behind slower cars than it would; each frame stores what the unperturbed expert would
    # do from that very state (`ScriptedExpert.unperturbed`): how to pull out from behind a car reached
    # too late, and how to drop back from one followed too close.
    perturb_lane: float = 0.0
    perturb_headway: float = 0.0
    # and reacts to a car ahead in its path only once it is `perturb_reaction` m nearer than its own
    # FOLLOW_REACH (nose to tail; every episode alike), so that it comes up on a slower car fast and must
    # brake hard: each frame stores how the unperturbed expert, which began following long before, brakes
    # from there (the demonstrations otherwise hold no hard braking: docs/training.md, "Braking in traffic").
    perturb_reaction: float = 0.0
    timings: Timings = field(default_factory=Timings)

    def __post_init__(self) -> None:
        if self.decisions_perturbed and (self.task != "traffic" or self.expert != "scripted"):
            raise ValueError(
                "--perturb-lane, --perturb-headway and --perturb-reaction perturb the scripted expert's traffic "
                f"decisions, not the {self.expert} expert's on {self.task}: record with --task traffic --expert "
                "scripted, or leave them out"
            )
        try:
            steps = control_steps_per_frame(self.fps)
        except ValueError as error:
            raise RecordError(f"bad --fps {self.fps}: {error}") from None
        self.env = gym.make(
            "torcs_lerobot/Torcs-v0",
            task=self.task,
            backend=self.backend,
            image_size=self.image_size,
            control_steps_per_step=steps,
            observe_image=False,  # rendered here, to time it apart from the simulation
            render_mode="rgb_array",
            backend_kwargs=self.backend_kwargs,
            camera=self.camera,
        )
        self.driver = make_expert(self.expert, self.task)

    @property
    def decisions_perturbed(self) -> bool:
        """Whether the expert driven is not the one whose actions are stored (DART on its decisions)."""
        return bool(self.perturb_lane or self.perturb_headway or self.perturb_reaction)

    def begin(self, seed: int):
        """Reset into the episode of `seed`; returns (observation, scenario, first view). Called once
        before the dataset is created, it reaches a remote backend before anything is written;
        `record` calls it again right before driving, since a real-time SCR server does not wait
        while the dataset is being set up."""
        scenario = make_scenario(self.task, seed)  # given to the env, so the judge sees the very same one
        observation, info = self._timed("simulation", self.env.reset, seed=seed, options={"scenario": scenario})
        return observation, scenario, DrivingView.from_state(info["state"], load_track(scenario.track))

    def record(self, store, seed: int, on_frame: Callable[[], None] = lambda: None) -> EpisodeResult:
        """Record one episode into `store`; saved if the expert succeeded, else discarded."""
        observation, scenario, view = self.begin(seed)
        self.driver.reset(scenario, view)
        views, failure, text = [view], "", family_text(self.task)  # the family only: the side is the label's
        noise = np.random.default_rng(seed)
        perturbed = self.decisions_perturbed
        if perturbed:
            decisions = np.random.default_rng([seed, 1])  # a stream of its own: the steering noise stays as it was
            self.driver.lane_lookahead = TRAFFIC_LOOKAHEAD - decisions.uniform(0.0, self.perturb_lane)
            self.driver.follow_headway = FOLLOW_HEADWAY - decisions.uniform(0.0, self.perturb_headway)
            self.driver.follow_reach = FOLLOW_REACH - self.perturb_reaction
        for _ in range(self.frames):
            image = self._timed("rendering", self.env.render)
            expert = self.driver.unperturbed() if perturbed else None
            driven = self._as_action(self._timed("expert", self.driver.act, view))
            action = driven.copy() if expert is None else self._as_action(self._timed("expert", expert.act, view))
            frame = Frame(
                image, observation["agent_pos"], observation["sensors"], action, int(self.driver.label(view)), text
            )
            self._timed("encoding", store.add_frame, frame.as_lerobot())
            on_frame()
            if self.perturb_steer:
                low, high = self.env.action_space.low[0], self.env.action_space.high[0]
                driven[0] = np.clip(driven[0] + noise.normal(0.0, self.perturb_steer), low, high)
            observation, _, terminated, truncated, info = self._timed("simulation", self.env.step, driven)
            view = DrivingView.from_state(info["state"], view.track)
            views.append(view)
            if terminated or truncated:
                failure = ", ".join(info.get("failures") or info.get("events") or []) or "episode ended early"
                break
        outcome = judge_episode(self.task, scenario, views)
        if failure or not outcome.success:
            store.discard_episode()
            return EpisodeResult(seed, False, failure or outcome.reason, len(views) - 1)
        metadata = self.episode_metadata(scenario, seed, views)
        self._timed("saving", store.save_episode, metadata)
        return EpisodeResult(seed, True, outcome.reason, self.frames)

    def _as_action(self, control) -> np.ndarray:
        """[steer, accel, brake] within the env's action space."""
        space = self.env.action_space
        return np.clip(np.array([control.steer, control.accel, control.brake], dtype=np.float32), space.low, space.high)

    def episode_metadata(self, scenario, seed: int, views) -> dict:
        """What the sidecar keeps per episode (it survives LeRobot's dataset tools)."""
        metadata = {
            "task": self.task,
            "seed": seed,
            "track": scenario.track,
            "backend": self.backend,
            "expert": self.expert,
            "camera": self.camera,
            "frames": self.frames,
            "perturb_steer": self.perturb_steer,
            "perturb_lane": self.perturb_lane,
            "perturb_headway": self.perturb_headway,
            "perturb_reaction": self.perturb_reaction,
            "scenario": scenario.name,
        }
        if self.task == "mixed":
            subtasks = list(scenario.subtasks)
            metadata.update(label=[subtask_id(name) for name in subtasks], subtasks=subtasks)
        elif self.task == family_of(self.task) and shows_behaviour(self.task):  # no side asked: the one driven
            metadata["label"] = behaviour_of(self.task, views)
        else:
            metadata["label"] = task_label(self.task)
        return metadata

    def _timed(self, stage: str, call: Callable, *args, **kwargs):
        start = time.perf_counter()
        result = call(*args, **kwargs)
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


def record_episodes(
    recorder: EpisodeRecorder,
    store,
    episodes: int,
    first_seed: int,
    summary: RecordingSummary,
    on_frame: Callable[[], None] = lambda: None,
    on_episode: Callable[[EpisodeResult], None] = lambda result: None,
) -> RecordingSummary:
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
