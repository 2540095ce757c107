# Corpus: an infinite translation.
import wfab as wf

design = wf.box((2, 2, 2)).translate((float("inf"), 0, 0))
