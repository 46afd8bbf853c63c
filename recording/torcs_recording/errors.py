"""The one error type of the recording tools, importable without the heavy stack (torch, numba, datasets)."""


class RecordError(RuntimeError):
    """Recording cannot go on; the message names the fix (exit code 2 on the command line)."""
