"""Drawing a sampled design into a pyvista plotter: the surface coloured by an attribute, a volume
rendering with a transfer function, section planes showing the field on the cut, a colour bar in the
attribute's units and axes in mm. Shared by the off-screen preview and the web app.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .fields import AttributeEntry, display_scalars

AXES = {"x": 0, "y": 1, "z": 2}
NAN_GREY = "grey"
BAR = {"vertical": True, "position_x": 0.86, "position_y": 0.15, "height": 0.7, "width": 0.05, "n_labels": 5,
       "fmt": "%.4g", "color": "black", "title_font_size": 14, "label_font_size": 12}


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


def data_range(image, settings: SceneSettings) -> tuple[float, float]:
    """The scalar window: the transfer function's, else the range of the field inside the body."""
    values = np.asarray(image.point_data["value"])
    inside = (np.asarray(image.point_data["sdf"]) <= 0) & np.isfinite(values)
    lo, hi = (float(values[inside].min()), float(values[inside].max())) if inside.any() else (0.0, 1.0)
    lo = lo if settings.transfer.low is None else float(settings.transfer.low)
    hi = hi if settings.transfer.high is None else float(settings.transfer.high)
    start, stop = sorted(float(f) for f in settings.transfer.window)
    lo, hi = lo + start * (hi - lo), lo + stop * (hi - lo)
    return (lo, hi) if hi > lo else (lo - 0.5, lo + 0.5)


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


def _add_coloured(plotter, mesh, settings: SceneSettings, clim, bar: bool, lit: bool = True) -> None:
    """Add ``mesh`` coloured by the attribute; unlit meshes (cuts) show the colour map's exact colours."""
    if not mesh.n_points:
        return
    if "rgb" in mesh.point_data:
        plotter.add_mesh(mesh, scalars="rgb", rgb=True, lighting=lit)
    elif "value" in mesh.point_data:
        plotter.add_mesh(mesh, scalars="value", nan_color=NAN_GREY, cmap=settings.transfer.cmap, clim=clim,
                         show_scalar_bar=bar, scalar_bar_args={**BAR, "title": _bar_title(settings)}, lighting=lit)
    else:
        plotter.add_mesh(mesh, color="lightgrey", lighting=lit)


def draw_scene(plotter, image, settings: SceneSettings) -> None:
    """Replace the plotter's actors with the scene ``settings`` describes over the sampled ``image``."""
    plotter.clear_actors()
    for title in list(plotter.scalar_bars.keys()):
        plotter.remove_scalar_bar(title)
    if settings.entry is not None:
        display_scalars(image, settings.entry, settings.material)
    clim = data_range(image, settings) if "value" in image.point_data else None
    if settings.mode == "volume":
        _add_volume(plotter, image, settings, clim)
    else:
        surface = image.contour([0.0], scalars="sdf")
        _add_coloured(plotter, _clip_by(surface, settings.planes), settings, clim, bar=True)
    for plane in settings.planes:
        cut = image.slice(normal=plane.normal, origin=plane.origin)
        cut = cut.clip_scalar(scalars="sdf", value=0.0) if cut.n_points else cut
        _add_coloured(plotter, _clip_by(cut, settings.planes, skip=plane), settings, clim, bar=False, lit=False)
    if settings.axes:
        plotter.show_bounds(bounds=image.bounds, xtitle="x (mm)", ytitle="y (mm)", ztitle="z (mm)",
                            location="outer", font_size=10, color="black")


def _add_volume(plotter, image, settings: SceneSettings, clim) -> None:
    pv_image = image.copy(deep=False)
    inside = np.asarray(image.point_data["sdf"]) <= 0
    tf = settings.transfer
    if "rgb" in image.point_data:
        alpha = np.where(inside, int(255 * tf.opacity_high), 0).astype(np.uint8)
        pv_image.point_data["rgba"] = np.column_stack([np.asarray(image.point_data["rgb"]), alpha])
        _clip_volume(plotter.add_volume(pv_image, scalars="rgba", show_scalar_bar=False), settings.planes)
        return
    if clim is None:
        pv_image.point_data["geometry"] = np.where(inside, 1.0, 0.0).astype(np.float32)
        scalars, clim, bar = "geometry", (0.0, 1.0), False
    else:
        values = np.asarray(image.point_data["value"])
        sentinel = clim[0] - 0.02 * (clim[1] - clim[0])
        pv_image.point_data["volume"] = np.where(inside & np.isfinite(values), values, sentinel).astype(np.float32)
        scalars, bar = "volume", True
    actor = plotter.add_volume(pv_image, scalars=scalars, cmap=tf.cmap, clim=clim, show_scalar_bar=bar,
                               scalar_bar_args={**BAR, "title": _bar_title(settings)})
    actor.GetProperty().SetScalarOpacity(_opacity_function(clim, tf))
    actor.GetProperty().SetScalarOpacityUnitDistance(float(min(image.spacing)))
    _clip_volume(actor, settings.planes)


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
