"""NanoVDB (``.nvdb``) grids as ``wp.Volume`` on a device; OpenVDB (``.vdb``) through ``vdb_tool``.

Sparse grids stay sparse and on the device: a :class:`VdbGrid` keeps the ``wp.Volume`` and its
index <-> world transform (``world = index_to_world @ (i, j, k, 1)``, millimetres by our convention;
VDB files carry no unit). Files may hold several named grids (in one or several NanoVDB segments);
pick one by name. OpenVDB files are converted with Debian's ``vdb_tool`` (package libopenvdb-tools).
"""

from __future__ import annotations

import shutil
import struct
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import warp as wp

from wfab.errors import MissingDependencyError, VolumeReadError
from wfab.sampled.volumes.volume_data import VolumeData

wp.config.quiet = True

_FILE_HEADER = struct.Struct("<QIHH")  # magic, version, grid count, codec
_METADATA_SIZE = 176
_MAGICS = (0x304244566F6E614E, 0x324244566F6E614E)  # "NanoVDB0", "NanoVDB2"


@dataclass(frozen=True)
class NvdbEntry:
    """One grid listed in a NanoVDB file header (read without loading the grid)."""

    name: str
    segment: int  # index of the file segment holding the grid
    index_in_segment: int
    index_bounds: tuple[tuple[int, int, int], tuple[int, int, int]]  # inclusive (i, j, k) min, max
    voxel_size: tuple[float, float, float]


@dataclass(frozen=True)
class VdbGrid:
    """A sparse grid on a Warp device with its index <-> world transform.

    Attributes:
        volume: The ``wp.Volume`` (sample it in kernels with ``wp.volume_sample_f`` etc.).
        name: Grid name ("" when unnamed).
        value_type: NanoVDB value type, e.g. ``"float"``, ``"Vec3f"``, ``"int32"``.
        index_to_world: 4x4 float64, ``world_mm = index_to_world @ (i, j, k, 1)``.
        index_bounds: Inclusive active index box ``((i0, j0, k0), (i1, j1, k1))``.
        source: File path.
        grid_names: Names of every grid in the file.
    """

    volume: wp.Volume
    name: str
    value_type: str
    index_to_world: np.ndarray
    index_bounds: tuple[tuple[int, int, int], tuple[int, int, int]]
    source: str
    grid_names: tuple[str, ...]

    def world_to_index_matrix(self) -> np.ndarray:
        """4x4 float64 inverse of :attr:`index_to_world`."""
        return np.linalg.inv(self.index_to_world)

    def world_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned world box (mm) around the active voxels' cells: ``(lower, upper)``."""
        low = np.asarray(self.index_bounds[0], float) - 0.5
        high = np.asarray(self.index_bounds[1], float) + 0.5
        corners = np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1])
                            for z in (low[2], high[2])])
        world = corners @ self.index_to_world[:3, :3].T + self.index_to_world[:3, 3]
        return world.min(axis=0), world.max(axis=0)

    def sample_world(self, points_mm: np.ndarray, linear: bool = True) -> np.ndarray:
        """Sample a float grid at world points ``(n, 3)`` mm (background outside the active set)."""
        if self.value_type not in ("float", "Vec3f"):
            raise VolumeReadError(f"sampling supports float and Vec3f grids, not {self.value_type}",
                                  f"{self.source} grid {self.name!r}", "convert the grid to float")
        points = wp.array(np.asarray(points_mm, np.float32).reshape(-1, 3), dtype=wp.vec3,
                          device=self.volume.device)
        mode = wp.Volume.LINEAR if linear else wp.Volume.CLOSEST
        if self.value_type == "float":
            out = wp.zeros(points.shape[0], dtype=wp.float32, device=self.volume.device)
            wp.launch(_sample_scalar, points.shape[0], [self.volume.id, points, mode, out], device=out.device)
        else:
            out = wp.zeros(points.shape[0], dtype=wp.vec3, device=self.volume.device)
            wp.launch(_sample_vector, points.shape[0], [self.volume.id, points, mode, out], device=out.device)
        return out.numpy()

    def to_volume_data(self, units: str = "") -> VolumeData:
        """Densify the active index box into a :class:`VolumeData` (mind the memory for big grids)."""
        (i0, j0, k0), (i1, j1, k1) = self.index_bounds
        k, j, i = np.meshgrid(np.arange(k0, k1 + 1), np.arange(j0, j1 + 1), np.arange(i0, i1 + 1),
                              indexing="ij")
        ijk = np.stack([i, j, k], axis=-1).reshape(-1, 3).astype(np.float64)
        world = ijk @ self.index_to_world[:3, :3].T + self.index_to_world[:3, 3]
        values = self.sample_world(world, linear=False)
        shape = (k1 - k0 + 1, j1 - j0 + 1, i1 - i0 + 1) + (() if values.ndim == 1 else (3,))
        affine = self.index_to_world.copy()
        affine[:3, 3] = self.index_to_world[:3, :3] @ np.array([i0, j0, k0], float) + affine[:3, 3]
        return VolumeData(values.reshape(shape), affine, name=self.name or "value", units=units,
                          source=self.source, background=self.background())

    def background(self) -> float:
        """The value of inactive voxels (sampled far outside the active box; 0 for vector grids)."""
        if self.value_type != "float":
            return 0.0
        far_index = np.asarray(self.index_bounds[1], float) + 4096.0
        far_world = self.index_to_world[:3, :3] @ far_index + self.index_to_world[:3, 3]
        return float(self.sample_world(far_world[None, :], linear=False)[0])


