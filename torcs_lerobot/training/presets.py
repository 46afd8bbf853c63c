"""Named torcs-train settings: the ones the learning benchmark runs, for users to run as they are.

    torcs-train --preset=infogail_pass --dataset.root=DIR_LEFT,DIR_RIGHT --output_dir=OUT

A preset is a draccus config file (JSON, shipped in `presets/`) holding everything but the data and
the output folder: policy type and network sizes, the env's task and camera size, the loop's
schedule and its wall-clock budget. `--preset=NAME` stands for `--config_path=<that file>`; any other
argument overrides what the file says (e.g. `--seed=2`, `--time_limit_min=30` on a faster machine).
"""

from __future__ import annotations

from pathlib import Path

PRESETS_DIR = Path(__file__).parent / "presets"


def available_presets() -> list[str]:
    return sorted(path.stem for path in PRESETS_DIR.glob("*.json"))


def preset_path(name: str) -> Path:
    """The file of preset `name`; ValueError naming the presets there are."""
    path = PRESETS_DIR / f"{name}.json"
    if not path.is_file():
        raise ValueError(f"--preset={name}: no such preset; choose one of {', '.join(available_presets())}")
    return path


def expand_preset(args: list[str]) -> list[str]:
    """`args` with `--preset=NAME` (or `--preset NAME`) replaced by `--config_path=<its file>`."""
    out, rest = [], iter(args)
    for arg in rest:
        if arg == "--preset":
            arg = f"--preset={next(rest, '')}"
        if arg.startswith("--preset="):
            if any(a.startswith("--config_path") for a in args):
                raise ValueError("give --preset or --config_path, not both")
            arg = f"--config_path={preset_path(arg.split('=', 1)[1])}"
        out.append(arg)
    return out
