# Corpus: a box of zero size.
import wfab as wf

design = wf.box((0, 2, 2))
