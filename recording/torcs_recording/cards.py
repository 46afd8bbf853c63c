"""Dataset cards: our per-family Jinja templates (datasets_cards/) inside LeRobot's card.

The family template renders the torcs-specific part (task, recording, schema, labels, loading);
`lerobot.datasets.utils.create_lerobot_dataset_card` wraps it with LeRobot's card data (tags,
license, the meta/info.json structure) and the citations. The same keyword arguments go to
`LeRobotDataset.push_to_hub` when pushing to huggingface.co, so both cards agree.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

CARDS_DIR = Path(__file__).parent / "datasets_cards"  # the top-level datasets_cards/, linked into the package
PAPERS = (
    "InfoGAIL (Li, Song, Ermon 2017, [arXiv:1703.08840](https://arxiv.org/abs/1703.08840)); "
    "Directed-InfoGAIL (Sharma et al. 2019, [arXiv:1810.01266](https://arxiv.org/abs/1810.01266))"
)
EXPERT_NOTES = {
    "scripted": "privileged: it reads the simulator's ground truth",
    "keyboard": "a person at the keyboard",
    "gamepad": "a person with a gamepad",
}


def family(task: str) -> str:
    """The card template of a task: its family's (a dataset of an unknown task gets the plain lap card)."""
    from torcs_lerobot.tasks import TASKS, family_of

    return family_of(task) if task in TASKS else "lap"


def render_description(root: str | Path, repo_id: str) -> str:
    """The torcs-specific markdown of the card, from the dataset's own metadata."""
    import jinja2
    from lerobot.datasets.io_utils import load_info

    from torcs_lerobot.tasks import TASKS, family_text
    from torcs_recording.schema import IMAGE_KEY, STATE_KEY
    from torcs_recording.store import read_episode_sidecar, read_recording_info

    root = Path(root)
    info = load_info(root)
    recording = read_recording_info(root)
    episodes = read_episode_sidecar(root)
    task = recording.get("task", "unknown")
    height, width, _ = info.features[IMAGE_KEY]["shape"]
    seeds = sorted(record["seed"] for record in episodes if record.get("seed") is not None)
    environment = jinja2.Environment(
        loader=jinja2.FileSystemLoader(CARDS_DIR),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        keep_trailing_newline=True,
    )
    template = environment.get_template(f"{family(task)}.md")
    return template.render(
        repo_id=repo_id,
        task=task,
        task_text=recording.get("task_text", task),
        family_text=family_text(task) if task in TASKS else task,
        expert=recording.get("expert", "scripted"),
        expert_note=EXPERT_NOTES.get(recording.get("expert", "scripted"), ""),
        backend=recording.get("backend", "embedded"),
        tracks=sorted({record["track"] for record in episodes if "track" in record}) or [recording.get("track", "?")],
        fps=info.fps,
        control_steps=recording.get("control_steps_per_frame", 50 // info.fps),
        image_height=height,
        image_width=width,
        codec=info.features[IMAGE_KEY].get("info", {}).get("video.codec", recording.get("codec", "h264")),
        episodes=info.total_episodes,
        frames=info.total_frames,
        discarded=len(recording.get("discarded", [])),
        seeds=f"{seeds[0]}..{seeds[-1]}" if seeds else "none",
        state_names=info.features[STATE_KEY]["names"],
        label_names=recording.get("label_names", []),
    )


def card_kwargs(root: str | Path, repo_id: str | None = None) -> dict[str, Any]:
    """The keyword arguments of `create_lerobot_dataset_card` / `push_to_hub` for this dataset."""
    from torcs_recording.store import read_recording_info

    root = Path(root)
    task = read_recording_info(root).get("task", "unknown")
    return {
        "tags": ["torcs", "autonomous-driving", "imitation-learning", f"torcs-{family(task)}"],
        "license": "apache-2.0",
        "dataset_description": render_description(root, repo_id or root.name),
        "paper": PAPERS,
        "citation_bibtex": (CARDS_DIR / "citations.bib").read_text().strip(),
    }


def write_card(root: str | Path, repo_id: str) -> Path:
    """Render the card into the dataset's README.md (done on save and before every push)."""
    from lerobot.datasets.io_utils import load_info
    from lerobot.datasets.utils import create_lerobot_dataset_card

    root = Path(root)
    kwargs = card_kwargs(root, repo_id)
    card = create_lerobot_dataset_card(dataset_info=load_info(root), repo_id=repo_id, **kwargs)
    path = root / "README.md"
    card.save(path)
    return path
