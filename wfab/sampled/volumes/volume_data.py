"""Sampled volumes on regular grids: the data, and where each voxel sits in world millimetres.

Axis convention (every reader follows it): ``data[k, j, i]`` is the voxel with index ``i`` along x,
``j`` along y and ``k`` along z, so ``data`` has shape ``(nz, ny, nx)`` for scalars or
``(nz, ny, nx, c)`` for vector grids. ``affine @ (i, j, k, 1)`` is that voxel centre in world
millimetres; the affine may rotate or shear (DICOM, NIfTI), it is not limited to scale + offset.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wfab.errors import VolumeReadError


@dataclass(frozen=True)
class VolumeData:
    """A sampled field on a regular grid, in world millimetres.

    Attributes:
        data: float32 array ``(nz, ny, nx)`` or ``(nz, ny, nx, c)``.
        affine: 4x4 float64 mapping voxel index ``(i=x, j=y, k=z, 1)`` to world millimetres.
        name: Attribute or grid name (e.g. ``"radiodensity"``, ``"density"``).
        units: Units of the values (e.g. ``"HU"``, ``"Gy"``, ``"mm"``); "" when unknown.
        source: Path the data came from ("" for in-memory arrays).
        background: Value outside the grid.
        metadata: Reader-specific extras (modality, series id, ...), informational only.
    """

    data: np.ndarray
    affine: np.ndarray
    name: str = "value"
    units: str = ""
    source: str = ""
    background: float = 0.0
    metadata: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        data = np.ascontiguousarray(self.data, dtype=np.float32)
        affine = np.asarray(self.affine, dtype=np.float64)
        where = self.source or self.name
        if data.ndim not in (3, 4) or min(data.shape[:3]) < 1:
            raise VolumeReadError(
                f"volume data must have shape (nz, ny, nx) or (nz, ny, nx, c), got {data.shape}",
                where,
                "add a leading axis for a single slice: data[np.newaxis]",
            )
        if affine.shape != (4, 4) or not np.all(np.isfinite(affine)):
            raise VolumeReadError(f"affine must be a finite 4x4 matrix, got shape {affine.shape}", where)
        if abs(np.linalg.det(affine[:3, :3])) < 1e-12:
            raise VolumeReadError("affine is singular (zero voxel size or degenerate axes)", where,
                                  "check the voxel spacing")
        object.__setattr__(self, "data", data)
        object.__setattr__(self, "affine", affine)

    @property
    def shape_zyx(self) -> tuple[int, int, int]:
        """Grid size as ``(nz, ny, nx)``."""
        return tuple(int(n) for n in self.data.shape[:3])

    @property
    def channels(self) -> int:
        """Number of components per voxel (1 for scalar grids)."""
        return 1 if self.data.ndim == 3 else int(self.data.shape[3])

    @property
    def spacing_xyz(self) -> np.ndarray:
        """Voxel edge lengths in millimetres along the i, j, k axes."""
        return np.linalg.norm(self.affine[:3, :3], axis=0)

    def index_corners(self) -> np.ndarray:
        """The 8 extreme voxel-centre indices ``(i, j, k)`` of the grid, shape (8, 3)."""
        nz, ny, nx = self.shape_zyx
        return np.array([[i, j, k] for k in (0, nz - 1) for j in (0, ny - 1) for i in (0, nx - 1)], float)

    def index_to_world(self, ijk: np.ndarray) -> np.ndarray:
        """Map voxel indices ``(..., 3)`` in (i, j, k) order to world millimetres ``(..., 3)``."""
        ijk = np.asarray(ijk, dtype=np.float64)
        return ijk @ self.affine[:3, :3].T + self.affine[:3, 3]

    def world_to_index(self, xyz: np.ndarray) -> np.ndarray:
        """Map world millimetres ``(..., 3)`` to fractional voxel indices (i, j, k)."""
        inverse = self.world_to_index_matrix()
        return np.asarray(xyz, dtype=np.float64) @ inverse[:3, :3].T + inverse[:3, 3]

    def world_to_index_matrix(self) -> np.ndarray:
        """The 4x4 inverse of :attr:`affine`: world millimetres to fractional voxel index."""
        return np.linalg.inv(self.affine)

    def world_bounds(self, include_voxel_extent: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned world box (mm) enclosing the grid.

        Args:
            include_voxel_extent: Bound the voxel cells (centres +- half a voxel) rather than the centres.

        Returns:
            ``(lower, upper)``, each a float64 array ``(3,)`` of x, y, z millimetres.
        """
        corners = self.index_corners()
        if include_voxel_extent:
            half = np.array([[dx, dy, dz] for dz in (-.5, .5) for dy in (-.5, .5) for dx in (-.5, .5)])
            corners = (corners[:, None, :] + half[None, :, :]).reshape(-1, 3)
        world = self.index_to_world(corners)
        return world.min(axis=0), world.max(axis=0)

    def with_data(self, data: np.ndarray, **changes) -> VolumeData:
        """A copy on the same grid with new values (and optionally other fields changed)."""
        fields = dict(affine=self.affine, name=self.name, units=self.units, source=self.source,
                      background=self.background, metadata=dict(self.metadata))
        fields.update(changes)
        return VolumeData(data=data, **fields)


