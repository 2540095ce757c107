"""Options of the raster compiler: the inkjet options (printer, grid, allocation) plus the image format."""

from __future__ import annotations

from dataclasses import dataclass, field

from wfab.compilers.inkjet.options import InkjetOptions

DEPTHS = (1, 8, 16)
FORMATS = {"tiff": ".tif", "png": ".png"}


@dataclass(frozen=True, kw_only=True)
class RasterOptions(InkjetOptions):
    """Raster compile options (all lengths in mm); see :class:`InkjetOptions` for the shared ones.

    Attributes:
        depth: 1 for a halftone bitmap per material (the inkjet allocators decide each voxel's material),
            8 or 16 for contone images of each material's requested fraction (the RIP halftones them).
        format: ``tiff`` (deflate-compressed) or ``png``.
        prefix: Image file name prefix inside each material's folder.
    """

    depth: int = field(default=1, metadata={"help": "1 (halftone bitmaps) or 8/16 (contone fractions)",
                                            "flag": "--depth"})
    format: str = field(default="tiff", metadata={"help": "image format: tiff or png", "flag": "--format"})
    prefix: str = "layer_"
    gcvf: bool = False
    min_slices: int = 0
    keep_empty: bool = True
