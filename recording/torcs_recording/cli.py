"""`torcs-record`: record expert demonstrations of a task into a LeRobot v3 dataset.

    torcs-record --task pass_left --episodes 10 --root outputs/datasets/pass_left

Every saved episode is durable at once: killing the command loses at most the episode in progress,
and `--resume` continues the dataset up to `--episodes` episodes.

Only the standard library is imported before the arguments are parsed, so `--help` and argument
errors answer at once; torch, numba and the simulator load once the arguments are known.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shlex
import shutil
import signal
import sys
import tempfile
import threading
import warnings
from collections.abc import Iterator
from pathlib import Path

from torcs_recording.errors import RecordError

# Settings a resumed dataset shares with the run that continues it: key in meta/torcs_recording.json
# -> option. Left out with --resume, they are the dataset's; given, they must match it.
RESUME_SETTINGS = {"task": "--task", "backend": "--backend", "expert": "--expert", "camera": "--camera",
                   "frames": "--frames", "fps": "--fps", "image_size": "--image-size",
                   "perturb_steer": "--perturb-steer", "perturb_lane": "--perturb-lane",
                   "perturb_headway": "--perturb-headway", "perturb_reaction": "--perturb-reaction",
                   "video": "--video"}  # fmt: skip
DEFAULTS = {"backend": "embedded", "expert": "scripted", "camera": "ours", "image_size": "110x200",
            "perturb_steer": 0.0, "perturb_lane": 0.0, "perturb_headway": 0.0, "perturb_reaction": 0.0,
            "video": "compact"}  # fmt: skip
# Settings that came after the first datasets: one that lacks them was recorded with their DEFAULTS.
ADDED_LATER = ("camera", "perturb_steer", "perturb_lane", "perturb_headway", "perturb_reaction", "video")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="torcs-record", description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True, help="a task of torcs_lerobot.tasks.TASKS, e.g. pass_left")
    parser.add_argument("--episodes", type=int, default=10, help="episodes the dataset should hold (default 10)")
    parser.add_argument("--frames", type=int, help="frames per episode (default: the task's, 60 for pass/turn)")
    parser.add_argument("--fps", type=int, help="frames per second, dividing the 50 Hz control loop (default: 10)")
    parser.add_argument("--backend", help="embedded (default, our simulator), scr (an SCR server), torcs (TORCS)")
    parser.add_argument("--camera", help="ours (default, our renderer) or torcs (TORCS's own view, --backend torcs)")
    parser.add_argument("--host", default="127.0.0.1", help="SCR server host (--backend scr)")
    parser.add_argument("--port", type=int, default=3001, help="SCR server port (--backend scr)")
    parser.add_argument("--root", type=Path, help="dataset folder (default: $HF_LEROBOT_HOME/REPO_ID)")
    parser.add_argument("--repo-id", help="ORG/NAME of the dataset (default: local/torcs_TASK)")
    parser.add_argument("--expert", help="scripted (default, privileged), keyboard or gamepad (a person)")
    parser.add_argument("--seed", type=int, default=0, help="first scenario seed; failed episodes move to the next")
    parser.add_argument("--image-size", help="HEIGHTxWIDTH of the camera (default 110x200)")
    parser.add_argument(
        "--perturb-steer",
        type=float,
        default=0.0,
        metavar="STD",
        help="drive with Gaussian noise of this std on the expert's steering, storing the action it "
        "intended (DART, Laskey et al. 2017: demonstrations of recovering from drift; default 0)",
    )
    parser.add_argument(
        "--perturb-lane",
        type=float,
        metavar="M",
        help="traffic: drive the scripted expert deciding its lane changes up to M m late (drawn per episode), "
        "storing what it would do from there had it decided on time (DART on the decision: demonstrations of "
        "pulling out from close behind a slower car; default 0)",
    )
    parser.add_argument(
        "--perturb-headway",
        type=float,
        metavar="S",
        help="traffic: drive the scripted expert following the car ahead with up to S s less than its 1 s "
        "headway (drawn per episode), storing what it would do from there (DART on following: "
        "demonstrations of dropping back from a car followed too close; default 0)",
    )
    parser.add_argument(
        "--perturb-reaction",
        type=float,
        metavar="M",
        help="traffic: drive the scripted expert reacting to a car ahead in its path only once it is M m nearer "
        "than its 60 m reach (nose to tail, every episode), storing what it would do from there (DART on "
        "following: demonstrations of braking hard behind a slower car come up on fast; default 0)",
    )
    parser.add_argument(
        "--video",
        help="how the camera is stored: compact (default; 4:2:0 h264, a few levels off the rendered pixels) or "
        "exact (lossless h264, the pixels as rendered, 2-3x the bytes: nothing for an adversarial critic to "
        "tell from the env's frames but the driving)",
    )
    parser.add_argument("--resume", action="store_true", help="add to the dataset at --root (repairs it first)")
    parser.add_argument("--push", action="store_true", help="push the dataset when done (see --mirror/--git-url)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--mirror", type=Path, help="with --push: a git-backed mirror's mirrors-path (olah)")
    where.add_argument("--git-url", help="with --push: any git remote")
    return parser  # fmt: skip


def resolve(args: argparse.Namespace) -> argparse.Namespace:
    """Check every argument, fill the defaults (the dataset's with --resume); RecordError names the fix.

    The cheap checks come first; nothing here starts a backend or writes anything.
    """
    from torcs_recording.hub import HubError, check_repo_id

    if args.episodes < 1:
        raise RecordError(f"bad --episodes {args.episodes}: give at least 1")
    if args.frames is not None and args.frames < 1:
        raise RecordError(f"bad --frames {args.frames}: give at least 1 (or leave it out for the task's default)")
    if args.seed < 0:
        raise RecordError(f"bad --seed {args.seed}: seeds are >= 0")
    if args.perturb_steer is not None and not 0.0 <= args.perturb_steer <= 1.0:
        raise RecordError(f"bad --perturb-steer {args.perturb_steer}: give a std in [0, 1] (steering spans -1..1)")
    args.repo_id = args.repo_id or f"local/torcs_{args.task}"
    try:
        check_repo_id(args.repo_id)
    except HubError as error:
        raise RecordError(str(error).replace("bad repo id", "bad --repo-id")) from None

    from torcs_lerobot.tasks import TASKS, task_spec  # each check imports only what it needs, the task list first

    if args.task not in TASKS:
        raise RecordError(f"unknown --task {args.task!r}: choose one of {', '.join(TASKS)}")
    args.spec = task_spec(args.task)

    from torcs_lerobot.experts.scripted import FOLLOW_HEADWAY, FOLLOW_REACH, TRAFFIC_LOOKAHEAD

    # What the perturbations may take off the expert's own lookahead, headway and reach: it still decides
    # 5 m before a slower car, keeps 0.1 s and reacts 5 m behind one.
    decision_bounds = {
        "perturb_lane": (TRAFFIC_LOOKAHEAD - 5.0, "metres", f"the expert decides at {TRAFFIC_LOOKAHEAD:g}"),
        "perturb_headway": (FOLLOW_HEADWAY - 0.1, "seconds", f"of a {FOLLOW_HEADWAY:g} s headway"),
        "perturb_reaction": (FOLLOW_REACH - 5.0, "metres", f"the expert reacts {FOLLOW_REACH:g} m behind a car ahead"),
    }
    for key, (most, unit, why) in decision_bounds.items():
        value = getattr(args, key)
        if value is not None and not 0.0 <= value <= most:
            raise RecordError(f"bad {RESUME_SETTINGS[key]} {value}: give {unit} in [0, {most:g}] ({why})")

    from torcs_lerobot.driving import control_steps_per_frame
    from torcs_lerobot.envs.backends import BACKENDS
    from torcs_lerobot.experts import EXPERT_KINDS
    from torcs_recording.schema import VIDEO_MODES, parse_image_size
    from torcs_recording.store import has_dataset, read_recording_info

    choice_lists = {"backend": BACKENDS, "expert": EXPERT_KINDS, "video": tuple(VIDEO_MODES)}
    if args.camera is not None:
        from torcs_lerobot.envs.torcs_env import CAMERAS

        choice_lists["camera"] = CAMERAS
    for name, choices in choice_lists.items():
        value = getattr(args, name)
        if value is not None and value not in choices:
            raise RecordError(f"unknown --{name} {value!r}: choose one of {', '.join(choices)}")
    if args.image_size is not None:
        try:
            args.image_size = parse_image_size(args.image_size)
        except ValueError as error:
            raise RecordError(str(error)) from None
    if args.root is None:
        from lerobot.utils.constants import HF_LEROBOT_HOME

        args.root = HF_LEROBOT_HOME / args.repo_id
    args.root = args.root.expanduser().resolve()
    check_root(args.root, args.resume)
    recorded = read_recording_info(args.root) if args.resume and has_dataset(args.root) else {}
    defaults = {
        **DEFAULTS,
        "image_size": parse_image_size(DEFAULTS["image_size"]),
        "frames": args.spec.frames,
        "fps": args.spec.fps,
    }
    for key, option in RESUME_SETTINGS.items():
        # (a dataset recorded before --camera, a --perturb-* or --video existed was recorded with their
        # defaults: our camera, without perturbation and compact; other settings it lacks are not checked)
        legacy = DEFAULTS[key] if recorded and key in ADDED_LATER else None
        given, before = getattr(args, key), recorded.get(key, legacy)
        if key == "image_size" and before is not None:
            before = tuple(before)
        if given is not None and before is not None and given != before:
            raise RecordError(
                f"--resume: {args.root} was recorded with {option} {show(before)}, not {show(given)}: "
                f"pass {option} {show(before)} (or leave it out), or choose another --root"
            )
        setattr(args, key, given if given is not None else before if before is not None else defaults[key])
    try:
        control_steps_per_frame(args.fps)
    except ValueError as error:
        raise RecordError(f"bad --fps {args.fps}: {error}") from None
    return args


def show(value) -> str:
    """A setting as it is written on the command line (an image size as HEIGHTxWIDTH)."""
    return "x".join(map(str, value)) if isinstance(value, tuple) else str(value)


def check_root(root: Path, resume: bool) -> None:
    """A --root that can hold the dataset, before any backend starts: one line naming the fix."""
    from torcs_recording.store import has_dataset, is_leftover_only

    if root.exists() and not root.is_dir():
        raise RecordError(f"--root {root} is a file: give a folder for the dataset")
    if root.exists() and any(root.iterdir()) and not is_leftover_only(root):
        if not resume:
            raise RecordError(f"{root} already exists: pass --resume to add to it, or choose another --root")
        if not has_dataset(root):
            raise RecordError(f"{root} is not a LeRobot dataset (no meta/info.json): choose another --root")
    existing = next(folder for folder in (root, *root.parents) if folder.exists())
    if not existing.is_dir():
        raise RecordError(f"--root {root}: {existing} is a file, not a folder: choose another --root")
    try:
        tempfile.TemporaryDirectory(dir=existing).cleanup()
    except OSError as error:
        raise RecordError(
            f"--root {root}: cannot write in {existing} ({error.strerror}): choose a --root in a folder you can write"
        ) from None


def continue_command(args: argparse.Namespace) -> str:
    """The command that continues this run: every option it was given, plus --resume."""
    return shlex.join(["torcs-record", *args.argv, *([] if args.resume else ["--resume"])])


class StopBetweenFrames:
    """Ctrl-C or SIGTERM asks the recording to stop at the next frame boundary instead of raising
    wherever the signal lands: `datasets` and LeRobot writers catch KeyboardInterrupt to clean up, and
    a stop landing there was seen to be lost. A second Ctrl-C interrupts at once.

    Before recording (loading, reaching the backend) a Ctrl-C interrupts at once, and is remembered
    too: numba's compiler callbacks swallow a KeyboardInterrupt ("Exception ignored on calling ctypes
    callback"), which happened to 3 of 120 Ctrl-Cs sent 0.55-1.1 s in, and the next `check()`
    stops then."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    @contextlib.contextmanager
    def interrupting_at_once(self) -> Iterator[None]:
        """Start-up: Ctrl-C raises KeyboardInterrupt where it lands, and is remembered."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        previous = signal.signal(signal.SIGINT, self._interrupt_now)
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, previous)

    def _interrupt_now(self, signum: int, _frame) -> None:
        self.signum = signum
        raise KeyboardInterrupt

    def __enter__(self) -> StopBetweenFrames:
        if threading.current_thread() is threading.main_thread():  # signal handlers live in the main thread
            self._previous = {sig: signal.signal(sig, self._request) for sig in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc_info) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _request(self, signum: int, _frame) -> None:
        self.signum = signum
        signal.signal(signal.SIGINT, signal.default_int_handler)

    def check(self) -> None:
        """Raise KeyboardInterrupt if a stop was requested; called between frames."""
        if self.signum is not None:
            raise KeyboardInterrupt

    @property
    def exit_code(self) -> int:
        """The shell's 128 + signal number (130 for Ctrl-C, also when interrupted at once)."""
        return 128 + (self.signum or signal.SIGINT)


def quiet_datasets(as_command: bool) -> None:
    """One progress bar, ours: no `datasets` "Map" bar per saved episode. LeRobot's
    `SuppressProgressBars` re-enables datasets' bars when it exits, so a command sets the environment
    variable, which datasets reads on import and which has priority over code. Called in-process
    (tests, scripts), it only switches them off and leaves the process's environment alone."""
    if as_command and "datasets" not in sys.modules:
        os.environ.setdefault("HF_DATASETS_DISABLE_PROGRESS_BARS", "1")
        warnings.filterwarnings("ignore", message="Cannot enable progress bars")  # LeRobot tries after each save
    else:
        import datasets

        datasets.disable_progress_bars()


def main(argv: list[str] | None = None) -> int:
    as_command, argv = argv is None, sys.argv[1:] if argv is None else [str(arg) for arg in argv]
    args = build_parser().parse_args(argv)
    args.argv = argv
    stop = StopBetweenFrames()
    try:
        with stop.interrupting_at_once():
            quiet_datasets(as_command)
            return record(resolve(args), stop)
    except RecordError as error:
        print(f"torcs-record: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # during start-up (loading the simulator, reaching the backend) or a second Ctrl-C
        print("torcs-record: interrupted; every saved episode is kept", file=sys.stderr)
        if as_command:
            exit_interrupted()
        return 128 + signal.SIGINT


def exit_interrupted() -> None:
    """Exit 130 now (every `finally` has run: the store is closed). Run as `python -m`, Python's own exit
    turns 130 into death by SIGINT whenever the KeyboardInterrupt passed through code run by eval or
    exec, however it was caught afterwards (CPython 3.12; numba and scipy run such code while they
    load: 5 of 40 Ctrl-Cs sent 0.55-1.1 s into start-up, and once in CI)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(128 + signal.SIGINT)


def record(args: argparse.Namespace, stop: StopBetweenFrames) -> int:
    """Connect first (a bad backend costs nothing), then record, then summarise (and push)."""
    from tqdm import tqdm

    from torcs_lerobot.scr import ScrError
    from torcs_recording.cards import write_card
    from torcs_recording.recorder import EpisodeRecorder, RecordingSummary, record_episodes
    from torcs_recording.store import has_dataset, note_discarded, open_store

    backend_kwargs = {"host": args.host, "port": args.port} if args.backend == "scr" else {}
    try:  # the env checks the combination (e.g. --camera torcs needs --backend torcs) before any backend starts
        recorder = EpisodeRecorder(
            args.task,
            args.frames,
            args.fps,
            args.backend,
            args.expert,
            args.image_size,
            backend_kwargs,
            camera=args.camera,
            perturb_steer=args.perturb_steer,
            perturb_lane=args.perturb_lane,
            perturb_headway=args.perturb_headway,
            perturb_reaction=args.perturb_reaction,
        )
    except ValueError as error:
        raise RecordError(str(error).splitlines()[0]) from None
    backend_failure = None
    try:
        first_seed = next_seed(args)
        try:
            recorder.begin(first_seed)  # reaches the SCR server / TORCS before anything is written
        except Exception as error:
            message = str(error).splitlines()[0] if str(error) else type(error).__name__
            raise RecordError(f"cannot start the {args.backend} backend: {message}") from None
        stop.check()  # a Ctrl-C that start-up swallowed: nothing is written yet
        with stop:  # from here a Ctrl-C stops at the next frame: the dataset is never left half-created
            created = not has_dataset(args.root)  # a new dataset (or the leftovers of one that kept nothing)
            store = open_store(args.root, args.repo_id, recording_settings(args))
            for fix in store.repairs:
                print(f"repair: {fix}", flush=True)
            # Again after the repair: it may have published an episode a kill left complete, whose seed
            # was tried (the first `begin` only reached the backend; `record` resets to each seed).
            first_seed = next_seed(args)
            summary = RecordingSummary(args.root)
            todo = max(args.episodes - store.num_episodes, 0)
            bar = tqdm(total=todo * args.frames, unit="frame", desc=f"recording {args.task}", dynamic_ncols=True)

            def on_episode(result) -> None:
                if not result.kept:
                    bar.update(-result.frames)  # those frames were dropped: record them again
                    note_discarded(args.root, result.seed, result.reason)
                bar.set_postfix(kept=len(summary.kept), discarded=len(summary.discarded))

            def on_frame() -> None:
                bar.update(1)
                stop.check()

            try:
                stop.check()
                record_episodes(recorder, store, args.episodes, first_seed, summary, on_frame, on_episode)
            except KeyboardInterrupt:
                summary.interrupted = True
            except (ScrError, OSError) as error:  # the server went away mid-recording: keep what was saved
                summary.interrupted = True
                backend_failure = f"the {args.backend} backend failed: {str(error).splitlines()[0]}"
            finally:
                bar.close()
                store.close()  # drops the episode in progress, keeps every saved one
                if created and store.num_episodes == 0:
                    shutil.rmtree(args.root, ignore_errors=True)  # nothing was kept: leave no empty dataset behind
    finally:
        recorder.close()
    if store.num_episodes:
        write_card(args.root, args.repo_id)
    print("\n".join(summary.lines()))
    if summary.interrupted:
        if backend_failure:
            raise RecordError(
                f"{backend_failure}; the saved episodes are kept: fix the backend, then {continue_command(args)}"
            )
        print(f"continue with: {continue_command(args)}")
        return stop.exit_code
    if args.push:
        from torcs_recording.hub import HubError, push

        try:
            print(f"pushed to {push(args.root, args.repo_id, mirror=args.mirror, git_url=args.git_url)}")
        except HubError as error:
            raise RecordError(f"{error} (the dataset is saved at {args.root}; push it with torcs-hub push)") from None
    return 0


def recording_settings(args: argparse.Namespace) -> dict:
    """meta/torcs_recording.json of a new dataset: how it was recorded and what its labels mean."""
    from torcs_lerobot.driving import control_steps_per_frame
    from torcs_recording.schema import VIDEO_CODEC

    return {
        "task": args.task, "task_text": args.spec.description, "label_names": list(args.spec.labels),
        "fps": args.fps, "frames": args.frames,
        "image_size": list(args.image_size), "backend": args.backend, "expert": args.expert, "camera": args.camera,
        "perturb_steer": args.perturb_steer, "perturb_lane": args.perturb_lane,
        "perturb_headway": args.perturb_headway, "perturb_reaction": args.perturb_reaction, "video": args.video,
        "track": args.spec.track, "control_steps_per_frame": control_steps_per_frame(args.fps), "codec": VIDEO_CODEC,
        "discarded": [],
    }  # fmt: skip


def next_seed(args: argparse.Namespace) -> int:
    """--seed, or with --resume one past every seed the dataset already tried (kept or discarded)."""
    from torcs_recording.store import read_episode_sidecar, read_recording_info

    tried = [record["seed"] for record in read_episode_sidecar(args.root)]
    tried += [entry["seed"] for entry in read_recording_info(args.root).get("discarded", [])]
    return max([args.seed - 1, *tried]) + 1


if __name__ == "__main__":
    sys.exit(main())
