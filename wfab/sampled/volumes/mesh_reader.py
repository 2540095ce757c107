"""Triangle meshes (STL, OBJ, PLY, 3MF, GLB/GLTF, OFF) with trimesh, in millimetres, with colours.

A scene is flattened into one mesh (node transforms applied). Vertex colours, face colours and
textures (UV + image) are kept as RGBA in 0..1 so a body can carry its colour as an attribute.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wfab.errors import MissingDependencyError, VolumeReadError

MESH_SUFFIXES = (".stl", ".obj", ".ply", ".3mf", ".glb", ".gltf", ".off")


@dataclass(frozen=True)
class MeshData:
    """A triangle soup in world millimetres with optional colour.

    Attributes:
        vertices: float64 ``(n, 3)`` positions, mm.
        faces: int32 ``(m, 3)`` vertex indices (counter-clockwise seen from outside).
        vertex_colors: float32 ``(n, 4)`` RGBA 0..1, or None.
        face_colors: float32 ``(m, 4)`` RGBA 0..1, or None.
        uvs: float32 ``(n, 2)`` texture coordinates (v up), or None.
        texture: float32 ``(h, w, 4)`` RGBA 0..1, row 0 at the top (v = 1), or None.
        source: File path ("" for in-memory meshes).
    """

    vertices: np.ndarray
    faces: np.ndarray
    vertex_colors: np.ndarray | None = None
    face_colors: np.ndarray | None = None
    uvs: np.ndarray | None = None
    texture: np.ndarray | None = None
    source: str = ""

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned box ``(lower, upper)`` of the vertices, mm."""
        return self.vertices.min(axis=0), self.vertices.max(axis=0)


def _trimesh():
    try:
        import trimesh
    except ImportError as error:
        raise MissingDependencyError("reading meshes needs trimesh", "wfab.sampled.volumes.mesh_reader",
                                     "pip install trimesh") from error
    return trimesh


def _rgba01(colors) -> np.ndarray:
    colors = np.asarray(colors)
    scale = 255.0 if colors.dtype == np.uint8 or colors.max(initial=0) > 1.0 else 1.0
    rgba = colors.astype(np.float32) / scale
    if rgba.shape[1] == 3:
        rgba = np.concatenate([rgba, np.ones((len(rgba), 1), np.float32)], axis=1)
    return rgba


def _texture_image(material) -> np.ndarray | None:
    image = getattr(material, "baseColorTexture", None) or getattr(material, "image", None)
    if image is None:
        return None
    return np.asarray(image.convert("RGBA"), dtype=np.float32) / 255.0


def _colours_of(mesh) -> dict:
    """Colour fields of a trimesh mesh as MeshData keyword arguments."""
    visual = mesh.visual
    kind = getattr(visual, "kind", None)
    if kind == "vertex":
        return {"vertex_colors": _rgba01(visual.vertex_colors)}
    if kind == "face":
        return {"face_colors": _rgba01(visual.face_colors)}
    if kind == "texture":
        texture = _texture_image(visual.material)
        if texture is not None and visual.uv is not None and len(visual.uv) == len(mesh.vertices):
            return {"uvs": np.asarray(visual.uv, np.float32), "texture": texture}
        main = getattr(visual.material, "main_color", None)
        if main is not None:
            return {"face_colors": np.tile(_rgba01(np.asarray(main)[None, :]), (len(mesh.faces), 1))}
    return {}


def _to_millimetres(mesh, assume_units: str, where: str) -> float:
    trimesh = _trimesh()
    units = mesh.units or assume_units
    try:
        return float(trimesh.units.unit_conversion(units, "millimeters"))
    except Exception as error:
        raise VolumeReadError(f"unknown mesh units {units!r}", where, "pass assume_units='mm'") from error


def _load(path: Path):
    trimesh = _trimesh()
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise VolumeReadError(f"unsupported mesh format {path.suffix!r}", str(path),
                              f"use one of {', '.join(MESH_SUFFIXES)}")
    if not path.is_file():
        raise VolumeReadError("file not found", str(path), "check the path")
    try:
        with warnings.catch_warnings():  # numpy warnings from trimesh on bad numbers; the checks below name them
            warnings.simplefilter("ignore", RuntimeWarning)
            loaded = trimesh.load(str(path), process=False)
            if isinstance(loaded, trimesh.Scene):
                loaded = loaded.to_geometry() if len(loaded.geometry) else None
            if loaded is not None and hasattr(loaded, "merge_vertices"):
                loaded.merge_vertices()  # STL stores each corner apart; sign queries need shared vertices
    except ImportError as error:
        raise MissingDependencyError(f"reading {path.suffix} meshes needs {error.name or error}", str(path),
                                     f"pip install {error.name or 'lxml networkx'}") from error
    except Exception as error:  # trimesh and its format readers raise many types
        raise VolumeReadError(f"cannot read mesh ({type(error).__name__}: {error})", str(path),
                              "check the file is complete and of the format its suffix says") from error
    if loaded is None or not hasattr(loaded, "faces") or len(loaded.faces) == 0:
        raise VolumeReadError("mesh file holds no triangles", str(path),
                              "check the file is complete (it may be truncated)")
    return loaded


def read_mesh(path: str | Path, assume_units: str = "mm") -> MeshData:
    """Read a mesh file as one triangle mesh in millimetres.

    Args:
        path: STL, OBJ, PLY, 3MF, GLB/GLTF or OFF file; scenes are concatenated.
        assume_units: Units of files that do not say (STL, OBJ, PLY): "mm", "inch", "m", ...

    Raises:
        VolumeReadError: Unsupported, unreadable, truncated or empty file.
    """
    path = Path(path)
    mesh = _load(path)
    scale = _to_millimetres(mesh, assume_units, str(path))
    vertices = np.asarray(mesh.vertices, dtype=np.float64) * scale
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if not np.all(np.isfinite(vertices)) or faces.min() < 0 or faces.max() >= len(vertices):
        raise VolumeReadError("mesh has non-finite vertices or out-of-range face indices", str(path),
                              "the file is corrupt; re-export it")
    return MeshData(vertices, faces.astype(np.int32), source=str(path), **_colours_of(mesh))


def mesh_from_arrays(vertices, faces, vertex_colors=None, source: str = "") -> MeshData:
    """Wrap in-memory arrays (mm) as a :class:`MeshData`, checking shapes and indices."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise VolumeReadError(f"need vertices (n, 3) and faces (m, 3), got {vertices.shape}, {faces.shape}",
                              source or "mesh_from_arrays")
    if len(faces) == 0 or faces.min() < 0 or faces.max() >= len(vertices):
        raise VolumeReadError("faces are empty or index missing vertices", source or "mesh_from_arrays")
    colors = None if vertex_colors is None else _rgba01(vertex_colors)
    return MeshData(vertices, faces.astype(np.int32), vertex_colors=colors, source=source)
