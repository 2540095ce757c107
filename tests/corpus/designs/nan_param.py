# Corpus: a NaN size.
import wfab as wf

design = wf.sphere(float("nan"))
