"""Record 4 pass-left demonstrations with the scripted expert (same as `torcs-record`).

python examples/record_dataset.py outputs/datasets/pass_left
"""

import sys

from torcs_recording.cli import main

root = sys.argv[1] if len(sys.argv) > 1 else "outputs/datasets/pass_left"
sys.exit(main(["--task", "pass_left", "--episodes", "4", "--root", root, "--repo-id", "local/pass_left"]))
