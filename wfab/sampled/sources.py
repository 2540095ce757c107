"""Sampled data as geometry and attributes: volumes (CT/MRI, NanoVDB/OpenVDB, image stacks, arrays),
triangle meshes and images, in world millimetres.

* :func:`volume` - the data's cell box (oriented by the voxel->world affine) carrying the sampled field
  as an attribute, trilinear in the kernel; outside the data the field is undefined by default
  (``outside="clamp"`` or ``"constant"`` to change that). :func:`threshold` turns an iso-level into
  geometry (a sampled signed distance, so offsets, shells and booleans work) and keeps the attributes.
* :func:`mesh` - exact signed distance through a Warp BVH near the surface (see
  :func:`wfab.kernels.sampled_funcs.mesh_signed_distance`; grid kernels take the sign from one ray per voxel
  column and the distance from per-tile candidate triangles, :mod:`wfab.kernels.mesh_tiles`), mesh colour
  -> ``color_rgba``.
* :func:`image_plate` and :func:`height_map` - images as objects.

Limits: dense volumes go to the device whole, so they must fit its memory and stay under 2 GiB (Warp
arrays use 32-bit byte offsets; every dimension < 2^31); larger data belong in a sparse NanoVDB grid.
A design keeps its data in this process (nodes name them by content hash).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from wfab.design import attributes
from wfab.design.fields import Field
from wfab.design.geometry import Shape
from wfab.design.ir import Node
from wfab.errors import AttributeTypeError, DesignError, VolumeReadError
from wfab.sampled.op import (
    DENSE_LIMIT_BYTES,
    POLICIES,
    SIGN_METHODS,
    affine_from_rows,
    box_params,
    content_hash,
    data_for,
    register_data,
    world_to_index_rows,
)

from .volumes import VdbGrid, VolumeData, read_volume, volume_from_array
from .volumes.image_stack import IMAGE_SUFFIXES, read_image_stack, read_slice_image
from .volumes.mesh_reader import MeshData, mesh_from_arrays, read_mesh
from .volumes.threshold_sdf import signed_distance_from_threshold
from .volumes.vdb import convert_vdb_to_nvdb, list_nvdb_grids, read_nvdb

_TYPE_BY_CHANNELS = {1: "scalar", 3: "vec3", 4: "rgba"}
_PASS_THROUGH = ("translate", "orthogonal", "scale", "offset", "shell")
DEFAULT_BAND_FRACTION = 0.02  # exact mesh distance within this fraction of the mesh's box diagonal


class SampledShape(Shape):
    """A shape built from sampled data; adds :meth:`threshold` and :meth:`field`."""

    __slots__ = ()

    def threshold(self, level: float, attribute: str | None = None, inside: str = "above") -> SampledShape:
        """Geometry from the iso-level ``level`` of a scalar attribute (see :func:`threshold`)."""
        return threshold(self, level, attribute, inside)

    def field(self, attribute: str | None = None) -> Field:
        """The sampled field of ``attribute`` (default: the only/first one) in this shape's frame."""
        return Field(_sampled_field(self.node, attribute))

    def with_attribute(self, name: str, value, type: str | None = None) -> SampledShape:  # noqa: A002
        """As :meth:`Shape.with_attribute`; a field of ``wf.D`` on a mesh makes its distance exact as deep
        as the field depends on it (everywhere when it never stops depending on it)."""
        shape = super().with_attribute(name, value, type)
        if _uses_distance(value.node if isinstance(value, Field) else None):
            depth = _mesh_depth_needed(self.node, value.node)
            return SampledShape(_replace_geometry(shape.node, lambda node: _exact_mesh(node, depth)))
        return SampledShape(shape.node)