@wp.kernel(enable_backward=False)
def _sample_scalar(volume: wp.uint64, points: wp.array(dtype=wp.vec3), mode: int,
                   out: wp.array(dtype=wp.float32)):
    tid = wp.tid()
    out[tid] = wp.volume_sample_f(volume, wp.volume_world_to_index(volume, points[tid]), mode)


@wp.kernel(enable_backward=False)
def _sample_vector(volume: wp.uint64, points: wp.array(dtype=wp.vec3), mode: int,
                   out: wp.array(dtype=wp.vec3)):
    tid = wp.tid()
    out[tid] = wp.volume_sample_v(volume, wp.volume_world_to_index(volume, points[tid]), mode)


def _segments(data: bytes, where: str) -> list[tuple[bytes, list[NvdbEntry]]]:
    """Split a NanoVDB file into its segments and list the grids of each (names, bounds)."""
    segments, offset = [], 0
    while offset < len(data):
        if len(data) - offset < _FILE_HEADER.size:
            raise VolumeReadError("NanoVDB file is truncated (partial segment header)", where)
        magic, _version, grid_count, _codec = _FILE_HEADER.unpack_from(data, offset)
        if magic not in _MAGICS:
            raise VolumeReadError("not a NanoVDB file (signature not found)" if offset == 0 else
                                  "NanoVDB segment signature missing (corrupt file)", where,
                                  "pass a .nvdb file, or a .vdb file to read_vdb")
        cursor, payload, entries = offset + _FILE_HEADER.size, 0, []
        for index in range(grid_count):
            if cursor + _METADATA_SIZE > len(data):
                raise VolumeReadError("NanoVDB file is truncated (partial grid metadata)", where)
            file_size = struct.unpack_from("<Q", data, cursor + 8)[0]
            index_box = struct.unpack_from("<6i", data, cursor + 88)
            voxel_size = struct.unpack_from("<3d", data, cursor + 112)
            name_size = struct.unpack_from("<I", data, cursor + 136)[0]
            raw_name = data[cursor + _METADATA_SIZE: cursor + _METADATA_SIZE + name_size]
            entries.append(NvdbEntry(raw_name.split(b"\0")[0].decode("utf-8", "replace"), len(segments),
                                     index, (tuple(index_box[:3]), tuple(index_box[3:])), voxel_size))
            cursor += _METADATA_SIZE + name_size
            payload += file_size
        if cursor + payload > len(data):
            raise VolumeReadError(f"NanoVDB file is truncated ({len(data)} bytes, needs {cursor + payload})",
                                  where, "re-copy or re-export the file")
        segments.append((data[offset: cursor + payload], entries))
        offset = cursor + payload
    return segments


def list_nvdb_grids(path: str | Path) -> list[NvdbEntry]:
    """The grids in a NanoVDB file, read from its headers."""
    return [entry for _, entries in _segments(_read_bytes(Path(path)), str(path)) for entry in entries]


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError as error:
        raise VolumeReadError("file not found", str(path), "check the path") from error
    except OSError as error:
        raise VolumeReadError(f"cannot read file ({error})", str(path)) from error


