"""``wfab view DESIGN``: the design in the browser — surface or volume rendering coloured by an attribute,
up to three section planes (sliders, or dragged in the view), a probe that shows every attribute at a
clicked point (the values :func:`wfab.sample` gives) and marks where it landed, and, with a target, the
realization attributes and the translation chain.

Every tab is a session of its own (controls, camera, probe); all share one :class:`~.sampler.SharedSampling`,
which samples a coarse grid and then a finer one in the background while the page is served and shows its
progress in every tab. The surface and the volume rendering, with their section cuts, are drawn in the
browser (rotation and zoom there, at display rate); dragging planes in the view is drawn on the server.
"""

from __future__ import annotations

import asyncio
import json

import numpy as np

from wfab.kernels.sampling import prepare_grid_sampling

from .axes3d import axis_geometry, camera_basis
from .colourbar import bar_for_page
from .design_page import PLANES, SLIDER_STEPS, DesignPage
from .fields import DesignFields, ProbeResult
from .headless import import_pyvista
from .preview import set_camera
from .printed import MODEL_NAME
from .sampler import SharedSampling
from .scene import AXES, SceneSettings, SectionPlane, TransferFunction, draw_scene
from .sessions import SessionHost
from .webapp import WebApp

MARKER_COLOUR = "#ff2d95"  # the probe marker: a colour no colour map here uses


def format_value(value: list[float] | None, materials: tuple[str, ...] = ()) -> str:
    """A probe value as text: ``undefined``, one number, or the components (named for fractions)."""
    if value is None:
        return "undefined"
    if materials:
        return ", ".join(f"{m} {v:.4g}" for m, v in zip(materials, value, strict=True))
    return f"{value[0]:.6g}" if len(value) == 1 else "(" + ", ".join(f"{v:.4g}" for v in value) + ")"


def design_host(fields: DesignFields, coarse: int = 48, fine: int = 128) -> SessionHost:
    """The server for ``wfab view DESIGN``: one :class:`DesignApp` per tab over one shared sampling."""
    prepare_grid_sampling(fields.viewed, [e.key for e in fields.entries], fields.device)  # compiles meanwhile
    import_pyvista()  # here, not first in the sampling thread while a tab's session imports it too
    sampling = SharedSampling(fields, coarse, fine)
    return SessionHost(lambda: DesignApp(fields, sampling), on_start=sampling.start)


