"""Compile services every target shares: colour maths, materials, fidelity, image and archive writers."""
