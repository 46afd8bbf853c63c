"""The layers of docs/ARCHITECTURE.md hold in the code: imports run one way, down.

Read from the source with `ast`, so a new upward import (at module level or inside a function) fails
here, named, before it becomes a cycle. The driving core is also driven with torch and lerobot
blocked, so a stray framework import in it fails here rather than on a user's lean install.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {
    "torcs_lerobot": REPO_ROOT / "torcs_lerobot",
    "torcs_recording": REPO_ROOT / "recording" / "torcs_recording",
    "lerobot_policy_torcs": REPO_ROOT / "policies" / "lerobot_policy_torcs" / "lerobot_policy_torcs",
}
# Bottom to top, as docs/ARCHITECTURE.md draws them. Parts on one floor import neither each other.
FLOORS: list[tuple[str, ...]] = [
    ("torcs_lerobot.tracks",),
    ("torcs_lerobot.sim",),
    ("torcs_lerobot.driving",),
    ("torcs_lerobot.tasks",),
    ("torcs_lerobot.episodes",),
    ("torcs_lerobot.scr", "torcs_lerobot.render", "torcs_lerobot.torcs"),
    ("torcs_lerobot.envs",),
    ("torcs_lerobot.experts",),
    ("torcs_recording", "lerobot_policy_torcs"),
    ("torcs_lerobot.commands", "torcs_lerobot.cluster"),
    ("torcs_lerobot.training",),
    ("torcs_lerobot.evaluation",),
    ("torcs_lerobot.demo",),
]
DRIVING_CORE = [part for floor in FLOORS[:8] for part in floor]
FRAMEWORKS = ("torch", "lerobot")


@dataclass(frozen=True)
class Import:
    source: str  # the importing module
    target: str  # the imported module (a `from X import name` of a submodule name counts as X.name)
    line: int
    in_function: bool


def module_name(package: str, path: Path) -> str:
    parts = path.relative_to(PACKAGES[package]).with_suffix("").parts
    parts = parts[:-1] if parts[-1] == "__init__" else parts
    return ".".join((package, *parts))


def project_modules() -> dict[str, Path]:
    return {module_name(p, f): f for p, root in PACKAGES.items() for f in sorted(root.rglob("*.py"))}


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> list[Import]:
    """Every import of a project module in `path`, with whether it sits inside a function."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: list[Import] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
            targets: list[str] = []
            if isinstance(child, ast.Import):
                targets = [alias.name for alias in child.names]
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    anchor = package.split(".")[: len(package.split(".")) - child.level + 1]
                    base = ".".join([*anchor, *([child.module] if child.module else [])])
                targets = [base]
                targets += [f"{base}.{alias.name}" for alias in child.names if f"{base}.{alias.name}" in modules]
            for target in targets:
                if target.split(".")[0] in PACKAGES:
                    found.append(Import(module, target, child.lineno, in_function))
            visit(child, inner)

    visit(ast.parse(path.read_text()), False)
    return found


def all_imports() -> list[Import]:
    modules = project_modules()
    return [edge for module, path in modules.items() for edge in imports_of(module, path, modules)]


def part_of(module: str) -> tuple[int, str]:
    """(floor, part) of a project module: the longest FLOORS entry it lies under."""
    best: tuple[int, str] | None = None
    for floor, parts in enumerate(FLOORS):
        for part in parts:
            if (module == part or module.startswith(part + ".")) and (best is None or len(part) > len(best[1])):
                best = (floor, part)
    assert best is not None, f"{module} lies on no floor: add it to FLOORS here and to docs/ARCHITECTURE.md"
    return best


def test_every_module_lies_on_a_floor():
    for module in project_modules():
        if module != "torcs_lerobot":  # the package root only registers the env (it imports envs)
            part_of(module)


def test_no_import_runs_up_or_sideways():
    wrong = []
    for edge in all_imports():
        if edge.source == "torcs_lerobot":
            continue
        assert edge.target != "torcs_lerobot", (
            f"{edge.source}:{edge.line} imports the package root: import the module it needs (any import of "
            "torcs_lerobot.* already registers the env)"
        )
        (source_floor, source_part), (target_floor, target_part) = part_of(edge.source), part_of(edge.target)
        if target_part != source_part and target_floor >= source_floor:
            wrong.append(f"{edge.source}:{edge.line} ({source_part}, floor {source_floor}) imports {edge.target} "
                         f"({target_part}, floor {target_floor})")  # fmt: skip
    assert not wrong, "imports against the layers of docs/ARCHITECTURE.md:\n" + "\n".join(wrong)


def test_no_function_level_import_hides_a_cycle():
    """A function may import lazily (an optional dependency, a fast `--help`), but never a module that
    imports its own module back: that is a cycle, hidden."""
    edges = all_imports()
    graph: dict[str, set[str]] = {}
    for edge in edges:
        if not edge.in_function:
            graph.setdefault(edge.source, set()).add(edge.target)

    def reaches(start: str, goal: str) -> bool:
        seen, todo = set(), [start]
        while todo:
            module = todo.pop()
            if module == goal:
                return True
            if module not in seen:
                seen.add(module)
                todo.extend(graph.get(module, ()))
        return False

    hidden = [f"{e.source}:{e.line} -> {e.target}" for e in edges if e.in_function and reaches(e.target, e.source)]
    assert not hidden, "function-level imports that hide a cycle:\n" + "\n".join(hidden)


def test_the_layer_check_catches_an_upward_import(tmp_path):
    """The checker itself: an env module importing training is named as wrong."""
    path = tmp_path / "torcs_env.py"
    path.write_text("def f():\n    from torcs_lerobot.training.buffer import take\n")
    (edge,) = imports_of("torcs_lerobot.envs.torcs_env", path, project_modules())
    assert edge.in_function and edge.target == "torcs_lerobot.training.buffer"
    assert part_of(edge.target)[0] > part_of(edge.source)[0]


DRIVE_WITHOUT_FRAMEWORKS = """
import importlib, sys

class Blocked:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {frameworks!r}:
            raise ImportError(f"{{name}} is blocked: the driving core must not import it")

sys.meta_path.insert(0, Blocked())
for part in {core!r}:
    importlib.import_module(part)

from torcs_lerobot.episodes import judge_episode
from torcs_lerobot.experts import drive_episode, frame_env, make_expert
from torcs_lerobot.tasks import make_scenario

task, seed = "pass_left", 3
env = frame_env(task, observe_image=True, render_mode="rgb_array", episode_steps=60)
scenario = make_scenario(task, seed)
rollout = drive_episode(make_expert("scripted", task), env, scenario, frames=60, seed=seed)
outcome = judge_episode(task, scenario, rollout.views)
assert outcome.success and outcome.behaviour == 1, outcome
assert rollout.info["is_success"] and rollout.info["behaviour"] == 1, rollout.info
assert env.render().shape == (110, 200, 3)
loaded = sorted(m for m in sys.modules if m.split(".")[0] in {frameworks!r})
assert not loaded, loaded
print("judged", outcome.reason)
"""


def test_the_driving_core_drives_a_judged_episode_without_torch_or_lerobot():
    script = DRIVE_WITHOUT_FRAMEWORKS.format(frameworks=FRAMEWORKS, core=DRIVING_CORE)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "judged" in result.stdout
