"""Strut families: the folded chamber segments are the whole lattice (checked against the full lattice built
independently: node pairs, and scipy's Voronoi cells for Kelvin), the Warp kernel agrees on the CPU device,
and the density tables agree with Monte Carlo over the independent lattice."""

import itertools

import numpy as np
import pytest
from scipy.spatial import Voronoi, cKDTree

import wfab as wf
from wfab.design.geometry import Shape
from wfab.design.primitives import primitive_node
from wfab.lattices import families, family
from wfab.lattices.tables import density_table

STRUTS = families("strut")


def _grid_points(offsets, span=range(-1, 3)):
    return np.array([np.add(corner, o) for corner in itertools.product(span, repeat=3) for o in offsets], float)


def _pairs(nodes, length, keep=lambda a, b: True):
    tree = cKDTree(nodes)
    return [(nodes[i], nodes[j]) for i, j in tree.query_pairs(length + 1e-9)
            if abs(np.linalg.norm(nodes[i] - nodes[j]) - length) < 1e-9 and keep(nodes[i], nodes[j])]


def _is_corner(p):
    return np.allclose(p, np.round(p))


def _kelvin_edges():
    centres = _grid_points([(0, 0, 0), (0.5, 0.5, 0.5)], range(-2, 4))
    vor = Voronoi(centres)
    edges = set()
    for ridge in vor.ridge_vertices:
        if -1 in ridge:
            continue
        for a, b in zip(ridge, ridge[1:] + ridge[:1], strict=True):
            pa, pb = vor.vertices[a], vor.vertices[b]
            if np.all(pa > -1.01) and np.all(pa < 2.01) and np.all(pb > -1.01) and np.all(pb < 2.01):
                edges.add(tuple(sorted((tuple(np.round(pa, 9)), tuple(np.round(pb, 9))))))
    return [(np.array(a), np.array(b)) for a, b in edges]


def full_lattice(name):
    """Every strut (segment) of the lattice near the cell [0, 1)^3, from its definition."""
    return [(a, b) for a, b in _full_lattice(name) if np.all(np.abs((a + b) / 2 - 0.5) <= 1.0)]


def _full_lattice(name):
    corners = [(0, 0, 0)]
    faces = [(0.5, 0.5, 0), (0.5, 0, 0.5), (0, 0.5, 0.5)]
    if name == "simple_cubic":
        return _pairs(_grid_points(corners), 1.0)
    if name == "bcc":
        return _pairs(_grid_points(corners + [(0.5, 0.5, 0.5)]), np.sqrt(3) / 2)
    if name == "fcc":
        return _pairs(_grid_points(corners + faces), np.sqrt(0.5), lambda a, b: _is_corner(a) != _is_corner(b))
    if name == "octet":
        return _pairs(_grid_points(corners + faces), np.sqrt(0.5))
    assert name == "kelvin"
    return _kelvin_edges()


def brute_distance(points, segments):
    a = np.array([s[0] for s in segments])
    b = np.array([s[1] for s in segments])
    best = np.full(len(points), np.inf)
    for start in range(0, len(points), 500):
        p = points[start:start + 500, None, :]
        ba = b - a
        t = np.clip(np.einsum("pnk,nk->pn", p - a, ba) / np.einsum("nk,nk->n", ba, ba), 0, 1)
        d = np.linalg.norm(p - a - t[..., None] * ba, axis=2).min(axis=1)
        best[start:start + 500] = d
    return best


@pytest.mark.parametrize("name", STRUTS)
def test_chamber_segments_are_the_whole_lattice(name, rng):
    u = rng.uniform(-3.0, 3.0, (3000, 3))
    folded = family(name).reference(u)
    brute = brute_distance(u - np.floor(u), full_lattice(name))
    assert np.abs(folded - brute).max() < 1e-9


@pytest.mark.parametrize("name", STRUTS)
def test_strut_primitive_kernel_matches_the_full_lattice(name, rng):
    cell, diameter = 6.0, 0.9
    shape = Shape(primitive_node(f"{name}_struts", (cell, diameter))) & wf.box(40.0)
    points = rng.uniform(-15.0, 15.0, (2000, 3))
    sampled = wf.sample(shape, points, [], device="cpu").sdf
    u = points / cell
    expected = brute_distance(u - np.floor(u), full_lattice(name)) * cell - diameter / 2
    assert np.abs(sampled - expected).max() < 2e-5 * cell


@pytest.mark.parametrize("name", STRUTS)
def test_density_table_matches_monte_carlo_over_the_full_lattice(name, rng):
    ratios, density = density_table(name, "struts")
    segments = full_lattice(name)
    u = rng.random((30000, 3))
    distance = brute_distance(u, segments)
    for index in (5, 10, 15):
        measured = np.mean(distance <= ratios[index] / 2)
        sigma = np.sqrt(measured * (1 - measured) / len(u))
        assert abs(measured - density[index]) < 4 * sigma + 0.004 * density[index], (ratios[index], measured)


@pytest.mark.parametrize("name", STRUTS)
def test_thin_struts_follow_strut_length_per_cell(name):
    """rho ~ (strut length per cell) pi r^2 for thin struts (node overlaps make it a little less)."""
    length = {"simple_cubic": 3.0, "bcc": 4 * np.sqrt(3), "fcc": 6 * np.sqrt(2), "octet": 12 * np.sqrt(2),
              "kelvin": 6 * np.sqrt(2)}[name]
    total = sum(np.linalg.norm(np.subtract(b, a)) for a, b in full_lattice(name)
                if np.all(np.add(a, b) / 2 >= 0) and np.all(np.add(a, b) / 2 < 1))
    assert total == pytest.approx(length, rel=1e-6)
    ratios, density = density_table(name, "struts")
    thin = density[5] / (length * np.pi * (ratios[5] / 2) ** 2)
    assert 0.8 < thin < 1.01
