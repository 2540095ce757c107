"""The controls of the design viewer's page (left-hand panel and the probe's click layer over the view).

Controls that do nothing for what is shown are disabled: the colour map and the scalar window without a
scalar attribute, the opacity ramp outside volume rendering, the material picker without fractions.
"""

from __future__ import annotations

from .webapp import SELECT_STYLE, options

PLANES = 3
SLIDER_STEPS = 1000
COLOUR_MAPS = ("viridis", "plasma", "coolwarm", "turbo", "gray")


class DesignPage:
    """Page building for :class:`~wfab.viewer.design_app.DesignApp` (needs ``html``, ``row`` and handlers)."""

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
            html.Pre("{{ chain }}", id="chain",
                     style="white-space: pre-wrap; overflow-wrap: anywhere; font-size: 11px;")

    def _attribute_controls(self) -> None:
        html = self.html
        with self.row("Attribute"):
            with html.Select(v_model=("attribute",), id="attribute", style=SELECT_STYLE):
                html.Option("{{ a.label }}", v_for="a in attributes", key="a.key", value=("a.key",))
        with html.Div(v_show="materials.length"):
            with self.row("Material"), html.Select(v_model=("material",), id="material", style=SELECT_STYLE):
                html.Option("{{ m }}", v_for="m in materials", key="m", value=("m",))
        with html.Div(v_show="colour_shown"):
            with self.row("Colour as"), html.Select(v_model=("colour_as",), id="colour_as", style=SELECT_STYLE):
                options(html, [("requested", "requested (the design)"),
                               ("printed", "predicted print (inkjet model)")])
        with self.row("Show"):
            with html.Select(v_model=("mode",), id="mode", style=SELECT_STYLE):
                options(html, [("surface", "surface"), ("volume", "volume rendering")])
        html.Div("{{ remote ? 'drawn on the server (while planes are dragged in the view)' : "
                 "'drawn in the browser: rotate and zoom there' }}", id="drawn_where",
                 style="font-size: 11px; color: #666; margin: 0 0 4px 96px;")
        self.camera_buttons()

    def _slider(self, label: str, name: str, maximum: int, text: str = "", disabled: str = "false") -> None:
        with self.row(label):
            self.html.Input(type="range", min=0, max=maximum, step=1, v_model_number=(name,), id=name,
                            style="flex: 1; min-width: 0;", disabled=(disabled,))
            if text:
                self.html.Span(text, style="min-width: 80px; font-size: 11px;")

    def _transfer_controls(self) -> None:
        html = self.html
        html.H4("Colour / transfer function", style="margin: 10px 0 2px 0;")
        with self.row("Colour map"), html.Select(v_model=("cmap",), id="cmap", disabled=("!scalar_shown",),
                                                 style=SELECT_STYLE):
            options(html, [(name, name) for name in COLOUR_MAPS])
        self._slider("Window low", "tf_low", 100, "{{ tf_low }} %", "!scalar_shown")
        self._slider("Window high", "tf_high", 100, "{{ tf_high }} %", "!scalar_shown")
        self._slider("Opacity low", "op_low", 100, "{{ op_low }} %", "mode !== 'volume'")
        self._slider("Opacity high", "op_high", 100, "{{ op_high }} %", "mode !== 'volume'")

    def _plane_controls(self) -> None:
        html = self.html
        html.H4("Section planes", style="margin: 10px 0 2px 0;")
        with self.row("Drag in view"):
            html.Input(type="checkbox", v_model=("drag_planes",), id="drag_planes")
            html.Span("(the view is then drawn on the server)", style="font-size: 11px; color: #666;")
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
        html.Div("{{ probe_point }}", id="probe_point", style="font-size: 12px; overflow-wrap: anywhere;")
        with html.Table(id="probe_table", style="font-size: 12px; table-layout: fixed; width: 100%;"):
            with html.Tr(v_for="r in probe_rows", key="r.name"):
                html.Td("{{ r.name }}", style="overflow-wrap: anywhere;")
                html.Td("{{ r.value }}", style="overflow-wrap: anywhere;")
        html.Div(v_text=("probe_json",), id="probe_json", style="display: none;")

    def _probe_overlay(self) -> None:
        camera = "(trame.refs.view && !remote) ? trame.refs.view.getCamera() : null"
        self.html.Div(v_show=("probe_on",), id="probe_overlay",
                      style="position: absolute; inset: 0; cursor: crosshair; z-index: 10;",
                      click=(self.probe_at_pixel, "[$event.offsetX, $event.offsetY, $event.target.clientWidth, "
                                                  f"$event.target.clientHeight, {camera}]"))
