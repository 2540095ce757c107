"""PNG scanlines prepared where the labels are (on the GPU for CUDA compiles): palette lookup, row flip and
the Sub filter, byte for byte what :func:`wfab.compilers.shared.png_stack.filtered_rows` computes, so the
host's encoder threads only deflate. Layout: ``rows[k, r]`` is image row ``r`` of layer ``k``; byte 0 is
the filter type (1, Sub), then RGBA bytes minus the pixel to the left (mod 256).
"""

from __future__ import annotations

import numpy as np
import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def sub_filter_rows(labels: wp.array3d(dtype=wp.uint8), palette: wp.array2d(dtype=wp.int32),
                    rows: wp.array3d(dtype=wp.uint8)):
    """One thread per pixel: its four filtered bytes (and the filter byte at the row start)."""
    k, r, x = wp.tid()
    ny = labels.shape[1]
    label = int(labels[k, ny - 1 - r, x])
    left = -1
    if x > 0:
        left = int(labels[k, ny - 1 - r, x - 1])
    else:
        rows[k, r, 0] = wp.uint8(1)
    for c in range(4):
        value = palette[label, c]
        if left >= 0:
            value = value - palette[left, c]
        rows[k, r, 1 + 4 * x + c] = wp.uint8(value & 255)


class ScanlineFilter:
    """Filters slabs of labels into PNG scanlines on one device, with the palette kept there."""

    def __init__(self, palette_rgba: np.ndarray, device: str):
        self.device = device
        self.palette = wp.array(np.asarray(palette_rgba, np.int32), dtype=wp.int32, device=device)

    def rows(self, labels: wp.array) -> np.ndarray:
        """Host ``(nz, ny, 1 + 4 nx) uint8`` scanlines of a device label slab ``(nz, ny, nx)``."""
        nz, ny, nx = labels.shape
        out = wp.empty((nz, ny, 4 * nx + 1), dtype=wp.uint8, device=self.device)
        wp.launch(sub_filter_rows, dim=(nz, ny, nx), inputs=[labels, self.palette, out], device=self.device)
        return out.numpy()
