"""The web app shell shared by every ``wfab view`` page: a trame server, a two-column page (controls on the
left, a server-rendered VTK view on the right) and serving on localhost with the URL printed.

The view is rendered off-screen on the server (``VtkRemoteView``: images streamed to the browser), so it
works on headless machines and in any browser without WebGL.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable

from wfab.errors import OutputError

from .headless import import_pyvista, import_trame

PANEL_STYLE = ("width: 340px; min-width: 340px; overflow-y: auto; padding: 10px; font: 13px sans-serif; "
               "border-right: 1px solid #ccc; box-sizing: border-box;")
PAGE_STYLE = "display: flex; height: 100vh; margin: 0;"
VIEW_STYLE = "flex: 1; position: relative; min-width: 0;"
ROW_STYLE = "display: flex; align-items: center; gap: 6px; margin: 4px 0;"


class WebApp:
    """A trame server with one off-screen pyvista plotter shown as a remote view.

    Args:
        name: Server name (one per app in a process).
        title: Page title.
        window_size: Initial render size in pixels (the browser resizes it to the view's box).
    """

    def __init__(self, name: str, title: str, window_size: tuple[int, int] = (900, 700)):
        pv = import_pyvista()
        get_server, self._layout_class, self.html, self.vtk_widgets = import_trame()
        self.server = get_server(name, client_type="vue3")
        self.state, self.ctrl = self.server.state, self.server.controller
        self.state.trame__title = title
        self.plotter = pv.Plotter(off_screen=True, window_size=window_size)
        self.plotter.set_background("white")
        self.view = None

    def page(self, panel: Callable[[], None], overlay: Callable[[], None] | None = None) -> None:
        """Build the page: ``panel()`` adds the left-hand controls, ``overlay()`` elements over the view."""
        html = self.html
        with self._layout_class(self.server) as layout:
            layout.root.style = "margin: 0;"
            with html.Div(style=PAGE_STYLE):
                with html.Div(style=PANEL_STYLE, id="panel"):
                    panel()
                with html.Div(style=VIEW_STYLE, id="view"):
                    self.view = self.vtk_widgets.VtkRemoteView(self.plotter.ren_win, ref="view",
                                                               interactive_ratio=1, still_quality=95)
                    if overlay is not None:
                        overlay()

    def push(self) -> None:
        """Send a fresh image of the plotter to the browser."""
        self.plotter.render()
        if self.view is not None:
            self.view.update()

    def row(self, label: str):
        """A labelled row of controls (use as a context manager)."""
        div = self.html.Div(style=ROW_STYLE)
        with div:
            self.html.Span(label, style="min-width: 90px;")
        return div

    def layer_controls(self) -> None:
        """The layer scrubber (state ``layer`` over ``layers``) and its caption (``layer_text``)."""
        with self.row("Layer"):
            self.html.Input(type="range", min=0, max=("layers - 1",), step=1, v_model_number=("layer",), id="layer",
                            style="flex: 1;")
        self.html.Div("{{ layer_text }}", id="layer_text")

    def legend(self) -> None:
        """Colour swatches with names from state ``legend`` ([{name, colour}])."""
        html = self.html
        with html.Div(v_for="m in legend", key="m.name", style="display: flex; gap: 6px; align-items: center;"):
            html.Span(style=("{background: m.colour, width: '14px', height: '14px', border: '1px solid #888'}",))
            html.Span("{{ m.name }}")

    def camera_select(self) -> None:
        """The camera preset picker (state ``camera``: iso, top or front)."""
        with self.row("Camera"), self.html.Select(v_model=("camera",), id="camera"):
            options(self.html, [("iso", "isometric"), ("top", "top"), ("front", "front")])

    def watch_camera(self) -> None:
        """Move the camera when the preset picker changes."""
        from .preview import set_camera

        def move(camera, **_):
            set_camera(self.plotter, camera)
            self.push()

        self.state.change("camera")(move)

    def serve(self, port: int = 0, host: str = "127.0.0.1") -> None:
        """Serve until Ctrl-C or SIGTERM; prints ``wfab view: serving http://HOST:PORT/`` when ready."""
        def announce(**_):
            print(f"wfab view: serving http://{host}:{self.server.port}/ (Ctrl-C stops)", flush=True)

        self.ctrl.on_server_ready.add(announce)
        try:
            with _plain_argv():  # trame reads sys.argv for its own options; wfab's are not for it
                self.server.start(port=port, host=host, open_browser=False, show_connection_info=False,
                                  timeout=0)
        except OSError as error:
            raise OutputError(f"cannot serve on {host}:{port}: {error.strerror or error}", f"--port {port}",
                              "pick another --port, or 0 for any free port") from error
        finally:
            self.plotter.close()


@contextlib.contextmanager
def _plain_argv():
    saved = sys.argv
    sys.argv = saved[:1]
    try:
        yield
    finally:
        sys.argv = saved


def options(html, items: list[tuple[str, str]]) -> None:
    """``<option>`` elements for a static ``<select>``: (value, label) pairs."""
    for value, label in items:
        html.Option(label, value=value)