# -- volumes -------------------------------------------------------------------------------------------
def volume(source, attribute=None, spacing=None, origin=None, *, outside: str = "undefined",
           outside_value: float | tuple = 0.0) -> SampledShape:
    """A sampled volume as a box-shaped body carrying its values as attribute(s).

    Args:
        source: A path (DICOM folder or file, ``.nii``/``.nii.gz``, ``.nvdb``, ``.vdb``, a folder of
            TIFF/PNG slices, ``.npy``), a numpy array ``(nz, ny, nx[, c])``, a VolumeData or a VdbGrid.
        attribute: Attribute name (default: the data's own name, e.g. ``radiodensity`` for CT). For VDB
            files with several grids: one grid name, a list of them, or ``{grid: attribute}``; None takes
            every grid under its own name.
        spacing: Voxel size in mm (number or ``(dx, dy, dz)``); needed for image folders, default 1 mm
            for arrays; for files it replaces their placement with an axis-aligned grid.
        origin: World position (mm) of the centre of voxel (0, 0, 0), same rules as ``spacing``.
        outside: Value outside the data's cell box: "undefined" (default), "clamp" (nearest edge value)
            or "constant" (``outside_value``).
        outside_value: The constant for ``outside="constant"`` (one number or one per channel).

    Returns:
        A :class:`SampledShape`: geometry is the data's box; voxel (i, j, k) centre sits at
        ``affine @ (i, j, k, 1)`` mm and ``data[k, j, i]`` is its value.
    """
    if outside not in POLICIES:
        raise DesignError(f"unknown outside policy {outside!r}", where="wf.volume",
                          hint=f"use one of {', '.join(POLICIES)}")
    entries = _load_entries(source, attribute, spacing, origin)
    lo, hi = _common_bounds([data for _, data in entries])
    geometry = _box_node(entries[0][1]) if len(entries) == 1 else _aabb_box_node(lo, hi)
    shape = Shape(geometry)
    for name, data in entries:
        type_ = _attribute_type(name, data)
        shape = shape.with_attribute(name, Field(_field_node(data, outside, outside_value)), type=type_)
    return SampledShape(shape.node)


def _load_entries(source, attribute, spacing, origin) -> list[tuple[str, VolumeData | VdbGrid]]:
    if isinstance(source, VolumeData | VdbGrid):
        loaded = [source]
    elif isinstance(source, np.ndarray):
        loaded = [volume_from_array(source, 1.0 if spacing is None else spacing,
                                    (0.0, 0.0, 0.0) if origin is None else origin, name=attribute or "value")]
        spacing = origin = None
    else:
        return _load_path(Path(source), attribute, spacing, origin)
    return [(_single_name(attribute, data), _placed(data, spacing, origin)) for data in loaded]


def _single_name(attribute, data) -> str:
    if attribute is None:
        return data.name or "value"
    if not isinstance(attribute, str):
        raise DesignError(f"attribute must be a name for single-grid data, got {attribute!r}", where="wf.volume")
    return attribute


def _load_path(path: Path, attribute, spacing, origin) -> list[tuple[str, VolumeData | VdbGrid]]:
    name = path.name.lower()
    if name.endswith((".nvdb", ".vdb")):
        return [(attr, _placed(grid, spacing, origin)) for attr, grid in _read_vdb_grids(path, attribute)]
    if path.is_dir() and _is_image_folder(path):
        if spacing is None:
            raise DesignError("a folder of slice images needs the voxel pitch", where=str(path),
                              hint="pass spacing=(dx, dy, dz) in mm")
        data = read_image_stack(path, spacing, (0.0, 0.0, 0.0) if origin is None else origin)
        return [(_single_name(attribute, data), data)]
    data = read_volume(path)
    return [(_single_name(attribute, data), _placed(data, spacing, origin))]


def _is_image_folder(path: Path) -> bool:
    suffixes = {p.suffix.lower() for p in path.iterdir() if p.is_file()}
    return bool(suffixes & set(IMAGE_SUFFIXES)) and ".dcm" not in suffixes


def _read_vdb_grids(path: Path, attribute) -> list[tuple[str, VdbGrid]]:
    """Every requested grid of a NanoVDB/OpenVDB file as (attribute name, grid)."""
    if path.name.lower().endswith(".vdb"):
        import tempfile

        with tempfile.TemporaryDirectory(prefix="wfab_vdb_") as folder:
            nvdb = convert_vdb_to_nvdb(path, Path(folder) / "grids.nvdb")
            return _read_nvdb_grids(nvdb, attribute, str(path))
    return _read_nvdb_grids(path, attribute, str(path))


def _read_nvdb_grids(path: Path, attribute, source: str) -> list[tuple[str, VdbGrid]]:
    names = [entry.name for entry in list_nvdb_grids(path)]
    if attribute is None:
        wanted = {n: n for n in names}
    elif isinstance(attribute, str):
        wanted = {attribute: attribute} if len(names) != 1 or attribute in names else {names[0]: attribute}
    elif isinstance(attribute, dict):
        wanted = dict(attribute)
    else:
        wanted = {n: n for n in attribute}
    return [(attr, read_nvdb(path, grid=grid, device="cpu", source=source)) for grid, attr in wanted.items()]


