# Corpus: a graph 100 000 nodes deep (a chain of translations).
import wfab as wf

design = wf.box((2, 2, 2))
for _ in range(100_000):
    design = design.translate((1e-6, 0, 0))
