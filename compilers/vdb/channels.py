"""The design sampled into sparse channels, one per output grid: the SDF over the body and a narrow band, and each
attribute inside the body and over the same band, extended with the nearest inside value (scalars as float grids,
``vec3`` as vector grids, colours as an RGB vector grid and an alpha float grid, fractions as one float grid per
material).

Index ``(i, j, k)`` of every channel is voxel ``(i, j, k)`` of the sampling grid, whose centre is at
``origin + (i + 0.5, j + 0.5, k + 0.5) * voxel`` mm (the grid transform's translation is that of voxel 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wfab.design.attributes import parse_key
from wfab.kernels.grid import Grid
from wfab.kernels.sampling import attribute_requests, sample_grid


@dataclass
class Channel:
    """One output grid: name, kind (``level_set``, ``scalar`` or ``vec3``), units, background, and its active
    voxels' index coordinates (N, 3) int32 with their values (N,) or (N, 3) float32."""

    name: str
    kind: str
    units: str
    background: float
    coords: list[np.ndarray] = field(default_factory=list)
    values: list[np.ndarray] = field(default_factory=list)

    def finish(self) -> None:
        width = (3,) if self.kind == "vec3" else ()
        self.coords = np.concatenate(self.coords) if self.coords else np.zeros((0, 3), np.int32)
        self.values = np.concatenate(self.values) if self.values else np.zeros((0, *width), np.float32)

    @property
    def active(self) -> int:
        return len(self.coords)


def _channels_of(request, units: str) -> list[tuple[str, str, slice | int]]:
    """(grid name, kind, component selection) for one attribute request."""
    if request.type == "fractions":
        return [(f"{request.name}_{m}", "scalar", i) for i, m in enumerate(request.materials)]
    if request.type == "rgba":
        return [(f"{request.name}_rgb", "vec3", slice(0, 3)), (f"{request.name}_alpha", "scalar", 3)]
    if request.type == "vec3":
        return [(request.name, "vec3", slice(0, 3))]
    return [(request.name, "scalar", slice(None))]


def sample_channels(design, grid: Grid, names: list[str], band_mm: float, device: str, workers: int | None,
                    progress=None) -> list[Channel]:
    """Walk ``grid`` slab by slab, keeping the SDF where it is below ``band_mm`` and attributes inside (then
    extended over the band)."""
    from wfab.design.attributes import lookup

    requests = attribute_requests(design, names) if names else []
    sdf = Channel("sdf", "level_set", "mm", float(band_mm))
    plan = []
    for request in requests:
        spec = lookup(parse_key(request.name)[0])
        for grid_name, kind, part in _channels_of(request, spec.units if spec else ""):
            plan.append((request.name, Channel(grid_name, kind, spec.units if spec else "", 0.0), part))
    for slab in sample_grid(design, grid, [r.name for r in requests], device=device, workers=workers,
                            progress=progress):
        near = slab.sdf < band_mm
        sdf.coords.append(_coords(near, slab.z0))
        sdf.values.append(slab.sdf[near].astype(np.float32))
        for name, channel, part in plan:
            keep = (slab.sdf <= 0.0) & slab.defined[name]
            values = slab.values[name][keep]
            channel.coords.append(_coords(keep, slab.z0))
            channel.values.append(np.asarray(values if values.ndim == 1 else values[:, part], np.float32))
    channels = [sdf] + [channel for _, channel, _ in plan]
    for channel in channels:
        channel.finish()
    outside, previous = sdf.coords[sdf.values > 0.0], None
    for channel in channels[1:]:
        previous = extend_into_band(outside, channel, previous)
    return channels


def extend_into_band(outside: np.ndarray, channel: Channel, previous=None):
    """Give ``channel`` the SDF's band outside the body (``outside`` coords), each voxel the value of the nearest
    voxel inside, so trilinear sampling near the surface (a renderer's, or ``wf.volume``'s) never blends with the
    background. ``previous`` (the last call's result) is reused when the channel's voxels are the same."""
    from scipy.spatial import cKDTree

    if not channel.active or not len(outside):
        return previous
    inside = channel.coords
    if previous is not None and np.array_equal(previous[0], inside):
        nearest = previous[1]
    else:
        nearest = cKDTree(inside).query(outside, workers=-1)[1]
    channel.coords = np.concatenate([inside, outside])
    channel.values = np.concatenate([channel.values, channel.values[nearest]])
    return inside, nearest


def _coords(mask: np.ndarray, z0: int) -> np.ndarray:
    k, j, i = np.nonzero(mask)
    return np.stack([i, j, k + z0], -1).astype(np.int32)
