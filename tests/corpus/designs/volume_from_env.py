# Corpus helper: a volume read from the file named by WFAB_CORPUS_FILE (each bad file is tried through it).
import os

import wfab as wf

design = wf.volume(os.environ["WFAB_CORPUS_FILE"])
