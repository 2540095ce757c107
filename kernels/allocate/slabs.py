"""The slab protocol shared by every allocator: input checks, device transfer, the output label array.

Axis conventions (all arrays): ``fractions[z, y, x, m]`` float32, ``inside[z, y, x]`` uint8 and
``labels[z, y, x]`` uint8, z the build (layer) axis; ``z0`` is the global index of a slab's first
layer and ``grid_shape = (NZ, NY, NX)`` the full grid. Label 0 means outside/empty, ``m + 1`` material m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from wfab.errors import DesignError, PlanError
from wfab.kernels.allocate.hashing import MAX_MATERIALS

ROW_SUM_TOLERANCE = 1e-3
"""How far a row of fractions inside the body may sum away from 1."""

ArrayLike = np.ndarray | wp.array


@wp.kernel(enable_backward=False)
def _count_bad_fractions(
    fractions: wp.array4d(dtype=wp.float32),
    inside: wp.array3d(dtype=wp.uint8),
    tolerance: wp.float32,
    bad_count: wp.array(dtype=wp.int32),
):
    """Counts inside voxels whose fractions are non-finite, negative or do not sum to 1."""
    z, y, x = wp.tid()
    if inside[z, y, x] == wp.uint8(0):
        return
    total = wp.float32(0.0)
    bad = wp.int32(0)
    for m in range(fractions.shape[3]):
        value = fractions[z, y, x, m]
        if not wp.isfinite(value) or value < 0.0:
            bad = 1
        total = total + value
    if wp.abs(total - 1.0) > tolerance:
        bad = 1
    if bad == 1:
        wp.atomic_add(bad_count, 0, 1)


@dataclass(frozen=True)
class Slab:
    """One slab on the allocator's device, checked against the grid."""

    fractions: wp.array
    inside: wp.array
    z0: int

    @property
    def shape(self) -> tuple[int, int, int]:
        """(nz, ny, nx) of the slab."""
        return tuple(self.inside.shape)


def check_materials(n_materials: int, where: str) -> None:
    """Raises PlanError unless 1 <= n_materials <= MAX_MATERIALS."""
    if not isinstance(n_materials, (int, np.integer)) or not 1 <= n_materials <= MAX_MATERIALS:
        raise PlanError(
            f"n_materials must be an integer in 1..{MAX_MATERIALS}, got {n_materials!r}",
            where,
            f"inkjet allocation handles at most {MAX_MATERIALS} materials; merge or drop some",
        )


def check_grid_shape(grid_shape: tuple[int, int, int], where: str) -> tuple[int, int, int]:
    """Returns the grid shape as ints; raises PlanError unless it has three positive sizes < 2^31."""
    shape = tuple(int(n) for n in grid_shape)
    if len(shape) != 3 or any(n < 1 or n >= 2**31 for n in shape):
        raise PlanError(f"grid_shape must be (NZ, NY, NX) positive and < 2^31, got {grid_shape!r}", where,
                        "pass the full voxel grid shape, z first")
    return shape


def _to_device(array: ArrayLike, dtype, ndim: int, name: str, where: str, device) -> wp.array:
    """Returns ``array`` as a Warp array of ``dtype`` on ``device`` (numpy input: copied once, none on the CPU)."""
    if isinstance(array, wp.array):
        if array.dtype != dtype or array.ndim != ndim:
            raise PlanError(f"{name} must be a {ndim}-D wp.array of {dtype.__name__}, got {array.ndim}-D "
                            f"of {getattr(array.dtype, '__name__', array.dtype)}", where,
                            f"convert {name} before allocating")
        return array if array.device == device else array.to(device)
    host = np.asarray(array)
    if host.ndim != ndim:
        raise PlanError(f"{name} must have {ndim} dimensions, got shape {host.shape}", where,
                        "fractions are (nz, ny, nx, k), inside is (nz, ny, nx)")
    numpy_dtype = np.float32 if dtype == wp.float32 else np.uint8
    if dtype == wp.float32 and not np.issubdtype(host.dtype, np.floating):
        raise PlanError(f"{name} must hold floats, got {host.dtype}", where,
                        "pass volume fractions in [0, 1]")
    host = np.ascontiguousarray(host, dtype=numpy_dtype)
    # on the CPU the kernels read the caller's array in place (allocators never write their inputs)
    return wp.array(host, dtype=dtype, device=device, copy=not device.is_cpu)


