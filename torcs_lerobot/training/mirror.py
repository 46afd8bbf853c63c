"""Mirror images of demonstrations: each drive reflected about the track's centre line.

Why: the driving tasks are symmetric. A left-hand corner taken in its inside lane, mirrored, is a
right-hand corner taken in its inside lane; a pass on the left, mirrored, is a pass on the right. So
every demonstration is also a demonstration of its mirror image, and `--dataset.mirror` doubles the
mission's 10 demonstrations per setting without recording more. Each mirrored frame is what the
ego would have seen and done in the mirrored drive:

- the camera flipped left to right;
- the SCR, state and action columns mirrored as torcs_lerobot.envs.mirror_columns says (the side-carrying
  ones negated, the rays and opponent sectors reversed; torcs-record's names, so mirror only what
  torcs-record wrote);
- the evaluation-only label moved to its mirror meaning ("pass_left" <-> "pass_right"; a corner's
  inside lane stays the inside lane), read from the datasets' own label names.

The datasets on disk are not touched: the copies live only in the run's ExpertData.
"""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np

from torcs_lerobot.envs.mirror_columns import mirror_names
from torcs_lerobot.training.buffer import IMAGE_KEY
from torcs_lerobot.training.expert import LABEL_KEY, ExpertData

SIDES = {"left": "right", "right": "left"}
SIDE_WORD = re.compile(r"(?<![a-z])(left|right)(?![a-z])")  # as a word of its own: "pass_left", "left lane"


def mirror_label_map(label_names: dict[str, str]) -> dict[int, int]:
    """Each label id to the id of its mirror meaning: a name with "left" or "right" in it maps to the
    name with the other word; any other name (a corner's lane, free driving) to itself."""
    by_name = {name: int(index) for index, name in label_names.items()}
    mapping = {}
    for name, index in by_name.items():
        mirrored = SIDE_WORD.sub(lambda side: SIDES[side.group()], name)
        if mirrored not in by_name:
            raise ValueError(
                f"--dataset.mirror: the datasets' label {name!r} has no mirror label {mirrored!r} among "
                f"{sorted(by_name)}; record both sides, or leave --dataset.mirror off"
            )
        mapping[index] = by_name[mirrored]
    return mapping


def _names(features: dict, key: str) -> list[str]:
    """The column names of `key` in the datasets' meta/info.json, which say what each column mirrors to."""
    names = features.get(key, {}).get("names")
    if not names:
        raise ValueError(
            f"--dataset.mirror needs the column names of {key} in the datasets' meta/info.json, and they have "
            "none: record the demonstrations with torcs-record, or leave --dataset.mirror off"
        )
    return list(names)


def with_mirrored(expert: ExpertData) -> ExpertData:
    """The demonstrations followed by their mirror images, as episodes of their own."""
    features = expert.meta.features
    observations = {}
    for key, values in expert.observations.items():
        if key == IMAGE_KEY:
            mirrored = values[..., ::-1]  # (N, 3, H, W): flip the width
        else:
            source, sign = mirror_names(_names(features, key))
            mirrored = values[:, source] * sign.astype(values.dtype)
        observations[key] = np.concatenate([values, mirrored])
    source, sign = mirror_names(_names(features, "action"))
    actions = np.concatenate([expert.actions, expert.actions[:, source] * sign])
    label_names = features.get(LABEL_KEY, {}).get("info", {}).get("labels", {})
    mapping = mirror_label_map(label_names) if label_names else {}
    mirrored_labels = np.array([mapping.get(int(label), int(label)) for label in expert.labels])
    episodes = expert.episode_index
    return replace(
        expert,
        observations=observations,
        actions=actions.astype(np.float32),
        labels=np.concatenate([expert.labels, mirrored_labels.astype(expert.labels.dtype)]),
        episode_index=np.concatenate([episodes, episodes + episodes.max() + 1]),
    )
