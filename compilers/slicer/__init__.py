"""Slicer projects (.3mf) for PrusaSlicer and OrcaSlicer with per-region settings from fields."""
