"""Drawing a sampled design into a pyvista plotter: the surface coloured by an attribute, a volume
rendering with a transfer function, section planes showing the field on the cut and axes in mm. Shared by
the off-screen preview and the web app.

The colour bar is not drawn into the 3-D view (where it would cover the object in some views): ``draw_scene``
returns a :class:`ColourBar` describing it, which the web page shows beside the view and the PNG preview
draws in a strip of its own.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .fields import AttributeEntry, display_scalars

AXES = {"x": 0, "y": 1, "z": 2}
NAN_GREY = "grey"
MAX_AXIS_LABELS = 5
SHADING = (0.3, 0.7)  # ambient, diffuse: a face turned to the light shows its colour exactly, others darker


@dataclass(frozen=True)
class ColourBar:
    """What the colour bar shows: ``title`` (name and units), the colour map over ``[low, high]``.

    ``constant`` marks a quantity with one value everywhere (``low == high``): a single colour, not a range.
    """

    title: str
    low: float
    high: float
    cmap: str = "viridis"
    constant: bool = False

    def as_dict(self) -> dict:
        return {"title": self.title, "low": self.low, "high": self.high, "cmap": self.cmap,
                "constant": self.constant}


@dataclass
class SectionPlane:
    """A cut perpendicular to ``axis`` at ``position`` mm; the side above it (larger coordinate) is removed."""

    axis: str = "z"
    position: float = 0.0

    @property
    def normal(self) -> tuple[float, float, float]:
        normal = [0.0, 0.0, 0.0]
        normal[AXES[self.axis]] = 1.0
        return tuple(normal)  # type: ignore[return-value]

    @property
    def origin(self) -> tuple[float, float, float]:
        origin = [0.0, 0.0, 0.0]
        origin[AXES[self.axis]] = float(self.position)
        return tuple(origin)  # type: ignore[return-value]


@dataclass
class TransferFunction:
    """Colour and opacity over the scalar window ``[low, high]`` (None: the field's range inside the body).

    ``window`` narrows that range to fractions of it (the web app's sliders). Opacity ramps linearly from
    ``opacity_low`` at the window's low end to ``opacity_high`` at its high end; below the window, outside the
    body and where the attribute is undefined the volume is transparent.
    """

    low: float | None = None
    high: float | None = None
    window: tuple[float, float] = (0.0, 1.0)
    opacity_low: float = 0.05
    opacity_high: float = 0.6
    cmap: str = "viridis"


@dataclass
class SceneSettings:
    """What to draw: attribute (entry or None for geometry), material (fractions), mode and planes."""

    entry: AttributeEntry | None = None
    material: str | None = None
    mode: str = "surface"
    planes: list[SectionPlane] = field(default_factory=list)
    transfer: TransferFunction = field(default_factory=TransferFunction)
    axes: bool = True
    printed: bool = False  # a colour attribute as the inkjet colour model predicts the print (out of gamut hatched)
    out_of_gamut: float | None = None  # set by draw_scene when ``printed``: the share of seen points out of gamut


def data_range(image, settings: SceneSettings) -> tuple[float, float]:
    """The scalar window: the transfer function's, else the range of the field inside the body."""
    values = np.asarray(image.point_data["value"])
    inside = (np.asarray(image.point_data["sdf"]) <= 0) & np.isfinite(values)
    lo, hi = (float(values[inside].min()), float(values[inside].max())) if inside.any() else (0.0, 1.0)
    lo = lo if settings.transfer.low is None else float(settings.transfer.low)
    hi = hi if settings.transfer.high is None else float(settings.transfer.high)
    start, stop = sorted(float(f) for f in settings.transfer.window)
    lo, hi = lo + start * (hi - lo), lo + stop * (hi - lo)
    return (lo, hi) if hi > lo else constant_range(lo)


def constant_range(value: float) -> tuple[float, float]:
    """A colour range around one value, narrow enough that labels of its ends print that value."""
    half = max(abs(float(value)) * 1e-6, 1e-9)
    return float(value) - half, float(value) + half


def is_constant(clim: tuple[float, float]) -> bool:
    """Whether ``clim`` came from :func:`constant_range` (a quantity with one value)."""
    lo, hi = clim
    return hi - lo <= 2.5 * max(abs(0.5 * (lo + hi)) * 1e-6, 1e-9)


def colour_bar(settings: SceneSettings, clim) -> ColourBar | None:
    """The colour bar for ``settings`` over ``clim``; None for geometry only and for colour attributes."""
    if settings.entry is None or clim is None or settings.entry.is_colour:
        return None
    return ColourBar(_bar_title(settings), float(clim[0]), float(clim[1]), settings.transfer.cmap, is_constant(clim))


def _bar_title(settings: SceneSettings) -> str:
    entry = settings.entry
    if entry is None:
        return ""
    if entry.type == "fractions":
        return f"{settings.material or (entry.materials[0] if entry.materials else '')} fraction"
    return f"{entry.name} ({entry.units})" if entry.units else entry.name


def _clip_by(mesh, planes: list[SectionPlane], skip: SectionPlane | None = None):
    for plane in planes:
        if plane is not skip and mesh.n_points:
            mesh = mesh.clip(normal=plane.normal, origin=plane.origin)
    return mesh


def _add_coloured(plotter, mesh, settings: SceneSettings, clim, lit: bool = True) -> None:
    """Add ``mesh`` coloured by the attribute; unlit meshes (cuts) show the colour map's exact colours."""
    if not mesh.n_points:
        return
    shading = {"lighting": lit, "ambient": SHADING[0], "diffuse": SHADING[1]} if lit else {"lighting": False}
    if "rgb" in mesh.point_data:
        plotter.add_mesh(mesh, scalars="rgb", rgb=True, **shading)
    elif "value" in mesh.point_data:
        plotter.add_mesh(mesh, scalars="value", nan_color=NAN_GREY, cmap=settings.transfer.cmap, clim=clim,
                         show_scalar_bar=False, **shading)
    else:
        plotter.add_mesh(mesh, color="lightgrey", **shading)


def draw_scene(plotter, image, settings: SceneSettings) -> ColourBar | None:
    """Replace the plotter's actors with the scene ``settings`` describes over the sampled ``image``.

    ``image`` is changed only in its display arrays (``value``/``rgb``): pass a shallow copy to keep the
    sampled one untouched. Returns the colour bar to show beside the view (None: none applies).
    """
    plotter.clear_actors()
    for title in list(plotter.scalar_bars.keys()):
        plotter.remove_scalar_bar(title)
    if settings.entry is not None:
        settings.out_of_gamut = display_scalars(image, settings.entry, settings.material, settings.printed)
    else:  # geometry only: no colours left over from the attribute shown before
        clear_display_scalars(image)
    clim = data_range(image, settings) if "value" in image.point_data else None
    if settings.mode == "volume":
        _add_volume(plotter, image, settings, clim)
    else:
        surface = image.contour([0.0], scalars="sdf")
        _add_coloured(plotter, _clip_by(surface, settings.planes), settings, clim)
    for plane in settings.planes:
        cut = image.slice(normal=plane.normal, origin=plane.origin)
        cut = cut.clip_scalar(scalars="sdf", value=0.0) if cut.n_points else cut
        _add_coloured(plotter, _clip_by(cut, settings.planes, skip=plane), settings, clim, lit=False)
    if settings.axes:
        show_axes(plotter, image.bounds)
    return colour_bar(settings, clim)


def axis_label_counts(bounds) -> tuple[int, int, int]:
    """Labels per axis: as many as the longest axis has (5) for axes as long, down to 2 for flat ones."""
    extents = np.abs(np.asarray(bounds, dtype=float).reshape(3, 2) @ np.array([-1.0, 1.0]))
    longest = max(float(extents.max()), 1e-12)
    counts = np.clip(np.round(MAX_AXIS_LABELS * extents / longest), 2, MAX_AXIS_LABELS).astype(int)
    return int(counts[0]), int(counts[1]), int(counts[2])


def show_axes(plotter, bounds, color: str = "black") -> None:
    """Axes in mm round ``bounds``, with fewer labels on short axes so that their numbers never run together."""
    nx, ny, nz = axis_label_counts(bounds)
    plotter.show_bounds(bounds=bounds, xtitle="x (mm)", ytitle="y (mm)", ztitle="z (mm)", location="outer",
                        font_size=10, color=color, n_xlabels=nx, n_ylabels=ny, n_zlabels=nz, fmt="%.3g")


def clear_display_scalars(image) -> None:
    """Remove the display arrays ``value`` and ``rgb`` (an attribute shown before)."""
    for stale in ("value", "rgb"):
        if stale in image.point_data:
            del image.point_data[stale]


def _add_volume(plotter, image, settings: SceneSettings, clim) -> None:
    pv_image = _bare_grid(image)  # only the array drawn: the browser is sent the volume's every array
    inside = (np.asarray(image.point_data["sdf"]) <= 0) & kept_by_planes(image, settings.planes)
    tf = settings.transfer
    if "rgb" in image.point_data:
        alpha = np.where(inside, int(255 * tf.opacity_high), 0).astype(np.uint8)
        pv_image.point_data["rgba"] = np.column_stack([np.asarray(image.point_data["rgb"]), alpha])
        _clip_volume(plotter.add_volume(pv_image, scalars="rgba", show_scalar_bar=False), settings.planes)
        return
    if clim is None:
        pv_image.point_data["geometry"] = np.where(inside, 1.0, 0.0).astype(np.float32)
        scalars, clim = "geometry", (0.0, 1.0)
    else:
        values = np.asarray(image.point_data["value"])
        sentinel = clim[0] - 0.02 * (clim[1] - clim[0])
        pv_image.point_data["volume"] = np.where(inside & np.isfinite(values), values, sentinel).astype(np.float32)
        scalars = "volume"
    actor = plotter.add_volume(pv_image, scalars=scalars, cmap=tf.cmap, clim=clim, show_scalar_bar=False)
    actor.GetProperty().SetScalarOpacity(_opacity_function(clim, tf))
    actor.GetProperty().SetScalarOpacityUnitDistance(float(min(image.spacing)))
    _smooth_sampling(actor.GetMapper(), float(min(image.spacing)))
    _clip_volume(actor, settings.planes)


def kept_by_planes(image, planes: list[SectionPlane]) -> np.ndarray:
    """Per grid point: whether it lies on the kept side of every section plane (at or below it). The volume is
    cut in its data, so that a browser-drawn volume (vtk.js is sent no clipping planes) is cut open as well."""
    dims = tuple(int(n) for n in image.dimensions)
    keep = np.ones(dims[::-1], dtype=bool)  # [z, y, x]: x varies fastest, as the grid's points do
    for plane in planes:
        axis = AXES[plane.axis]
        coordinates = image.origin[axis] + image.spacing[axis] * np.arange(dims[axis])
        shape = [1, 1, 1]
        shape[2 - axis] = dims[axis]
        keep &= (coordinates <= plane.position + 1e-9 * max(image.spacing)).reshape(shape)
    return keep.ravel()


def _bare_grid(image):
    """A grid with ``image``'s points and no arrays."""
    import pyvista as pv

    return pv.ImageData(dimensions=image.dimensions, spacing=image.spacing, origin=image.origin)


def _smooth_sampling(mapper, voxel: float) -> None:
    """Ray steps of a quarter voxel, jittered: no wood-grain stripes where the rays cross the voxel layers."""
    mapper.SetAutoAdjustSampleDistances(False)
    mapper.SetSampleDistance(0.25 * voxel)
    if hasattr(mapper, "SetUseJittering"):
        mapper.SetUseJittering(True)


def _clip_volume(actor, planes: list[SectionPlane]) -> None:
    """Remove the volume above each section plane (as the surface is clipped), so the cuts are visible."""
    from vtkmodules.vtkCommonDataModel import vtkPlane

    for section in planes:
        plane = vtkPlane()
        plane.SetOrigin(*section.origin)
        plane.SetNormal(*(-c for c in section.normal))  # the mapper keeps the side the normal points to
        actor.GetMapper().AddClippingPlane(plane)


def _opacity_function(clim, tf: TransferFunction):
    from vtkmodules.vtkCommonDataModel import vtkPiecewiseFunction

    lo, hi = clim
    span = hi - lo
    opacity = vtkPiecewiseFunction()
    opacity.AddPoint(lo - 0.02 * span, 0.0)  # the transparent marker for outside / undefined
    opacity.AddPoint(lo - 0.01 * span, 0.0)
    opacity.AddPoint(lo, float(tf.opacity_low))
    opacity.AddPoint(hi, float(tf.opacity_high))
    return opacity
