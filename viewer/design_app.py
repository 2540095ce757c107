"""``wfab view DESIGN``: the design in the browser — surface or volume rendering coloured by an attribute,
up to three section planes (sliders, or dragged in the view), a probe that shows every attribute at a
clicked point (the values :func:`wfab.sample` gives), and, with a target, the realization attributes and
the translation chain.

The first picture comes from a coarse sampling; a finer one is sampled in a background thread after the
page is served and replaces it when done, so the view never waits for a full-resolution sampling.
"""

from __future__ import annotations

import asyncio
import json

import numpy as np

from .fields import DesignFields, ProbeResult
from .preview import set_camera
from .scene import AXES, SceneSettings, SectionPlane, TransferFunction, draw_scene
from .webapp import WebApp, options

PLANES = 3
SLIDER_STEPS = 1000
COLOUR_MAPS = ("viridis", "plasma", "coolwarm", "turbo", "gray")


def format_value(value: list[float] | None, materials: tuple[str, ...] = ()) -> str:
    """A probe value as text: ``undefined``, one number, or the components (named for fractions)."""
    if value is None:
        return "undefined"
    if materials:
        return ", ".join(f"{m} {v:.4g}" for m, v in zip(materials, value, strict=True))
    return f"{value[0]:.6g}" if len(value) == 1 else "(" + ", ".join(f"{v:.4g}" for v in value) + ")"


