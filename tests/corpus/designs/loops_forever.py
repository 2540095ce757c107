# Corpus: a design file that never finishes loading (the loader's timeout stops it).
import wfab as wf

while True:
    pass
design = wf.sphere(1)
