# Corpus helper: a mesh read from the file named by WFAB_CORPUS_FILE.
import os

import wfab as wf

design = wf.mesh(os.environ["WFAB_CORPUS_FILE"])
