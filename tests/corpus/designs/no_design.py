# Corpus: the file never sets `design`.
import wfab as wf

part = wf.sphere(3)
