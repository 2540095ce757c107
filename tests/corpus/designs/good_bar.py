# Corpus helper: a small valid design (used with bad options and bad output folders).
import wfab as wf

design = wf.box((3, 2, 1)).with_attribute("volume_fractions", wf.fractions(agilus30=0.5, vero=0.5))