def prepare_slab(fractions: ArrayLike, inside: ArrayLike, z0: int, grid_shape: tuple[int, int, int],
                 n_materials: int, device, where: str, validate: bool = True) -> Slab:
    """Checks a slab against the grid and moves it to ``device``.

    Raises:
        PlanError: wrong dimensions, dtypes, shapes, material count or z range.
        DesignError: inside voxels with NaN/inf/negative fractions or rows not summing to 1.
    """
    fractions_d = _to_device(fractions, wp.float32, 4, "fractions", where, device)
    inside_d = _to_device(inside, wp.uint8, 3, "inside", where, device)
    nz, ny, nx, k = fractions_d.shape
    if k != n_materials:
        check_materials(k, where)
        raise PlanError(f"fractions has {k} materials, the allocator was built for {n_materials}", where,
                        "make the allocator with n_materials equal to fractions.shape[3]")
    if tuple(inside_d.shape) != (nz, ny, nx):
        raise PlanError(f"inside has shape {tuple(inside_d.shape)}, fractions {(nz, ny, nx)} (+k)", where,
                        "both cover the same slab voxels, z first")
    if (ny, nx) != tuple(grid_shape[1:]) or not 0 <= int(z0) <= grid_shape[0] - nz:
        raise PlanError(f"slab of {nz} layers {(ny, nx)} at z0={z0} does not fit grid {tuple(grid_shape)}",
                        where, "slabs span whole layers of the grid and stay inside it")
    if validate:
        _check_fraction_values(fractions_d, inside_d, int(z0), where)
    return Slab(fractions_d, inside_d, int(z0))


def _check_fraction_values(fractions: wp.array, inside: wp.array, z0: int, where: str) -> None:
    """Raises DesignError when inside voxels hold unusable fractions (checked on the device)."""
    bad_count = wp.zeros(1, dtype=wp.int32, device=fractions.device)
    wp.launch(_count_bad_fractions, dim=inside.shape, device=fractions.device,
              inputs=[fractions, inside, ROW_SUM_TOLERANCE, bad_count])
    count = int(bad_count.numpy()[0])
    if count:
        z, y, x = _first_bad_voxel(fractions.numpy(), inside.numpy())
        raise DesignError(
            f"{count} voxels inside the body have NaN, infinite, negative fractions or rows not summing to 1 "
            f"(tolerance {ROW_SUM_TOLERANCE})", f"{where}: first at voxel z={z0 + z}, y={y}, x={x}",
            "clamp and renormalise the volume_fractions field inside the body",
        )


def _first_bad_voxel(fractions: np.ndarray, inside: np.ndarray) -> tuple[int, int, int]:
    """The (z, y, x) of the first bad inside voxel, for error messages."""
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(fractions).all(-1) | (fractions < 0).any(-1)
        bad |= ~(np.abs(fractions.sum(-1, dtype=np.float64) - 1.0) <= ROW_SUM_TOLERANCE)
    z, y, x = np.argwhere(bad & (inside != 0))[0]
    return int(z), int(y), int(x)


class Allocator:
    """Base class: turns slabs of volume fractions into one material label per voxel.

    Args:
        grid_shape: Full grid (NZ, NY, NX), z the layer axis.
        n_materials: Number of materials k (1..8).
        seed: uint32 seed; results are a function of (seed, global voxel, fractions) only.
        device: Warp device the kernels run on ("cpu", "cuda:0", ...); None for Warp's default.
        validate: Check fraction values on every slab (one extra pass over the slab).
    """

    method = ""

    def __init__(self, grid_shape: tuple[int, int, int], n_materials: int, seed: int = 0, device=None,
                 validate: bool = True):
        self.where = f"allocate[{self.method}]"
        check_materials(n_materials, self.where)
        self.grid_shape = check_grid_shape(grid_shape, self.where)
        self.n_materials = int(n_materials)
        self.seed = int(seed) & 0xFFFFFFFF
        self.device = wp.get_device(device)
        self.validate = validate

    def allocate(self, fractions: ArrayLike, inside: ArrayLike, z0: int, out: wp.array | None = None):
        """Labels one slab.

        Args:
            fractions: (nz, ny, nx, k) float32 volume fractions (numpy or wp.array).
            inside: (nz, ny, nx) uint8, 1 where the voxel lies in the body.
            z0: Global index of the slab's first layer.
            out: Optional (nz, ny, nx) uint8 wp.array on the allocator's device to write into.

        Returns:
            ``out`` when given (labels stay on the device), else the labels as a numpy array.
        """
        slab = prepare_slab(fractions, inside, z0, self.grid_shape, self.n_materials, self.device,
                            self.where, self.validate)
        labels = self._output(out, slab.shape)
        self._label(slab, labels)
        return out if out is not None else labels.numpy()

    def _output(self, out: wp.array | None, shape: tuple[int, int, int]) -> wp.array:
        """Returns ``out`` after checking it, or a fresh label array."""
        if out is None:
            return wp.zeros(shape, dtype=wp.uint8, device=self.device)
        if not isinstance(out, wp.array) or out.dtype != wp.uint8 or tuple(out.shape) != shape:
            raise PlanError(f"out must be a wp.array of uint8 with shape {shape}", self.where,
                            "pass None to get numpy labels back")
        if out.device != self.device:
            raise PlanError(f"out lives on {out.device}, the allocator on {self.device}", self.where,
                            "allocate out on the allocator's device")
        return out

    def _label(self, slab: Slab, labels: wp.array) -> None:
        """Writes the labels of ``slab`` into ``labels`` (implemented by each method)."""
        raise NotImplementedError
