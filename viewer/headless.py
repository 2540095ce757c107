"""Off-screen rendering without an X display.

VTK's default render window on Linux is X11; on a headless machine it warns "bad X server connection" and
falls back. Choosing EGL (Mesa's software rasteriser when there is no GPU) before the first window is made
renders silently, the same pixels.
"""

from __future__ import annotations

import os
import sys

from wfab.errors import MissingDependencyError


def use_offscreen_backend() -> None:
    """Pick VTK's EGL render window when no display is available (no-op elsewhere or if already chosen)."""
    if not sys.platform.startswith("linux") or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


def import_pyvista():
    """``pyvista``, set up for headless use, or a :class:`MissingDependencyError` naming the package."""
    use_offscreen_backend()
    try:
        import pyvista
    except ImportError as error:  # pragma: no cover - pyvista is a core dependency
        raise MissingDependencyError("the preview needs pyvista", where="wfab.viewer",
                                     hint="pip install pyvista") from error
    pyvista.global_theme.allow_empty_mesh = True
    return pyvista


def import_trame():
    """The trame modules the web app uses, or a :class:`MissingDependencyError` naming the extra."""
    try:
        from trame.app import get_server
        from trame.ui.html import DivLayout
        from trame.widgets import html
        from trame.widgets import vtk as vtk_widgets
    except ImportError as error:
        raise MissingDependencyError("wfab view needs trame (the web app toolkit)", where="wfab.viewer",
                                     hint='pip install "wfab[view]"') from error
    from .trame_ids import install

    install()  # ids vtk.js can trust: never one VTK object's id for another (see .trame_ids)
    return get_server, DivLayout, html, vtk_widgets