def _placed(data, spacing, origin):
    """The data with an axis-aligned placement when ``spacing``/``origin`` are given."""
    if spacing is None and origin is None:
        return data
    from .volumes import affine_from_spacing

    current = data.affine if isinstance(data, VolumeData) else data.index_to_world
    step = np.linalg.norm(current[:3, :3], axis=0) if spacing is None else spacing
    start = current[:3, 3] if origin is None else origin
    affine = affine_from_spacing(step, start)
    if isinstance(data, VolumeData):
        return data.with_data(data.data, affine=affine)
    return VdbGrid(data.volume, data.name, data.value_type, affine, data.index_bounds, data.source,
                   data.grid_names)


def _attribute_type(name: str, data) -> str:
    channels = _channels(data)
    spec = attributes.lookup(name)
    by_channels = _TYPE_BY_CHANNELS.get(channels)
    if spec is not None and attributes.TYPES.get(spec.type) != channels:
        raise AttributeTypeError(f"attribute {name!r} is {spec.type} but the data have {channels} channel(s)",
                                 where=_source_of(data), hint="name the attribute differently (attribute=...)")
    if spec is None and by_channels is None:
        raise AttributeTypeError(f"data with {channels} channels fit no attribute type", where=_source_of(data),
                                 hint="use 1 (scalar), 3 (vec3) or 4 (rgba) channels")
    return spec.type if spec is not None else by_channels


def _channels(data) -> int:
    if isinstance(data, VolumeData):
        return data.channels
    if data.value_type == "float":
        return 1
    if data.value_type == "Vec3f":
        return 3
    raise VolumeReadError(f"grid value type {data.value_type} cannot be sampled", f"{data.source} grid {data.name!r}",
                          "use float or Vec3f grids")


def _source_of(data) -> str:
    return (data.source or data.name) if isinstance(data, VolumeData) else f"{data.source} grid {data.name!r}"


def _common_bounds(datas) -> tuple[np.ndarray, np.ndarray]:
    boxes = [data.world_bounds() for data in datas]
    return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)


def _index_box(data) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(affine, lowest index, highest index) of a volume's voxel centres."""
    if isinstance(data, VolumeData):
        nz, ny, nx = data.shape_zyx
        return data.affine, np.zeros(3), np.array([nx - 1, ny - 1, nz - 1], float)
    lo, hi = (np.asarray(b, float) for b in data.index_bounds)
    return data.index_to_world, lo, hi


def _box_node(data) -> Node:
    affine, lo, hi = _index_box(data)
    return Node("sampled", ("box",), box_params(affine, lo, hi))


def _aabb_box_node(lo: np.ndarray, hi: np.ndarray) -> Node:
    affine = np.eye(4)
    affine[:3, 3] = lo + 0.5
    return Node("sampled", ("box",), box_params(affine, np.zeros(3), hi - lo - 1.0))


def _dense_key(data: VolumeData) -> str:
    if data.data.nbytes > DENSE_LIMIT_BYTES:
        raise DesignError(f"dense volume of {data.data.nbytes / 2**30:.1f} GiB exceeds Warp's 2 GiB array limit",
                          where=_source_of(data), hint="crop or downsample it, or store it as a sparse NanoVDB grid")
    return register_data(content_hash(data.data), data)


def _field_node(data, outside: str, outside_value) -> Node:
    width = _channels(data)
    kind = "scalar" if width == 1 else "vec"
    constant = np.broadcast_to(np.asarray(outside_value, float), (width,))
    if isinstance(data, VolumeData):
        key = _dense_key(data)
        params = (*world_to_index_rows(data.affine), *constant)
        return Node("sampled", ("dense", width, kind, (), outside, key), params)
    key = register_data(content_hash(data.volume.array().numpy(), data.name), data)
    lo, hi = (np.asarray(b, float) for b in data.index_bounds)
    params = (*world_to_index_rows(data.index_to_world), *lo, *hi, *constant)
    return Node("sampled", ("vdb", width, kind, (), outside, key), params)


