"""Off-screen preview of a design: the surface (or a section through it) coloured by an attribute, with a
colour bar in the attribute's units and axes in mm, written to PNG — or shown in an interactive window.

Colouring: scalar attributes through a colour map; ``color_rgba`` / ``color_rgb`` as their own colours;
fractions by the fraction of one material (``material=``, default the first); vec3 by magnitude. Where the
attribute is undefined inside the body the surface is grey.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from wfab.errors import DesignError, OutputError
from wfab.kernels.sampling import prepare_grid_sampling

from .colourbar import bar_strip
from .fields import DesignFields, display_scalars
from .headless import import_pyvista
from .scene import SceneSettings, SectionPlane, draw_scene

VIEWS = ("iso", "top", "front", "section")


def preview_grid(design, attribute: str | None = None, resolution: int = 96, material: str | None = None):
    """A ``pyvista.ImageData`` with point data ``sdf`` and (if asked) ``value`` (or ``rgb`` for colours)."""
    fields = DesignFields(design, device="cpu")
    entry = fields.entry(attribute) if attribute else None
    image = fields.sample_image(resolution, [entry.key] if entry else [])
    if entry is not None:
        display_scalars(image, entry, material)
    return image


def scene_for_view(fields: DesignFields, attribute: str | None, material: str | None, view: str) -> SceneSettings:
    """Scene settings for a named view; ``section`` cuts the body at its centre perpendicular to y."""
    if view not in VIEWS:
        raise DesignError(f"unknown preview view {view!r}", where="--view", hint=f"views: {', '.join(VIEWS)}")
    entry = fields.entry(attribute) if attribute else None
    planes = []
    if view == "section":
        lo, hi = fields.viewed.bounds()
        planes.append(SectionPlane("y", float(lo[1] + hi[1]) / 2))
    return SceneSettings(entry=entry, material=material, planes=planes)


CAMERA_MARGIN = 0.85  # zoom after fitting the bounds, so the axis labels round the object stay in the picture
BAR_WIDTH = 160  # px: the colour bar's strip on the right of a PNG preview


def set_camera(plotter, view: str) -> None:
    """Point the camera: ``top`` looks down -z (x to the right), ``front`` along +y, others isometric."""
    if view == "top":
        plotter.view_xy()
    elif view == "front":
        plotter.view_xz()
    else:
        plotter.view_isometric()
    plotter.camera.zoom(CAMERA_MARGIN)


def render_preview(design, out: str | Path, attribute: str | None = None, resolution: int = 96,
                   material: str | None = None, window_size: tuple[int, int] = (900, 600),
                   show: bool = False, view: str = "iso") -> Path | None:
    """Render the preview to ``out`` (PNG, off-screen), or open an interactive window with ``show``.

    The sampling kernel compiles (or loads) in the background while pyvista and VTK are imported."""
    out = Path(out)
    if not show and not out.parent.is_dir():
        raise OutputError("preview folder does not exist", str(out.parent), "create it first")
    fields = DesignFields(design)
    settings = scene_for_view(fields, attribute, material, view)
    keys = [settings.entry.key] if settings.entry else []
    prepare_grid_sampling(fields.viewed, keys, fields.device)
    pv = import_pyvista()
    image = fields.sample_image(resolution, keys)
    width, height = window_size
    scene_width = width - BAR_WIDTH if not show else width
    plotter = pv.Plotter(off_screen=not show, window_size=(scene_width, height))
    plotter.set_background("white")
    bar = draw_scene(plotter, image, settings)
    set_camera(plotter, view)
    if show:
        plotter.show()
        return None
    pixels = plotter.screenshot(return_img=True)[..., :3]
    plotter.close()
    strip = bar_strip(bar, height, BAR_WIDTH) if bar is not None else np.full((height, BAR_WIDTH, 3), 255, np.uint8)
    partial = out.with_name(f".{out.name}.partial.png")
    Image.fromarray(np.hstack([pixels, strip]).astype(np.uint8)).save(partial)
    partial.replace(out)
    return out