def affine_from_spacing(spacing_xyz, origin_xyz=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Axis-aligned affine: voxel (0, 0, 0) at ``origin_xyz`` mm, steps ``spacing_xyz`` mm."""
    spacing = np.broadcast_to(np.asarray(spacing_xyz, dtype=np.float64), (3,))
    if np.any(spacing <= 0) or not np.all(np.isfinite(spacing)):
        raise VolumeReadError(f"voxel spacing must be positive millimetres, got {tuple(spacing)}", "spacing",
                              "pass spacing=(dx, dy, dz) in mm")
    affine = np.diag([*spacing, 1.0])
    affine[:3, 3] = np.asarray(origin_xyz, dtype=np.float64)
    return affine


def volume_from_array(array: np.ndarray, spacing_xyz=1.0, origin_xyz=(0.0, 0.0, 0.0), *,
                      name: str = "value", units: str = "", background: float = 0.0,
                      source: str = "") -> VolumeData:
    """Wrap an in-memory array ``(nz, ny, nx[, c])`` on an axis-aligned grid.

    Args:
        array: Values, indexed ``[k, j, i]`` (z, y, x).
        spacing_xyz: Voxel size in mm, one number or ``(dx, dy, dz)``.
        origin_xyz: World position (mm) of the centre of voxel (0, 0, 0).
        name: Attribute name.
        units: Units of the values.
        background: Value outside the grid.
        source: Where the array came from.
    """
    array = np.asarray(array)
    if not (np.issubdtype(array.dtype, np.number) or array.dtype == bool):
        raise VolumeReadError(f"volume values must be numeric, got dtype {array.dtype}", source or name)
    return VolumeData(array.astype(np.float32), affine_from_spacing(spacing_xyz, origin_xyz), name=name,
                      units=units, source=source, background=background)


def read_npy(path, spacing_xyz=1.0, origin_xyz=(0.0, 0.0, 0.0), **kwargs) -> VolumeData:
    """Read a ``.npy`` array ``(nz, ny, nx[, c])`` as a volume (pickles are refused).

    Args:
        path: The ``.npy`` file.
        spacing_xyz: Voxel size in mm, one number or ``(dx, dy, dz)``.
        origin_xyz: World position (mm) of the centre of voxel (0, 0, 0).
        **kwargs: ``name``, ``units``, ``background`` as for :func:`volume_from_array`.
    """
    path = Path(path)
    try:
        array = np.load(path, allow_pickle=False, mmap_mode="r")
    except FileNotFoundError as error:
        raise VolumeReadError("file not found", str(path), "check the path") from error
    except Exception as error:  # numpy's header parser raises ValueError, SyntaxError, TokenError, ...
        raise VolumeReadError(f"not a readable .npy array ({type(error).__name__}: {error})", str(path),
                              "save it with numpy.save(path, array)") from error
    return volume_from_array(np.asarray(array), spacing_xyz, origin_xyz, source=str(path), **kwargs)