# -- threshold geometry --------------------------------------------------------------------------------
def threshold(shape: Shape, level: float, attribute: str | None = None, inside: str = "above") -> SampledShape:
    """Geometry bounded by the iso-level ``level`` of a sampled scalar attribute of ``shape``.

    The body is where the value is >= ``level`` (``inside="above"``, e.g. bone above 300 HU) or <= it
    (``inside="below"``, e.g. a VDB level set at 0), cut to the data's box; its signed
    distance comes from :func:`wfab.sampled.volumes.signed_distance_from_threshold` and is sampled trilinearly, so
    offsets, shells and smooth booleans keep working. Attributes of ``shape`` are kept.
    """
    expression = _sampled_field(shape.node, attribute)
    if int(expression.static[1]) != 1:
        raise AttributeTypeError("threshold needs a scalar sampled attribute", where=expression.label(),
                                 hint="pick a scalar one with attribute=NAME")
    if inside not in ("above", "below"):
        raise DesignError(f"inside must be 'above' or 'below', got {inside!r}", where=expression.label())
    placed = _placed_volume(expression)
    sign = 1.0 if inside == "above" else -1.0
    oriented = placed.with_data(sign * placed.data, background=sign * placed.background)
    sdf = signed_distance_from_threshold(_at_least_two_thick(oriented), sign * float(level))
    key = register_data(content_hash(sdf.data), sdf)
    _, lo, hi = _index_box(placed)
    node = Node("sampled", ("sdf", key), (*box_params(placed.affine, lo, hi), *world_to_index_rows(placed.affine)))
    return SampledShape(_replace_geometry(shape.node, lambda old: node if old.static[0] == "box" else old))


def _at_least_two_thick(volume_data: VolumeData) -> VolumeData:
    """The volume with single-voxel axes repeated to two voxels (a distance transform needs a gradient);
    the copies lie outside the data box, which cuts the geometry anyway."""
    repeats = [2 if n == 1 else 1 for n in volume_data.shape_zyx]
    if repeats == [1, 1, 1]:
        return volume_data
    data = volume_data.data
    for axis, count in enumerate(repeats):
        data = np.repeat(data, count, axis=axis)
    return volume_data.with_data(data)


def _placed_volume(expression: Node) -> VolumeData:
    """The dense volume a sampled field node reads, placed as the node's numbers say."""
    data = data_for(expression.static[5], expression)
    affine = affine_from_rows(expression.params[0:12])
    if isinstance(data, VdbGrid):
        dense = data.to_volume_data()
        lo = np.asarray(data.index_bounds[0], float)
        affine = affine.copy()
        affine[:3, 3] = affine[:3, :3] @ lo + affine[:3, 3]
        return dense.with_data(dense.data, affine=affine)
    return data.with_data(data.data, affine=affine)


def _sampled_field(node: Node, attribute: str | None) -> Node:
    """The sampled field node of ``attribute`` on a sampled shape (first found when None)."""
    found = []
    while True:
        if node.op == "attribute":
            field = node.children[1]
            if field.op == "sampled" and field.static[0] in ("dense", "vdb"):
                found.append((node.static[0], field))
        elif node.op not in _PASS_THROUGH:
            break
        node = node.children[0]
    matches = [f for name, f in found if attribute in (None, name)]
    if not matches:
        names = [name for name, _ in found] or ["none"]
        raise DesignError(f"no sampled attribute {attribute or ''!r} on this shape".replace(" ''", ""),
                          where=node.label(), hint=f"sampled attributes here: {', '.join(names)}")
    return matches[-1]


def _replace_geometry(node: Node, replace) -> Node:
    """Rebuild an attribute/transform chain with its innermost ``sampled`` geometry replaced."""
    if node.op == "sampled":
        return replace(node)
    if node.op == "attribute" or node.op in _PASS_THROUGH:
        child = _replace_geometry(node.children[0], replace)
        return Node(node.op, node.static, node.params, (child, *node.children[1:]), node.name, node.site)
    raise DesignError(f"threshold/mesh options need a sampled shape, found {node.op!r}", where=node.label(),
                      hint="apply them before booleans: wf.volume(...).threshold(300) | other")


