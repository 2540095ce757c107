"""VDB files from sparse channels: NanoVDB through Warp's volumes, OpenVDB through OpenVDB's own bindings.

NanoVDB: each channel becomes a ``wp.Volume`` allocated on the 8^3 leaves its voxels touch (float or Vec3f grid,
the channel's background elsewhere), filled by a kernel and saved with ``Volume.save_to_nvdb``; the grid name is
written into the saved grid (Warp leaves it empty) and the grids are concatenated as segments of one file, which
NanoVDB readers (and :func:`wfab.sampled.volumes.read_nvdb`) take grid by grid. OpenVDB: :mod:`openvdb_script` run in an
interpreter that imports ``pyopenvdb`` (Debian's python3-openvdb), so active voxels are exactly the channel's.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import warp as wp

from wfab.compilers.vdb.channels import Channel
from wfab.errors import MissingDependencyError, OutputError

FILE_HEADER, METADATA_SIZE, GRID_NAME_OFFSET, GRID_NAME_SIZE = 16, 176, 40, 256
SCRIPT = Path(__file__).with_name("openvdb_script.py")


@wp.kernel(enable_backward=False)
def _store_scalar(volume: wp.uint64, coords: wp.array(dtype=wp.vec3i), values: wp.array(dtype=wp.float32)):
    t = wp.tid()
    c = coords[t]
    wp.volume_store_f(volume, c[0], c[1], c[2], values[t])


@wp.kernel(enable_backward=False)
def _store_vector(volume: wp.uint64, coords: wp.array(dtype=wp.vec3i), values: wp.array(dtype=wp.vec3)):
    t = wp.tid()
    c = coords[t]
    wp.volume_store_v(volume, c[0], c[1], c[2], values[t])


def leaf_origins(coords: np.ndarray) -> np.ndarray:
    """The distinct 8^3 leaves (their first voxel) that ``coords`` (N, 3) touch, through one integer key each."""
    leaves = np.floor_divide(coords.astype(np.int64), 8)
    low = leaves.min(axis=0)
    span = leaves.max(axis=0) - low + 1
    shifted = leaves - low
    keys = np.unique((shifted[:, 0] * span[1] + shifted[:, 1]) * span[2] + shifted[:, 2])
    unpacked = np.stack([keys // (span[1] * span[2]), keys // span[2] % span[1], keys % span[2]], -1)
    return ((unpacked + low) * 8).astype(np.int32)


def nanovdb_volume(channel: Channel, voxel: float, translation, device: str) -> wp.Volume:
    """The channel as a Warp volume (leaves of 8^3 voxels where it has any active voxel)."""
    tiles = leaf_origins(channel.coords) if channel.active else np.zeros((1, 3), np.int32)
    vector = channel.kind == "vec3"
    background = wp.vec3(channel.background, channel.background, channel.background) if vector else \
        float(channel.background)
    volume = wp.Volume.allocate_by_tiles(wp.array(tiles.astype(np.int32), dtype=wp.vec3i, device=device),
                                         voxel_size=float(voxel), bg_value=background,
                                         translation=tuple(float(t) for t in translation), device=device)
    if channel.active:
        coords = wp.array(channel.coords, dtype=wp.vec3i, device=device)
        values = wp.array(channel.values, dtype=wp.vec3 if vector else wp.float32, device=device)
        wp.launch(_store_vector if vector else _store_scalar, dim=channel.active, inputs=[volume.id, coords, values],
                  device=device)
    return volume


def named_segment(data: bytes, name: str) -> bytes:
    """A one-grid NanoVDB file from ``save_to_nvdb`` with its grid named ``name`` (file metadata and grid)."""
    encoded = name.encode("utf-8")
    if len(encoded) >= GRID_NAME_SIZE:
        raise OutputError(f"grid name {name!r} is too long for NanoVDB", name, "use a shorter attribute name")
    old_size = struct.unpack_from("<I", data, FILE_HEADER + 136)[0]
    grid = bytearray(data[FILE_HEADER + METADATA_SIZE + old_size:])
    grid[GRID_NAME_OFFSET:GRID_NAME_OFFSET + GRID_NAME_SIZE] = encoded.ljust(GRID_NAME_SIZE, b"\0")
    metadata = bytearray(data[FILE_HEADER:FILE_HEADER + METADATA_SIZE])
    struct.pack_into("<I", metadata, 136, len(encoded) + 1)
    return data[:FILE_HEADER] + bytes(metadata) + encoded + b"\0" + bytes(grid)


def write_nvdb(path: Path, channels: list[Channel], voxel: float, translation, device: str) -> None:
    """Every channel as one segment of ``path``."""
    with tempfile.TemporaryDirectory(prefix="wfab_nvdb_") as folder:
        segments = []
        for index, channel in enumerate(channels):
            single = Path(folder) / f"{index}.nvdb"
            nanovdb_volume(channel, voxel, translation, device).save_to_nvdb(str(single))
            segments.append(named_segment(single.read_bytes(), channel.name))
    path.write_bytes(b"".join(segments))


def openvdb_python() -> str:
    """An interpreter that imports ``pyopenvdb`` with a numpy it was built for ($WFAB_OPENVDB_PYTHON first)."""
    candidates = [os.environ.get("WFAB_OPENVDB_PYTHON"), "/usr/bin/python3", shutil.which("python3")]
    for candidate in filter(None, candidates):
        probe = subprocess.run([candidate, "-c", "import numpy, pyopenvdb"], capture_output=True, check=False,
                               env={"PATH": "/usr/bin:/bin"}) if Path(candidate).exists() else None
        if probe is not None and probe.returncode == 0:
            return candidate
    raise MissingDependencyError("writing OpenVDB .vdb files needs OpenVDB's Python bindings (pyopenvdb)",
                                 "pyopenvdb", "apt-get install python3-openvdb (Debian/Ubuntu), set "
                                 "WFAB_OPENVDB_PYTHON to a Python that imports pyopenvdb, or use --formats nvdb")


def write_vdb(path: Path, channels: list[Channel], voxel: float, translation, sources: dict[str, str],
              python: str | None = None) -> None:
    """Every channel as a named grid of one OpenVDB file (exact active voxels, grid classes, units)."""
    python = python or openvdb_python()
    with tempfile.TemporaryDirectory(prefix="wfab_vdb_") as folder:
        entries = []
        for index, channel in enumerate(channels):
            npz = Path(folder) / f"{index}.npz"
            np.savez(npz, coords=channel.coords, values=channel.values)
            entries.append({"name": channel.name, "kind": channel.kind, "units": channel.units,
                            "background": channel.background, "npz": str(npz),
                            "source": sources.get(channel.name, "")})
        job = Path(folder) / "job.json"
        job.write_text(json.dumps({"voxel": voxel, "translation": list(translation), "channels": entries,
                                   "out": str(path)}))
        result = subprocess.run([python, str(SCRIPT), str(job)], capture_output=True, text=True, check=False,
                                env={"PATH": "/usr/bin:/bin"})
    if result.returncode != 0 or not path.is_file():
        detail = (result.stderr or result.stdout).strip().splitlines()[-1:] or ["no output"]
        raise OutputError(f"OpenVDB writer failed: {detail[0]}", str(path), "check python3-openvdb is installed")
