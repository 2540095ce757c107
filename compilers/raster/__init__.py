"""Per-material raster stacks (greyscale TIFF/PNG per material and layer) for open inkjet RIPs."""
