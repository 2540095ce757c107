# Corpus: a design file with a syntax error.
import wfab as wf

design = wf.sphere(10