class DesignApp(WebApp):
    """The design viewer.

    Args:
        fields: The design prepared for viewing (optionally resolved for a target).
        coarse: Voxels along the longest side of the first sampling.
        fine: Voxels along the longest side of the refined sampling (<= coarse: no refinement).
    """

    def __init__(self, fields: DesignFields, coarse: int = 48, fine: int = 128):
        super().__init__("wfab-design", "wfab view: design")
        self.fields, self.fine = fields, fine
        self.image = fields.sample_image(coarse)
        self.resolution = coarse
        self.bounds = [np.asarray(b, dtype=float) for b in fields.viewed.bounds()]
        self._init_state(coarse)
        self.page(self._panel, self._probe_overlay)
        planes = [f"plane{i}_{k}" for i in range(PLANES) for k in ("on", "axis", "pos")]
        self.state.change("attribute", "material", "mode", "cmap", "tf_low", "tf_high", "op_low", "op_high",
                          "drag_planes", *planes)(self.redraw)
        self.watch_camera()
        self.ctrl.on_server_ready.add(self._refine_later)
        self.redraw()
        set_camera(self.plotter, "iso")

    # -- state and drawing -------------------------------------------------------------------------------

    def _init_state(self, coarse: int) -> None:
        state = self.state
        first = next((e.key for e in self.fields.entries if e.role == "design"), "")
        state.attributes = [{"key": "", "label": "geometry only"}] + \
            [{"key": e.key, "label": e.label} for e in self.fields.entries]
        state.update({"attribute": first, "material": "", "materials": [], "mode": "surface", "cmap": "viridis",
                      "tf_low": 0, "tf_high": 100, "op_low": 5, "op_high": 60, "camera": "iso",
                      "chain": self.fields.chain, "status": f"coarse sampling: {coarse} voxels on the longest side",
                      "probe_on": False, "probe_point": "", "probe_rows": [], "probe_json": "",
                      "plane_mm": ["", "", ""], "drag_planes": False})
        for i in range(PLANES):
            state[f"plane{i}_on"], state[f"plane{i}_axis"] = False, "xyz"[(2 - i) % 3]
            state[f"plane{i}_pos"] = SLIDER_STEPS // 2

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
        transfer = TransferFunction(window=(float(state.tf_low) / 100, float(state.tf_high) / 100),
                                    opacity_low=float(state.op_low) / 100, opacity_high=float(state.op_high) / 100,
                                    cmap=str(state.cmap))
        return SceneSettings(entry, material, str(state.mode), self.planes(), transfer)

    def redraw(self, **_) -> None:
        """Redraw the scene from the current controls and push the image."""
        camera = self.plotter.camera_position
        settings = self.settings()
        draw_scene(self.plotter, self.image, settings)
        self._plane_widgets()
        self.plotter.camera_position = camera
        self.push()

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

    def _refine_later(self, **_) -> None:
        if self.fine > self.resolution:
            asyncio.get_event_loop().create_task(self._refine())

    async def _refine(self) -> None:
        with self.state:
            self.state.status = f"coarse sampling shown; refining to {self.fine} voxels on the longest side"
        image = await asyncio.to_thread(self.fields.sample_image, self.fine)
        with self.state:
            self.image, self.resolution = image, self.fine
            self.state.status = f"refined: {self.fine} voxels on the longest side"
            self.redraw()

    # -- probe ---------------------------------------------------------------------------------------------

    def probe_at_pixel(self, x: float, y: float, width: float, height: float) -> None:
        """Probe where the view was clicked (pixel ``x, y`` of a ``width`` x ``height`` box, origin top left)."""
        from vtkmodules.vtkRenderingCore import vtkCellPicker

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
        """Show a probe result in the table (and as JSON for scripts)."""
        state = self.state
        x, y, z = result.point
        inside = "inside" if result.sdf <= 0 else "outside"
        state.probe_point = f"({x:.4f}, {y:.4f}, {z:.4f}) mm: sdf {result.sdf:.4g} mm, {inside}"
        state.probe_rows = [{"name": e.label, "value": format_value(result.values[e.key], e.materials)}
                            for e in self.fields.entries]
        state.probe_json = json.dumps({"point": result.point, "sdf": result.sdf, "values": result.values})

    # -- page ------------------------------------------------------------------------------------------------

    def _panel(self) -> None:
        html = self.html
        html.H3("wfab view", style="margin: 0 0 6px 0;")
        html.Div("{{ status }}", id="status", style="color: #555; margin-bottom: 6px;")
        self._attribute_controls()
        self._transfer_controls()
        self._plane_controls()
        self._probe_controls()
        with html.Div(v_if="chain"):
            html.H4("Translation chain", style="margin: 10px 0 2px 0;")
            html.Pre("{{ chain }}", id="chain", style="white-space: pre-wrap; font-size: 11px;")

    def _attribute_controls(self) -> None:
        html = self.html
        with self.row("Attribute"):
            with html.Select(v_model=("attribute",), id="attribute"):
                html.Option("{{ a.label }}", v_for="a in attributes", key="a.key", value=("a.key",))
        with self.row("Material"), html.Select(v_model=("material",), id="material", v_if="materials.length"):
            html.Option("{{ m }}", v_for="m in materials", key="m", value=("m",))
        with self.row("Show"):
            with html.Select(v_model=("mode",), id="mode"):
                options(html, [("surface", "surface"), ("volume", "volume rendering")])
        self.camera_select()

    def _slider(self, label: str, name: str, maximum: int, text: str = "") -> None:
        with self.row(label):
            self.html.Input(type="range", min=0, max=maximum, step=1, v_model_number=(name,), id=name,
                            style="flex: 1;")
            if text:
                self.html.Span(text, style="min-width: 80px; font-size: 11px;")

    def _transfer_controls(self) -> None:
        html = self.html
        html.H4("Colour / transfer function", style="margin: 10px 0 2px 0;")
        with self.row("Colour map"), html.Select(v_model=("cmap",), id="cmap"):
            options(html, [(name, name) for name in COLOUR_MAPS])
        self._slider("Window low", "tf_low", 100, "{{ tf_low }} %")
        self._slider("Window high", "tf_high", 100, "{{ tf_high }} %")
        self._slider("Opacity low", "op_low", 100, "{{ op_low }} %")
        self._slider("Opacity high", "op_high", 100, "{{ op_high }} %")

    def _plane_controls(self) -> None:
        html = self.html
        html.H4("Section planes", style="margin: 10px 0 2px 0;")
        with self.row("Drag in view"):
            html.Input(type="checkbox", v_model=("drag_planes",), id="drag_planes")
        for i in range(PLANES):
            with self.row(f"Plane {i + 1}"):
                html.Input(type="checkbox", v_model=(f"plane{i}_on",), id=f"plane{i}_on")
                with html.Select(v_model=(f"plane{i}_axis",), id=f"plane{i}_axis"):
                    options(html, [(a, f"{a} normal") for a in "xyz"])
            self._slider("", f"plane{i}_pos", SLIDER_STEPS, f"{{{{ plane_mm[{i}] }}}}")

    def _probe_controls(self) -> None:
        html = self.html
        html.H4("Probe", style="margin: 10px 0 2px 0;")
        with self.row("Click to probe"):
            html.Input(type="checkbox", v_model=("probe_on",), id="probe_on")
        with self.row("At x, y, z"):
            html.Input(v_model=("probe_input", ""), id="probe_input", style="width: 130px;")
            html.Button("probe", click=(self.probe_typed, "[probe_input]"), id="probe_button")
        html.Div("{{ probe_point }}", id="probe_point", style="font-size: 12px;")
        with html.Table(id="probe_table", style="font-size: 12px;"):
            with html.Tr(v_for="r in probe_rows", key="r.name"):
                html.Td("{{ r.name }}")
                html.Td("{{ r.value }}")
        html.Div(v_text=("probe_json",), id="probe_json", style="display: none;")

    def _probe_overlay(self) -> None:
        self.html.Div(v_show=("probe_on",), id="probe_overlay",
                      style="position: absolute; inset: 0; cursor: crosshair; z-index: 10;",
                      click=(self.probe_at_pixel, "[$event.offsetX, $event.offsetY, "
                                                  "$event.target.clientWidth, $event.target.clientHeight]"))
