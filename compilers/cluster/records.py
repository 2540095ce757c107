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


def carry_path(staging: Path, k0: int) -> Path:
    """Where the state carried out of the task starting at layer ``k0`` goes (chained jobs only)."""
    return records_folder(staging) / f"carry_{k0:07d}.npz"


def _save(path: Path, record: dict) -> Path:
    leaves: dict[str, np.ndarray] = {}
    nones: list[str] = []
    _flatten(record, "", leaves, nones)
    leaves[_NONE] = np.asarray(nones, dtype=str)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.partial.npz")
    np.savez(temporary, **leaves)
    os.replace(temporary, path)
    return path


def save_record(staging: Path, record: dict) -> Path:
    """Write a task's record (nested dicts of arrays, numbers, lists and ``None``); its ``carry`` goes to a file
    of its own first, so a record on disk means its carry is there too (until the next task no longer needs
    it: :func:`drop_carry`)."""
    k0 = int(record["k0"])
    if record.get("carry") is not None:
        _save(carry_path(staging, k0), record["carry"])
    return _save(record_path(staging, k0), {key: value for key, value in record.items() if key != "carry"})


def drop_carry(staging: Path, k0: int) -> None:
    """Remove the carry of the task at ``k0`` once the task above it is recorded (carries are large)."""
    carry_path(staging, k0).unlink(missing_ok=True)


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
            carry = carry_path(staging, k0)
            record["carry"] = load_record(carry) if carry.is_file() else None
            found[k0] = record
    return found


def resumable(done: dict[int, dict], ranges: list[tuple[int, int]], chained: bool) -> dict[int, dict]:
    """The finished tasks a resumed job can keep: all of them, or for a chained job the leading run of z-ranges
    up to the last one whose carried state is still on disk."""
    kept = {k0: record for k0, record in done.items() if (k0, int(record["k1"])) in ranges}
    if not chained:
        return kept
    prefix = []
    for k0, _ in ranges:
        if k0 not in kept:
            break
        prefix.append(k0)
    while prefix and kept[prefix[-1]]["carry"] is None and prefix[-1] != ranges[-1][0]:
        prefix.pop()
    return {k0: kept[k0] for k0 in prefix}
