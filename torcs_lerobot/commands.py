"""The one shape of our draccus command lines (`torcs-train`, `torcs-eval`).

Each command is a function wrapped by LeRobot's `parser.wrap()` (so `--config_path`, `--policy.path`
and the plugin discovery behave as in `lerobot-train`); `run_command` is the `main()` around it: our
INFO log lines, the third-party policy plugins registered, and bad input as one line that names it
and the fix instead of a traceback.
"""

import logging
import sys
from collections.abc import Callable
from pathlib import Path

from lerobot.utils.import_utils import register_third_party_plugins


def run_command(command: Callable[[], object]) -> None:
    """Run a `parser.wrap()`ed command as a console script: a ValueError exits with `prog: error: ...`."""
    # force: importing lerobot already gave the root logger a WARNING handler, which hid our INFO lines
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s", force=True)
    register_third_party_plugins()  # our policy types register themselves on import
    try:
        command()
    except ValueError as error:  # bad input: one line naming it and the fix, no traceback
        raise SystemExit(f"{Path(sys.argv[0]).name}: error: {error}") from None
