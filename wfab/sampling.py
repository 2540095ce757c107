"""Sampling a design: the kernel families of :mod:`wfab.kernels.sampling`, and the check that an attribute a
consumer requires is defined wherever it needs it.

Grid conventions are those of :mod:`wfab.kernels.grid`.
"""

from __future__ import annotations

from wfab.kernels.grid import WARP_DIM_LIMIT, Grid, LayerGrid
from wfab.kernels.sampling import (
    GridSlab,
    LayerSample,
    PolylineSample,
    SampleResult,
    attribute_requests,
    sample,
    sample_grid,
    sample_layers,
    sample_polyline,
    slab_layers_for,
)

from .defined import check_defined, require_defined

__all__ = ["WARP_DIM_LIMIT", "Grid", "GridSlab", "LayerGrid", "LayerSample", "PolylineSample", "SampleResult",
           "attribute_requests", "check_defined", "require_defined", "sample", "sample_grid", "sample_layers",
           "sample_polyline", "slab_layers_for"]