# -- meshes --------------------------------------------------------------------------------------------
def mesh(source, *, sign: str = "winding", exact_within: float | None = None, color: bool = True,
         assume_units: str = "mm") -> SampledShape:
    """A triangle mesh as geometry, with its colours as ``color_rgba`` (nearest-surface lookup).

    Args:
        source: A mesh file (STL, OBJ, PLY, 3MF, GLB, OFF), a ``trimesh.Trimesh`` or a MeshData (mm).
        sign: Inside test near the surface: "winding" (robust to small holes), "normal" or "parity".
        exact_within: Distance (mm) from the surface within which grid kernels (compiles, ``sample_grid``,
            ``sample_layers``) give the exact signed distance; beyond it they return a lower bound with the
            exact sign (cheap). Point sampling (``wf.sample``, ``sample_polyline``) is exact at any
            distance unless ``exact_within`` is given, which then bounds it too. Default: 2 % of the mesh's
            box diagonal, widened automatically by offsets, shells and smooth blends above it; a field of
            ``wf.D`` attached with this shape's ``with_attribute`` widens it to the depth down to which the
            field depends on ``D`` (e.g. 5 mm for ``clamp(45 - 8 D, 45, 85)``), or to everywhere.
            ``math.inf`` always gives the full-range distance.
        color: Attach ``color_rgba`` when the mesh carries vertex/face colours or a texture.
        assume_units: Units of files that do not say (STL, OBJ, PLY).
    """
    if sign not in SIGN_METHODS:
        raise DesignError(f"unknown sign method {sign!r}", where="wf.mesh", hint=f"use one of {sorted(SIGN_METHODS)}")
    data = _mesh_data(source, assume_units)
    key = register_data(content_hash(data.vertices, data.faces, *_colour_arrays(data)), data)
    lo, hi = data.bounds()
    if exact_within is None:
        band, mode = DEFAULT_BAND_FRACTION * float(np.linalg.norm(hi - lo)), "auto"
    else:
        band, mode = (1.0e30 if math.isinf(exact_within) else float(exact_within)), "fixed"
    shape = Shape(Node("sampled", ("mesh", sign, key, mode), (*lo, *hi, max(band, 1.0e-6))))
    colour_role = _colour_role(data)
    if color and colour_role:
        shape = shape.with_attribute("color_rgba", Field(Node("sampled", (colour_role, 4, "vec", (), "clamp", key))))
    return SampledShape(shape.node)


def _mesh_data(source, assume_units: str) -> MeshData:
    if isinstance(source, MeshData):
        return source
    if isinstance(source, str | Path):
        return read_mesh(source, assume_units=assume_units)
    if hasattr(source, "vertices") and hasattr(source, "faces"):
        colours = getattr(getattr(source, "visual", None), "vertex_colors", None)
        kind = getattr(getattr(source, "visual", None), "kind", None)
        return mesh_from_arrays(source.vertices, source.faces, colours if kind == "vertex" else None)
    raise DesignError(f"cannot make a mesh from {type(source).__name__}", where="wf.mesh",
                      hint="pass a mesh file path, a trimesh.Trimesh or a MeshData")


def _colour_arrays(data: MeshData) -> list:
    return [a for a in (data.vertex_colors, data.face_colors, data.uvs, data.texture) if a is not None]


def _colour_role(data: MeshData) -> str:
    if data.vertex_colors is not None or data.face_colors is not None:
        return "mesh_color"
    return "mesh_texture" if data.texture is not None and data.uvs is not None else ""


def _uses_distance(node: Node | None) -> bool:
    return node is not None and any(n.op == "distance" for n in node.walk())


def _mesh_depth_needed(geometry: Node, field: Node) -> float | None:
    """How deep (mm, in the mesh's own units) the mesh distance must be exact for ``field`` attached to
    ``geometry``: the field's saturation depth (:func:`wfab.analysis.depth_range.saturation_depth`) through the
    chain of transforms down to the mesh; None (exact everywhere) when it never saturates or the chain
    holds offsets or shells (which reshape the distance)."""
    from wfab.analysis.depth_range import saturation_depth
    from wfab.design.bounds import shape_bounds

    scale, node = 1.0, geometry
    while node.op != "sampled":
        if node.op in ("offset", "shell") or node.op not in (*_PASS_THROUGH, "attribute"):
            return None
        scale *= node.params[0] if node.op == "scale" else 1.0
        node = node.children[0]
    if node.static[0] != "mesh":
        return None
    lo, hi = np.asarray(node.params[0:3]), np.asarray(node.params[3:6])
    deepest = 0.5 * float(np.min(hi - lo)) * abs(scale)  # no inside point is deeper (the ball fits the box)
    depth = saturation_depth(field, shape_bounds(geometry), deepest)
    return None if depth is None else depth / abs(scale)


def _exact_mesh(node: Node, depth: float | None = None) -> Node:
    """The mesh node with its band widened to ``depth`` mm (None: exact everywhere); never narrowed."""
    if node.static[0] != "mesh" or node.static[3] == "fixed":
        return node
    band = 1.0e30 if depth is None else max(float(node.params[6]), depth)
    return Node("sampled", (*node.static[:3], "exact"), (*node.params[:6], band), node.name, node.site)


