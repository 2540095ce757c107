# Corpus: inside-out geometry (a box with a negative size).
import wfab as wf

design = wf.box((-2, 2, 2))
