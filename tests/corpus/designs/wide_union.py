# Corpus: a union of 100 000 spheres (a graph 100 000 nodes wide).
import wfab as wf

design = wf.union(*[wf.sphere(0.5).translate((i * 1e-3, 0, 0)) for i in range(100_000)])
