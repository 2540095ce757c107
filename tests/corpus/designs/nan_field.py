# Corpus: a material-fraction field that is NaN everywhere.
import wfab as wf

design = wf.box((3, 2, 1)).with_attribute("volume_fractions", wf.fractions(agilus30=float("nan"), vero=1.0))
