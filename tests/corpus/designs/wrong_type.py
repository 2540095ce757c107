# Corpus: `design` is not a wfab shape.
design = "a sphere, please"
