"""torcs-record's bad inputs: one clear line naming the fix, exit code 2, nothing lost."""

from __future__ import annotations

import pytest
from _hub_fixtures import run_cli, run_python, tree_bytes, write_tiny_dataset
from _scr_fixtures import free_udp_port


@pytest.fixture
def record(capsys):
    """Run torcs-record's main in this process; returns its one error line (exit code 2 asserted)."""
    from torcs_recording.cli import main

    def run(*args) -> str:
        code = main([str(arg) for arg in args])
        stderr = capsys.readouterr().err
        assert code == 2, stderr[-2000:]
        lines = [line for line in stderr.replace("\r", "\n").splitlines() if line.strip()]
        assert lines and lines[-1].startswith("torcs-record: error: "), stderr[-2000:]
        assert [line for line in lines if "error" in line.lower()] == lines[-1:]  # the rest is the progress bar
        return lines[-1]

    return run


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (("--task", "pass_middle"), "unknown --task 'pass_middle': choose one of pass_left"),
        (("--task", "pass_left", "--image-size", "110by200"), "write HEIGHTxWIDTH, e.g. 110x200"),
        (("--task", "pass_left", "--image-size", "111x200"), "must be even"),
        (("--task", "pass_left", "--fps", "7"), "bad --fps 7"),
        (("--task", "pass_left", "--frames", "0"), "bad --frames 0"),
        (("--task", "pass_left", "--repo-id", "no slash"), "bad --repo-id"),
    ],
)
def test_bad_arguments(record, tmp_path, args, expected):
    line = record(*args, "--root", tmp_path / "ds")
    assert expected in line
    assert not (tmp_path / "ds").exists()


def test_existing_root_without_resume_is_left_untouched(record, tmp_path):
    root = write_tiny_dataset(tmp_path / "ds")
    before = tree_bytes(root)
    line = record("--task", "pass_left", "--root", root)
    assert "already exists: pass --resume" in line
    assert tree_bytes(root) == before


@pytest.mark.parametrize(
    ("option", "value", "recorded"),
    [
        ("--task", "turn_inside", "pass_left"),
        ("--backend", "scr", "embedded"),
        ("--expert", "keyboard", "scripted"),
        ("--frames", "40", "60"),
        ("--fps", "5", "10"),
        ("--image-size", "64x96", "32x48"),
    ],
)
def test_resume_refuses_any_other_setting(record, tmp_path, option, value, recorded):
    from torcs_recording.store import read_recording_info, write_recording_info

    root = write_tiny_dataset(tmp_path / "ds")
    write_recording_info(
        root,
        read_recording_info(root)
        | {"backend": "embedded", "expert": "scripted", "frames": 60, "fps": 10, "image_size": [32, 48]},
    )
    before = tree_bytes(root)
    args = {"--task": "pass_left", option: value}
    line = record(*[item for pair in args.items() for item in pair], "--root", root, "--resume")
    assert f"was recorded with {option} {recorded}, not {value}: pass {option} {recorded}" in line
    assert tree_bytes(root) == before


def test_unwritable_or_invalid_root_is_one_line_before_any_backend(record, tmp_path):
    (tmp_path / "a_file").write_text("")
    line = record("--task", "pass_left", "--root", tmp_path / "a_file" / "ds")
    assert "is a file, not a folder: choose another --root" in line
    line = record("--task", "pass_left", "--root", tmp_path / "a_file")
    assert "is a file: give a folder" in line
    line = record("--task", "pass_left", "--root", "/proc/torcs_dataset")
    assert "cannot write in /proc" in line and "choose a --root in a folder you can write" in line


def test_help_and_argument_errors_load_nothing_heavy():
    # --help and argparse's own errors answer before torch, numpy or the simulator are imported.
    code = (
        "import sys\n"
        "from torcs_recording.cli import build_parser\n"
        "build_parser().format_help()\n"
        "build_parser().parse_args(['--task', 'pass_left', '--episodes', '3'])\n"
        "print(sorted({'torch', 'numpy', 'numba', 'lerobot', 'torcs_lerobot'} & set(sys.modules)))\n"
    )
    result = run_python(code)
    assert result.returncode == 0 and result.stdout.strip() == "[]", result.stdout + result.stderr[-2000:]
    result = run_cli("cli", "--episodes", "x")
    assert result.returncode == 2 and "argument --episodes: invalid int value: 'x'" in result.stderr


def test_unreachable_scr_server(record, tmp_path):
    port = free_udp_port()
    line = record("--task", "pass_left", "--backend", "scr", "--port", port, "--root", tmp_path / "ds")
    assert f"127.0.0.1:{port}" in line and "torcs-scr-server" in line
    assert not (tmp_path / "ds").exists()


def test_an_expert_that_always_fails_stops_with_a_hint_and_leaves_nothing(record, tmp_path):
    # One second of a standing start never covers a lap's minimum distance.
    line = record("--task", "lap", "--frames", "10", "--image-size", "32x48", "--root", tmp_path / "ds")
    assert "failed 10 episodes in a row" in line and "covered" in line
    assert not (tmp_path / "ds").exists()
