# Corpus: an unbounded body (a half space) compiled to a grid.
import wfab as wf

design = wf.plane((0, 0, 1)).with_attribute("volume_fractions", wf.fractions(vero=1.0))
