# Corpus helper: a folder of slice images (WFAB_CORPUS_FILE) read as a volume at 1 mm spacing.
import os

import wfab as wf

design = wf.volume(os.environ["WFAB_CORPUS_FILE"], spacing=(1, 1, 1))
