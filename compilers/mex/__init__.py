"""Material extrusion: toolpaths from the SDF, gradient-informed G-code, serial sender."""
