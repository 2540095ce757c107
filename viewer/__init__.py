"""Preview of designs and compiled output (``wfab.viewer``): off-screen PNG renders (surface, section,
volume), and ``wfab view``, a browser app on trame for designs, slice stacks and G-code."""

from .fields import DesignFields
from .gcode import read_gcode
from .preview import preview_grid, render_preview
from .stack import read_stack

__all__ = ["DesignFields", "preview_grid", "read_gcode", "read_stack", "render_preview"]
