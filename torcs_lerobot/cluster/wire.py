"""What crosses between the driver and Ray workers: tensors as safetensors bytes, the rest as JSON text.

Ray carries these bytes and strings as they are, so nothing of ours is pickled between machines; a
policy folder travels as its files (config and processor JSON, weights in safetensors).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from safetensors.numpy import load as load_arrays
from safetensors.numpy import save as save_arrays

WIRE_SUFFIXES = (".json", ".safetensors")


def arrays_to_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    return save_arrays({key: np.ascontiguousarray(value) for key, value in arrays.items()})


def arrays_from_bytes(data: bytes) -> dict[str, np.ndarray]:
    return load_arrays(data)


def folder_files(folder: Path) -> dict[str, bytes]:
    """The files of a saved policy folder by name; anything but JSON and safetensors is refused."""
    files = {}
    for path in sorted(Path(folder).iterdir()):
        if path.is_file():
            if path.suffix not in WIRE_SUFFIXES:
                raise ValueError(f"{path}: only {' and '.join(WIRE_SUFFIXES)} files are sent to Ray workers")
            files[path.name] = path.read_bytes()
    return files


def write_folder(files: dict[str, bytes]) -> Path:
    """The files of `folder_files` written to a fresh temporary folder on this node."""
    folder = Path(tempfile.mkdtemp(prefix="torcs-policy-"))
    for name, data in files.items():
        if Path(name).name != name or Path(name).suffix not in WIRE_SUFFIXES:
            raise ValueError(f"refusing policy file {name!r} from the driver")
        (folder / name).write_bytes(data)
    return folder