# -- images --------------------------------------------------------------------------------------------
def _image_rgba(source) -> np.ndarray:
    """An image (path or array ``(h, w[, c])``) as float32 RGBA 0..1, row 0 at the top; a file's embedded ICC
    profile is honoured (its colours converted to sRGB through LittleCMS)."""
    pixels = read_slice_image(Path(source)) if isinstance(source, str | Path) else np.asarray(source)
    if isinstance(source, str | Path):
        from wfab.compilers.shared.colour_icc import embedded_to_srgb

        pixels = embedded_to_srgb(source, pixels)
    pixels = pixels[:, :, None] if pixels.ndim == 2 else pixels
    scale = float(np.iinfo(pixels.dtype).max) if np.issubdtype(pixels.dtype, np.integer) else 1.0
    values = pixels.astype(np.float32) / scale
    channels = values.shape[2]
    if channels in (1, 2):
        values = np.concatenate([np.repeat(values[..., :1], 3, axis=2), values[..., 1:]], axis=2)
    if values.shape[2] == 3:
        values = np.concatenate([values, np.ones(values.shape[:2] + (1,), np.float32)], axis=2)
    return values[..., :4]


def _image_affine(size, height_px: int, width_px: int, z_step: float, z_centre: float) -> np.ndarray:
    """Pixel (column i, row j) -> world: x from -w/2 left, y from +h/2 at row 0 (top) downwards."""
    w, h = (float(v) for v in size)
    affine = np.diag([w / width_px, -h / height_px, z_step, 1.0])
    affine[:3, 3] = (-w / 2 + w / width_px / 2, h / 2 - h / height_px / 2, z_centre)
    return affine


def image_plate(source, size, thickness: float, attribute: str = "color_rgba") -> SampledShape:
    """An RGB(A) image extruded to a plate whose colour attribute is the image.

    The plate is centred at the origin: ``size = (w, h)`` mm spans x in [-w/2, w/2] (image column 0 at
    -x) and y in [-h/2, h/2] with image row 0 at the top (+y); z spans [-t/2, t/2]. Colours are the image's
    encoded values scaled to 0..1 (grey and RGB images get alpha 1), interpolated bilinearly.
    """
    w, h, t = (float(v) for v in (*size, thickness))
    if min(w, h, t) <= 0:
        raise DesignError(f"plate size and thickness must be positive mm, got {size}, {thickness}",
                          where="wf.image_plate")
    rgba = _image_rgba(source)
    affine = _image_affine((w, h), rgba.shape[0], rgba.shape[1], t, 0.0)
    data = VolumeData(rgba[None], affine, name=attribute, source=str(source) if isinstance(source, str | Path) else "")
    return volume(data, attribute=attribute, outside="clamp")


def height_map(source, size, max_height: float) -> SampledShape:
    """A relief: the image's luminance (Rec. 709 weights of the 0..1 values) times ``max_height`` mm.

    Centred in x and y like :func:`image_plate` (row 0 at +y); the body spans z from 0 to
    ``max_height * luminance`` (bilinear between pixel centres). Its signed distance is a Lipschitz bound
    ``(z - height) / sqrt(1 + steepest slope^2)`` cut to the box, exact above flat areas.
    """
    rgba = _image_rgba(source)
    grey = np.clip(rgba[..., :3] @ np.array([0.2126, 0.7152, 0.0722], np.float32), 0.0, 1.0)[None]
    w, h, top = (float(v) for v in (*size, max_height))
    if min(w, h, top) <= 0:
        raise DesignError(f"height map size and height must be positive mm, got {size}, {max_height}",
                          where="wf.height_map")
    affine = _image_affine((w, h), grey.shape[1], grey.shape[2], top, top / 2)
    data = VolumeData(grey.astype(np.float32), affine, name="height",
                      source=str(source) if isinstance(source, str | Path) else "")
    key = register_data(content_hash(data.data), data)
    slope = top * _max_slope(grey[0], w / grey.shape[2], h / grey.shape[1])
    params = (*box_params(affine, np.zeros(3), np.array([grey.shape[2] - 1, grey.shape[1] - 1, 0.0])),
              *world_to_index_rows(affine), top, 1.0 / math.sqrt(1.0 + slope * slope))
    return SampledShape(Node("sampled", ("height", key), params))


def _max_slope(relief: np.ndarray, dx: float, dy: float) -> float:
    gx = np.abs(np.diff(relief, axis=1)).max(initial=0.0) / dx
    gy = np.abs(np.diff(relief, axis=0)).max(initial=0.0) / dy
    return float(math.hypot(gx, gy))