class DesignApp(DesignPage, WebApp):
    """One tab of the design viewer.

    Args:
        fields: The design prepared for viewing (optionally resolved for a target).
        sampling: The sampling shared by every tab.
    """

    def __init__(self, fields: DesignFields, sampling: SharedSampling):
        super().__init__("wfab-design", "wfab view: design")
        self.fields, self.sampling = fields, sampling
        self.image, self.probed, self.axes_basis = None, None, None
        self.bounds = [np.asarray(b, dtype=float) for b in fields.viewed.bounds()]
        self._init_state()
        self.page(self._panel, self._probe_overlay)
        planes = [f"plane{i}_{k}" for i in range(PLANES) for k in ("on", "axis", "pos")]
        self.state.change("attribute", "material", "colour_as", "mode", "cmap", "tf_low", "tf_high", "op_low",
                          "op_high", "drag_planes", *planes)(self.redraw)
        set_camera(self.plotter, "iso")
        sampling.listeners.add(self._sampling_changed)
        self._sampling_changed(image=sampling.image is not None)

    def _init_state(self) -> None:
        state = self.state
        first = next((e.key for e in self.fields.entries if e.role == "design"), "")
        state.attributes = [{"key": "", "label": "geometry only"}] + \
            [{"key": e.key, "label": e.label} for e in self.fields.entries]
        state.update({"attribute": first, "material": "", "materials": [], "mode": "surface", "cmap": "viridis",
                      "tf_low": 0, "tf_high": 100, "op_low": 5, "op_high": 60, "camera": "iso",
                      "chain": self.fields.chain, "status": "", "scalar_shown": False, "colour_shown": False,
                      "colour_as": "requested",
                      "probe_on": False, "probe_point": "", "probe_rows": [], "probe_json": "",
                      "plane_mm": ["", "", ""], "drag_planes": False, "caption": self._caption()})
        for i in range(PLANES):
            state[f"plane{i}_on"], state[f"plane{i}_axis"] = False, "xyz"[(2 - i) % 3]
            state[f"plane{i}_pos"] = SLIDER_STEPS // 2

    def _caption(self, out_of_gamut: float | None = None) -> str:
        lo, hi = self.bounds
        extents = ", ".join(f"{a} {lo[i]:.4g} to {hi[i]:.4g}" for i, a in enumerate("xyz"))
        caption = f"design box (outline) in mm: {extents}"
        if out_of_gamut is not None:
            caption += (f" · predicted print ({MODEL_NAME}); hatched grey: out of gamut (> 3 ΔE00), "
                        f"{100 * out_of_gamut:.1f} % of the points seen")
        return caption

    # -- sampling ------------------------------------------------------------------------------------------

    def _sampling_changed(self, image: bool) -> None:
        """The shared sampling moved on: show its progress; draw the new grid when there is one."""
        sampling = self.sampling
        with self.state:
            self.state.status = sampling.status
            self.state.busy = sampling.status if sampling.busy else ""
            self.state.progress = sampling.fraction if sampling.busy else -1
            if image and sampling.image is not None:
                self.image = sampling.image.copy(deep=False)  # this tab's display arrays, the samples shared
                self.redraw()

    def has_scene(self) -> bool:
        return self.image is not None

    def close(self) -> None:
        self.sampling.listeners.discard(self._sampling_changed)
        super().close()

    # -- state and drawing -------------------------------------------------------------------------------

    def plane(self, index: int) -> SectionPlane:
        """Section plane ``index`` (enabled or not) in mm, from its axis and slider."""
        axis = str(self.state[f"plane{index}_axis"])
        lo, hi = self.bounds[0][AXES[axis]], self.bounds[1][AXES[axis]]
        return SectionPlane(axis, lo + (hi - lo) * float(self.state[f"plane{index}_pos"]) / SLIDER_STEPS)

    def planes(self) -> list[SectionPlane]:
        """The enabled section planes, in mm (and their captions in state ``plane_mm``)."""
        planes = [self.plane(i) for i in range(PLANES)]
        self.state.plane_mm = [f"{p.axis} = {p.position:.2f} mm" for p in planes]
        return [p for i, p in enumerate(planes) if self.state[f"plane{i}_on"]]

    def settings(self) -> SceneSettings:
        """The scene the controls describe."""
        state = self.state
        entry = self.fields.entry(state.attribute) if state.attribute else None
        state.materials = list(entry.materials) if entry is not None else []
        if state.materials and state.material not in state.materials:
            state.material = state.materials[0]
        material = state.material if state.material in state.materials else None
        state.scalar_shown = entry is not None and not entry.is_colour
        state.colour_shown = entry is not None and entry.is_colour
        transfer = TransferFunction(window=(float(state.tf_low) / 100, float(state.tf_high) / 100),
                                    opacity_low=float(state.op_low) / 100, opacity_high=float(state.op_high) / 100,
                                    cmap=str(state.cmap))
        return SceneSettings(entry, material, str(state.mode), self.planes(), transfer, axes=bool(state.remote),
                             printed=bool(state.colour_shown) and state.colour_as == "printed")

    def needs_server(self) -> bool:
        """Whether the server must draw the view: only to drag planes in it (VTK's plane widgets); the surface
        and the volume (cut in its data by the section planes) are drawn in the browser."""
        return bool(self.state.drag_planes)

    def redraw(self, **_) -> None:
        """Redraw the scene from the current controls and send it to the browser."""
        state = self.state
        state.remote = self.needs_server()
        if self.image is None:
            return
        camera = self.plotter.camera_position
        settings = self.settings()
        state.bar = bar_for_page(draw_scene(self.plotter, self.image, settings))
        state.caption = self._caption(settings.out_of_gamut if settings.printed else None)
        if not state.remote:
            self._outline()
        self._marker()
        self._plane_widgets()
        if self.framed:
            self.plotter.camera_position = camera
        self.push()
        if not self.framed:  # the first picture: frame the object with the chosen preset
            self.frame()

    def _outline(self) -> None:
        """The design's box, with axes in mm facing the last camera preset (drawn in the browser)."""
        import pyvista as pv

        lo, hi = self.bounds
        bounds = (lo[0], hi[0], lo[1], hi[1], lo[2], hi[2])
        self.plotter.add_mesh(pv.Box(bounds=bounds).outline(), color="#888888", lighting=False, pickable=False)
        labels, ticks = axis_geometry(bounds, self.axes_basis or camera_basis(self.plotter))
        for mesh in (labels, ticks):
            if mesh.n_points:
                self.plotter.add_mesh(mesh, color="#333333", lighting=False, pickable=False)

    def camera_moved(self) -> None:
        """A preset was applied: turn the axis labels to face it."""
        self.axes_basis = camera_basis(self.plotter)
        if self.image is not None and not self.state.remote:
            self.redraw()

    def _marker(self) -> None:
        """A small sphere where the last probe landed."""
        if self.probed is None:
            return
        import pyvista as pv

        radius = 0.02 * float(np.linalg.norm(self.bounds[1] - self.bounds[0]))
        self.plotter.add_mesh(pv.Sphere(radius=radius, center=self.probed), color=MARKER_COLOUR, pickable=False,
                              lighting=False, name="probe_marker")

    def _plane_widgets(self) -> None:
        """One draggable plane in the view per enabled section plane (when "drag in the view" is on)."""
        self.plotter.clear_plane_widgets()
        if not self.state.drag_planes:
            return
        for i in range(PLANES):
            if self.state[f"plane{i}_on"]:
                plane = self.plane(i)
                self.plotter.add_plane_widget(lambda normal, origin, i=i: self._dragged(i, origin),
                                              normal=plane.axis, origin=plane.origin, assign_to_axis=plane.axis,
                                              bounds=self.image.bounds, normal_rotation=False, tubing=False,
                                              implicit=True, outline_translation=False, color="black")

    def _dragged(self, index: int, origin) -> None:
        """A plane was dragged in the view: move its slider (after this VTK event has finished)."""
        axis = AXES[str(self.state[f"plane{index}_axis"])]
        lo, hi = self.bounds[0][axis], self.bounds[1][axis]
        steps = int(round(np.clip((origin[axis] - lo) / max(hi - lo, 1e-12), 0, 1) * SLIDER_STEPS))

        def move() -> None:
            with self.state:
                self.state[f"plane{index}_pos"] = steps

        asyncio.get_event_loop().call_soon(move)

    # -- probe ---------------------------------------------------------------------------------------------

    def probe_at_pixel(self, x: float, y: float, width: float, height: float, camera: dict | None = None) -> None:
        """Probe where the view was clicked (pixel ``x, y`` of a ``width`` x ``height`` box, origin top left).

        ``camera`` is the browser's camera when the browser draws the view; the server's render window then
        takes the view's size, so the pick ray is the one through the clicked pixel.
        """
        from vtkmodules.vtkRenderingCore import vtkCellPicker

        if self.image is None:
            return
        if camera:
            self.client_camera(camera)
            self.plotter.ren_win.SetSize(max(int(width), 1), max(int(height), 1))
        w, h = self.plotter.ren_win.GetSize()
        picker = vtkCellPicker()
        picker.SetTolerance(0.0005)
        if not picker.Pick(x * w / max(width, 1), h - y * h / max(height, 1), 0, self.plotter.renderer):
            self.state.probe_point, self.state.probe_rows = "no surface under the pointer", []
            return
        point = np.asarray(picker.GetPickPosition())
        ray = point - np.asarray(self.plotter.camera.position)
        step = 0.5 * float(min(self.image.spacing))  # half a voxel into the body, past the sampled surface
        self.show_probe(self.fields.probe(point + step * ray / max(np.linalg.norm(ray), 1e-12)))

    def probe_typed(self, text: str) -> None:
        """Probe the point typed in the x, y, z box (``text``: three numbers in mm)."""
        try:
            point = [float(v) for v in str(text).replace(",", " ").split()]
        except ValueError:
            point = []
        if len(point) != 3:
            self.state.probe_point, self.state.probe_rows = "type three numbers in mm: x, y, z", []
            return
        self.show_probe(self.fields.probe(point))

    def show_probe(self, result: ProbeResult) -> None:
        """Show a probe result in the table (and as JSON for scripts), and mark the point in the view."""
        state = self.state
        x, y, z = result.point
        inside = "inside" if result.sdf <= 0 else "outside"
        state.probe_point = f"({x:.4f}, {y:.4f}, {z:.4f}) mm: sdf {result.sdf:.4g} mm, {inside}"
        state.probe_rows = [{"name": e.label, "value": format_value(result.values[e.key], e.materials)}
                            for e in self.fields.entries]
        state.probe_json = json.dumps({"point": result.point, "sdf": result.sdf, "values": result.values})
        self.probed = tuple(float(c) for c in result.point)
        self.redraw()

