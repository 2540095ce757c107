"""One test per user mistake in the design language: the error class and a fragment of its message."""

import numpy as np
import pytest

import wfab as wf
from wfab.errors import AttributeTypeError, DesignError, DesignFileError, UndefinedAttributeError


@pytest.mark.parametrize(("build", "error", "fragment"), [
    (lambda: wf.sphere(-1), DesignError, "sphere radius must be a positive"),
    (lambda: wf.box((1, 2)), DesignError, "box size must be three"),
    (lambda: wf.rounded_box((2, 2, 2), 5), DesignError, "rounded_box radius"),
    (lambda: wf.sphere(1).scale(0), DesignError, "scale factor"),
    (lambda: wf.sphere(1).rotate(30, (0, 0, 0)), DesignError, "rotation axis must not be zero"),
    (lambda: wf.union(wf.sphere(1), k=-1), DesignError, "blend radius"),
    (lambda: wf.union(wf.sphere(1), "box"), DesignError, "expected a shape"),
    (lambda: wf.difference(wf.sphere(1)), DesignError, "difference needs"),
    (lambda: wf.union(wf.sphere(1), wf.box(1), resolvers={"shore_hardness": "median"}), DesignError,
     "unknown resolver 'median'"),
    (lambda: wf.sphere(1).with_attribute("stiffness", 3.0), AttributeTypeError, "no declared type"),
    (lambda: wf.sphere(1).with_attribute("color_rgba", 0.5), AttributeTypeError, "rgba (width 4)"),
    (lambda: wf.sphere(1).with_attribute("volume_fractions", 0.5), AttributeTypeError, "material fractions"),
    (lambda: wf.sphere(1).with_attribute("shore_hardness", "hard"), AttributeTypeError, "cannot use str"),
    (lambda: wf.vec3(1, 2, 3) + wf.vec4(1, 2, 3, 4), AttributeTypeError, "widths [3, 4]"),
    (lambda: wf.fractions(), AttributeTypeError, "at least one material"),
    (lambda: wf.fractions(vero=-0.2), DesignError, "negative"),
    (lambda: wf.linear(1, 2, (0, 0, 0), (0, 0, 0)), DesignError, "same point"),
    (lambda: wf.where(wf.vec3(1, 1, 1), 1, 2), AttributeTypeError, "condition must be a scalar"),
    (lambda: wf.union(wf.box(1), wf.box(1), resolvers={"mystery": lambda a, b: a}), AttributeTypeError,
     "attribute type is unknown"),
])
def test_building_mistakes(build, error, fragment):
    with pytest.raises(error) as info:
        build()
    assert fragment in str(info.value)


def test_python_control_flow_on_fields_is_refused():
    with pytest.raises(DesignError, match="no truth value"):
        if wf.X > 0:
            pass
    with pytest.raises(DesignError, match="no truth value"):
        bool(wf.sphere(1))


def test_unknown_attribute_request_lists_available():
    with pytest.raises(DesignError, match="attributes in this design: shore_hardness:scalar"):
        wf.sample(wf.sphere(1).with_attribute("shore_hardness", 50), [(0, 0, 0)], ["hardness"])


def test_bad_points_shape():
    with pytest.raises(DesignError, match=r"\(N, 3\)"):
        wf.sample(wf.sphere(1), np.zeros((4, 2)))


def test_undefined_where_required_names_attribute_node_point_and_fix():
    tabs = wf.box((10, 10, 4)).translate((-20, 0, 0)).with_attribute("volume_fractions", wf.fractions(vero=1))
    gauge = wf.box((30, 5, 4)).named("gauge").with_attribute("modulus", 40.0)
    design = tabs | gauge
    pts = np.array([(-20, 0, 0), (0, 0, 0)], float)
    result = wf.sample(design, pts, ["volume_fractions"], device="cpu")
    with pytest.raises(UndefinedAttributeError) as info:
        wf.require_defined(design, "volume_fractions", result.defined["volume_fractions"], pts, "inkjet")
    message = str(info.value)
    assert "'volume_fractions' is undefined" in message and "(0.000, 0.000, 0.000) mm" in message
    assert "gauge#" in message and "parent-level override" in message and "translation" in message


def test_design_file_errors(tmp_path):
    with pytest.raises(DesignFileError, match="does not exist"):
        wf_load(tmp_path / "missing.py")
    bad = tmp_path / "syntax.py"
    bad.write_text("design = wf.box(\n")
    with pytest.raises(DesignFileError, match=r"syntax error.*syntax.py:1"):
        wf_load(bad)
    empty = tmp_path / "empty.py"
    empty.write_text("x = 1\n")
    with pytest.raises(DesignFileError, match="does not define `design`"):
        wf_load(empty)
    raising = tmp_path / "raises.py"
    raising.write_text("import wfab as wf\n\nvalue = 1 / 0\n")
    with pytest.raises(DesignFileError, match=r"ZeroDivisionError.*raises.py:3"):
        wf_load(raising)
    broken = tmp_path / "broken.json"
    broken.write_text('{"wfab_design": 1, "nodes": [')
    with pytest.raises(DesignFileError, match="invalid JSON"):
        wf_load(broken)
    other = tmp_path / "other.json"
    other.write_text('{"hello": 1}')
    with pytest.raises(DesignFileError, match="not a wfab design"):
        wf_load(other)


def wf_load(path):
    from wfab.design_files import load_design

    return load_design(path)