def _choose(entries: list[NvdbEntry], grid: str | int | None, where: str) -> NvdbEntry:
    names = [entry.name for entry in entries]
    if not entries:
        raise VolumeReadError("file holds no grids", where)
    if grid is None:
        if len(entries) > 1:
            raise VolumeReadError(f"file holds {len(entries)} grids: {names}", where,
                                  "pass grid='<name>' to choose one")
        return entries[0]
    if isinstance(grid, int):
        if not 0 <= grid < len(entries):
            raise VolumeReadError(f"grid index {grid} out of range; grids: {names}", where,
                                  f"pass 0..{len(entries) - 1} or a name")
        return entries[grid]
    matches = [entry for entry in entries if entry.name == grid]
    if len(matches) > 1:
        raise VolumeReadError(f"{len(matches)} grids are named {grid!r}; grids: {names}", where,
                              "pass the grid's position in the list (an int) instead")
    if matches:
        return matches[0]
    raise VolumeReadError(f"no grid named {grid!r}; grids: {names}", where, "pass one of the listed names")


def _index_to_world(volume: wp.Volume) -> np.ndarray:
    info = volume.get_grid_info()
    matrix = np.eye(4)
    matrix[:3, :3] = np.array(info.transform_matrix, dtype=np.float64).reshape(3, 3)
    matrix[:3, 3] = np.array(info.translation, dtype=np.float64)
    return matrix


def read_nvdb(path: str | Path, grid: str | int | None = None, device=None,
              source: str | None = None) -> VdbGrid:
    """Load one grid of a NanoVDB file onto a Warp device.

    Args:
        path: ``.nvdb`` file.
        grid: Grid name (or position in the file); needed when the file holds several grids.
        device: Warp device (default: Warp's default device).
        source: Path to report in errors and on the grid (defaults to ``path``).

    Raises:
        VolumeReadError: Not NanoVDB, truncated, corrupt, or the named grid is absent.
    """
    path = Path(path)
    where = source or str(path)
    segments = _segments(_read_bytes(path), where)
    entry = _choose([e for _, entries in segments for e in entries], grid, where)
    try:
        volume = wp.Volume.load_from_nvdb(segments[entry.segment][0], device=device)
        for _ in range(entry.index_in_segment):
            volume = volume.load_next_grid()
    except (RuntimeError, ValueError, struct.error, AttributeError) as error:
        raise VolumeReadError(f"corrupt NanoVDB grid {entry.name!r} ({error})", where,
                              "re-export the file") from error
    info = volume.get_grid_info()
    return VdbGrid(volume, info.name, info.type_str, _index_to_world(volume), entry.index_bounds, where,
                   tuple(e.name for _, entries in segments for e in entries))


def vdb_tool_path() -> str:
    """Path of OpenVDB's ``vdb_tool`` or a MissingDependencyError naming the Debian package."""
    tool = shutil.which("vdb_tool")
    if tool is None:
        raise MissingDependencyError("reading OpenVDB .vdb files needs the vdb_tool program", "vdb_tool",
                                     "apt-get install libopenvdb-tools (Debian/Ubuntu), or convert the file "
                                     "to .nvdb elsewhere")
    return tool


def convert_vdb_to_nvdb(path: str | Path, out_path: str | Path, timeout_s: float = 600.0) -> Path:
    """Convert an OpenVDB file to NanoVDB with ``vdb_tool -read in.vdb -write out.nvdb``."""
    path, out_path = Path(path), Path(out_path)
    if not path.is_file():
        raise VolumeReadError("file not found", str(path), "check the path")
    command = [vdb_tool_path(), "-quiet", "-read", str(path), "-write", str(out_path)]
    try:
        result = subprocess.run(command, capture_output=True, text=True, timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired as error:
        raise VolumeReadError(f"vdb_tool took over {timeout_s:.0f} s converting", str(path)) from error
    if result.returncode != 0 or not out_path.is_file() or out_path.stat().st_size == 0:
        detail = (result.stderr or result.stdout).strip().splitlines()[-1:] or ["no output"]
        raise VolumeReadError(f"vdb_tool cannot read the OpenVDB file ({detail[0]})", str(path),
                              "check the file is a complete .vdb")
    return out_path


def read_vdb(path: str | Path, grid: str | int | None = None, device=None) -> VdbGrid:
    """Load one grid of an OpenVDB file (converted to NanoVDB by ``vdb_tool``) onto a Warp device.

    Raises:
        MissingDependencyError: ``vdb_tool`` (libopenvdb-tools) is not installed.
        VolumeReadError: Unreadable file or absent grid (the error lists the grid names).
    """
    with tempfile.TemporaryDirectory(prefix="wfab_vdb_") as folder:
        nvdb = convert_vdb_to_nvdb(path, Path(folder) / "grids.nvdb")
        return read_nvdb(nvdb, grid, device, source=str(path))
