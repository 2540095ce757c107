"""The saturation depth of fields of D (wfab.analysis.depth_range): where a graded attribute stops depending on D."""

import math

import pytest

import wfab as wf
from wfab.analysis.depth_range import RELATIVE_MARGIN, saturation_depth

BOX = ((-8.0, -8.0, -23.0), (8.0, 8.0, 23.0))


def depth(field, box=None, limit=100.0):
    return saturation_depth(wf.as_field(field).node, box, limit)


def widened(value: float) -> float:
    return pytest.approx(value * (1 + RELATIVE_MARGIN), rel=1e-6, abs=1e-5)


def test_a_clamped_ramp_saturates_where_the_clamp_does():
    assert depth(wf.clamp(45.0 - 8.0 * wf.D, 45.0, 85.0)) == widened(5.0)
    assert depth(wf.clamp(-wf.D / 2.0, 0.0, 1.0)) == widened(2.0)
    assert depth(wf.min(wf.max(-wf.D, 0.5), 3.0)) == widened(3.0)


def test_fields_that_keep_depending_on_depth_have_none():
    assert depth(30.0 - 10.0 * wf.D) is None
    assert depth(wf.sin(wf.D)) is None
    assert depth(wf.clamp(-wf.D, 0.0, 1.0) + 1e-3 * wf.D) is None
    assert depth(wf.clamp(-wf.D, 0.0, 1000.0), limit=50.0) is None  # beyond the deepest point considered


def test_coordinates_are_bounded_by_the_body_box():
    shifted = wf.clamp(45.0 - 8.0 * wf.D + wf.X, 45.0, 85.0)
    assert depth(shifted) is None  # X unbounded: no depth suffices
    assert depth(shifted, BOX) == widened(6.0)  # X >= -8 inside the body
    assert depth(wf.clamp(-wf.D, 0.0, 1.0) * wf.X) == widened(1.0)  # D-free factor: fixed per point


def test_fractions_and_conditionals():
    graded = wf.lerp(wf.fractions(vero=1.0, agilus30=0.0), wf.fractions(vero=0.0, agilus30=1.0),
                     wf.clamp(-wf.D / 2.5, 0.0, 1.0))
    assert depth(graded) == widened(2.5)
    assert depth(wf.where(wf.D < -1.5, 85.0, 40.0 + wf.X)) == widened(1.5)
    assert depth(wf.where(wf.D < -1.5, 85.0 + wf.D, 40.0)) is None
    assert depth(wf.fract(wf.D)) is None


def test_depth_free_fields_and_no_depth():
    assert depth(wf.X * 2.0) == 0.0
    assert depth(wf.clamp(wf.D, 0.0, 1.0)) == 0.0  # inside D < 0: always 0
    assert math.isfinite(depth(wf.clamp(-wf.D, 0.0, 1.0)))
