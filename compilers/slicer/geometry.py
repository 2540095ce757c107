"""Small mesh measures shared by the region mesh builders (mm, mm³)."""

from __future__ import annotations

import numpy as np


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The signed volume (mm³) enclosed by a closed triangle mesh (positive when oriented outward)."""
    a, b, c = (vertices[faces[:, i]].astype(np.float64) for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
