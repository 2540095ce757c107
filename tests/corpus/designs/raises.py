# Corpus: a design file that raises while it is loaded.
import wfab as wf

radius = {"a": 1}["b"]
design = wf.sphere(radius)
