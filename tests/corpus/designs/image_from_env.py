# Corpus helper: an image plate read from the file named by WFAB_CORPUS_FILE.
import os

import wfab as wf

design = wf.image_plate(os.environ["WFAB_CORPUS_FILE"], size=(10, 10), thickness=1)
