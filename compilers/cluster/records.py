"""Per-task records of a cluster compile, kept in the staging folder until the output is complete.

A task writes its record after its slices are in place, atomically (temporary name, then rename), so a
record on disk means the task's slices are there: ``--resume`` skips those tasks (after checking the slice
sizes the record lists) and takes their partial sums and carried state from the record. Records are
``.npz`` files of plain arrays (no pickles): nested dicts are flattened to ``a/b`` keys and ``None`` values
are listed under ``__none__``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

RECORDS_FOLDER = ".wfab-tasks"
_NONE = "__none__"


def records_folder(staging: Path) -> Path:
    """The folder of task records (and task work folders) inside a staging folder."""
    return Path(staging) / RECORDS_FOLDER


def record_path(staging: Path, k0: int) -> Path:
    """Where the record of the task starting at layer ``k0`` goes."""
    return records_folder(staging) / f"task_{k0:07d}.npz"


def _flatten(value, prefix: str, leaves: dict, nones: list) -> None:
    if isinstance(value, dict):
        for key, item in value.items():
            _flatten(item, f"{prefix}{key}/", leaves, nones)
    elif value is None:
        nones.append(prefix[:-1])
    else:
        leaves[prefix[:-1]] = np.asarray(value)


def save_record(staging: Path, record: dict) -> Path:
    """Write ``record`` (nested dicts of arrays, numbers, lists and ``None``) as the task's record."""
    leaves: dict[str, np.ndarray] = {}
    nones: list[str] = []
    _flatten(record, "", leaves, nones)
    leaves[_NONE] = np.asarray(nones, dtype=str)
    path = record_path(staging, int(record["k0"]))
    temporary = path.with_name(f".{path.name}.{os.getpid()}.partial.npz")
    np.savez(temporary, **leaves)
    os.replace(temporary, path)
    return path


def load_record(path: Path) -> dict:
    """A record written by :func:`save_record` (arrays; 0-d arrays for numbers)."""
    with np.load(path, allow_pickle=False) as stored:
        flat = {key: stored[key] for key in stored.files}
    record: dict = {}
    nones = [str(key) for key in flat.pop(_NONE)]
    for key, value in [*flat.items(), *((key, None) for key in nones)]:
        *parents, leaf = key.split("/")
        node = record
        for parent in parents:
            node = node.setdefault(parent, {})
        node[leaf] = value
    return record


def finished_records(staging: Path, prefix: str, digits: int) -> dict[int, dict]:
    """Records of the tasks whose slices are all in place (sizes as recorded), by first layer."""
    found: dict[int, dict] = {}
    for path in sorted(records_folder(staging).glob("task_*.npz")):
        try:
            record = load_record(path)
        except (OSError, ValueError, KeyError):
            continue
        k0 = int(record["k0"])
        sizes = [int(size) for size in record["slice_bytes"]]
        names = [Path(staging) / f"{prefix}{k0 + i:0{digits}d}.png" for i in range(len(sizes))]
        if all(name.is_file() and name.stat().st_size == size for name, size in zip(names, sizes, strict=True)):
            found[k0] = record
    return found
