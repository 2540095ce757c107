"""Sampled data as geometry and attributes: volumes, image stacks and meshes, their op in the design graph, their
readers and per-slab mesh inputs."""
