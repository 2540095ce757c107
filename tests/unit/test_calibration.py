"""Calibrated model data and numpy references: check values, raw-data consistency, files, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wfab.errors import DesignError, DesignFileError, OutOfRangeError
from wfab.translation.calibration import foaming, modulus_toughness, radiodensity, shore_j750
from wfab.translation.calibration.table_files import (
    load_polynomial_fit,
    load_table1d,
    load_table2d,
    polynomial_fit_to_json,
    read_csv_records,
    save_table1d,
    save_table2d,
)
from wfab.translation.calibration.tables import AxisSpec, Table1D, Table2D

DATA = Path(shore_j750.__file__).parent / "data"

# ---------------------------------------------------------------- J750 Shore A


def test_j750_vero_check_values():
    hardness = np.array([50, 60, 65, 70, 75, 80, 85, 90, 91.0])
    expected = [0.0349, 0.0719, 0.0933, 0.1214, 0.1551, 0.1923, 0.2392, 0.3236, 0.35]
    agilus, vero, defined = shore_j750.j750_shore_to_fractions(hardness)
    np.testing.assert_allclose(vero, expected, atol=5e-5)
    np.testing.assert_allclose(agilus + vero, 1.0)
    assert defined.all()


def test_j750_out_of_range_error_names_value_location_and_range():
    points = np.array([[0.0, 0.0, 0.0], [12.0, 3.5, 0.0]])
    with pytest.raises(OutOfRangeError) as caught:
        shore_j750.j750_shore_to_fractions(np.array([60.0, 95.0]), points=points, where="insole")
    message = str(caught.value)
    for fragment in ("95", "40.8-91", "sample 1", "(12, 3.5, 0) mm", "insole", "j750_shore@1"):
        assert fragment in message


def test_j750_clamp_and_undefined_policies():
    _, vero_clamped, defined = shore_j750.j750_shore_to_fractions(np.array([30.0, 95.0]), policy="clamp")
    np.testing.assert_allclose(vero_clamped, [0.0, 0.35], atol=1e-12)
    assert defined.all()
    _, vero, defined = shore_j750.j750_shore_to_fractions(np.array([30.0, 70.0]), policy="undefined")
    assert defined.tolist() == [False, True] and np.isnan(vero[0]) and vero[1] > 0
    with pytest.raises(DesignError):
        shore_j750.j750_shore_to_fractions(np.array([70.0]), policy="extrapolate")


def test_j750_fit_within_measurement_scatter_of_raw_data():
    raw = shore_j750.load_j750_shore_raw()
    assert raw.readings.shape == (20, 5)
    hardness = np.linspace(40.8, 91.0, 20001)
    _, vero, _ = shore_j750.j750_shore_to_fractions(hardness)
    assert np.all(np.diff(vero) > 0)  # invertible, so the fit predicts one hardness per mixture
    predicted = np.interp(raw.vero_fraction, vero, hardness)
    mean = raw.readings.mean(axis=1)
    assert np.all(np.abs(predicted - mean) <= 1.5)  # readings scatter by up to ~3.5 A within a mixture
    assert np.abs(predicted - mean).mean() < 0.6


def test_j750_user_fit_changes_cache_id(tmp_path):
    document = polynomial_fit_to_json(shore_j750.load_j750_shore_fit())
    document["coefficients"][0] += 0.01
    path = tmp_path / "my_fit.json"
    path.write_text(json.dumps(document))
    user_fit = load_polynomial_fit(path)
    builtin = shore_j750.j750_shore_model_info()
    assert builtin.cache_id.startswith("j750_shore@1:")
    assert shore_j750.j750_shore_model_info(user_fit).cache_id != builtin.cache_id
    assert builtin.input_range == ((40.8, 91.0),)


# ---------------------------------------------------------------- foaming TPU / LW-PLA


@pytest.mark.parametrize(
    "hardness, temperature, flow", [(65, 228.5, 0.747), (75, 218.1, 1.041), (85, 211.0, 1.351)]
)
def test_tpu_bar_check_values(hardness, temperature, flow):
    got_temperature, got_flow, defined = foaming.tpu_shore_to_process(np.array([hardness], dtype=float))
    assert defined.all()
    assert abs(got_temperature[0] - temperature) <= 0.05 + 1e-9  # stated to 0.1 degC
    assert abs(got_flow[0] - flow) <= 0.0005 + 1e-9  # stated to 0.001


def test_tpu_tables_are_the_raw_block_means():
    _, _, rows = read_csv_records(DATA / "tpu_raw.csv")
    raw = np.array([values for _, values in rows])
    shore_table = foaming.load_foaming_table("tpu_shore_to_temperature")
    density_table = foaming.load_foaming_table("tpu_density_to_temperature")
    for temperature, weight, shore_a, shore_b in raw:
        if temperature == 200:  # same block readings as 196 degC; the tables keep 196 only
            continue
        assert np.interp(temperature, shore_table.y[::-1], shore_table.x[::-1]) == pytest.approx(
            (shore_a + shore_b) / 2
        )
        assert np.interp(temperature, density_table.y[::-1], density_table.x[::-1]) == pytest.approx(
            weight / 6.3, abs=5e-4
        )


def test_tpu_clamps_and_strict_policy_raises():
    temperature, flow, _ = foaming.tpu_shore_to_process(np.array([50.0, 99.0]))
    np.testing.assert_allclose(temperature, [232.0, 196.0])
    np.testing.assert_allclose(flow, [0.7099, 1.546])  # 196 degC is below the flow table: clamped to 204 degC
    with pytest.raises(OutOfRangeError, match="shore_hardness 99"):
        foaming.tpu_shore_to_process(np.array([99.0]), policy="error")


def test_lwpla_density_chain_matches_hand_interpolation():
    temperature, flow, _ = foaming.lwpla_density_to_process(np.array([0.7027, 0.74325]))
    assert temperature[0] == pytest.approx(232.0) and flow[0] == pytest.approx(0.9783)
    assert temperature[1] == pytest.approx(230.0)  # midway between (0.7027, 232) and (0.7838, 228)
    assert flow[1] == pytest.approx((0.9783 + 1.087) / 2)  # 230 degC: midway between 228 and 232 degC


# ---------------------------------------------------------------- modulus + toughness


@pytest.mark.parametrize(
    "modulus, toughness, expected", [(10.0, 1.0, (0.516, 0.294, 0.190)), (100.0, 2.0, (0.273, 0.547, 0.179))]
)
def test_modulus_toughness_check_values(modulus, toughness, expected):
    exact, reachable = modulus_toughness.solve_fractions(np.array([modulus]), np.array([toughness]))
    assert reachable.all()
    np.testing.assert_allclose(exact[0], expected, atol=1.5e-3)
    e_back, t_back = modulus_toughness.forward_modulus_toughness(exact[0, 0], exact[0, 1])
    assert e_back == pytest.approx(modulus, rel=1e-8) and t_back == pytest.approx(toughness, rel=1e-8)
    table_value, defined = modulus_toughness.modulus_toughness_to_fractions(
        np.array([modulus]), np.array([toughness])
    )
    assert defined.all()
    np.testing.assert_allclose(table_value[0], expected, atol=3e-3)


def test_shipped_table_equals_fresh_build():
    shipped = modulus_toughness.load_modulus_toughness_table()
    fresh = modulus_toughness.build_modulus_toughness_table()
    np.testing.assert_array_equal(shipped.valid, fresh.valid)
    np.testing.assert_allclose(shipped.values[shipped.valid], fresh.values[fresh.valid], atol=2e-10)
    assert shipped.x_axis == fresh.x_axis and shipped.y_axis == fresh.y_axis


def _band_image_polygon(model) -> tuple[np.ndarray, np.ndarray]:
    """Boundary of the feasible band mapped to (log10 E, log10 T), walked edge by edge."""
    g = np.linspace(0.0, 1.0, 600)
    liquid = np.concatenate(
        [
            np.zeros_like(g),
            g * model.liquid_max,
            np.full_like(g, model.liquid_max),
            (1 - g) * model.liquid_max,
        ]
    )
    share = np.concatenate([g, np.ones_like(g), 1 - g, np.zeros_like(g)])
    soft, rigid = (1 - liquid) * share, (1 - liquid) * (1 - share)
    return model.modulus.exponent(soft, rigid), model.toughness.exponent(soft, rigid)


def test_validity_mask_is_the_image_of_the_feasible_band():
    table = modulus_toughness.load_modulus_toughness_table()
    model = modulus_toughness.load_forward_model()
    px, py = _band_image_polygon(model)
    grid_e, grid_t = np.meshgrid(table.x_axis.nodes(), table.y_axis.nodes(), indexing="ij")
    qx, qy = np.log10(grid_e).ravel()[:, None], np.log10(np.maximum(grid_t, 1e-300)).ravel()[:, None]
    x0, y0, x1, y1 = px, py, np.roll(px, -1), np.roll(py, -1)
    crossing = ((y0 > qy) != (y1 > qy)) & (qx < x0 + (qy - y0) * (x1 - x0) / (y1 - y0 + 1e-300))
    inside = (crossing.sum(axis=1) % 2 == 1).reshape(grid_e.shape)
    assert (inside != table.valid).sum() <= 3  # ray casting and the solver may disagree on boundary nodes
    assert 0.30 < table.valid.mean() < 0.42  # ~36 % of the grid is reachable
    fractions = table.values[table.valid]
    np.testing.assert_allclose(fractions.sum(axis=1), 1.0, atol=1e-9)
    assert fractions[:, 2].max() <= 0.30 + 1e-9 and fractions.min() >= -1e-9


def test_bilinear_edge_rule_on_a_hand_made_table():
    axis_x = AxisSpec("a", "1", 0.0, 2.0, 3)
    axis_y = AxisSpec("b", "1", 1.0, 100.0, 3, "log10")
    values = np.arange(9.0).reshape(3, 3, 1)
    valid = np.ones((3, 3), bool)
    valid[2, 2] = False
    table = Table2D("t", axis_x, axis_y, values, valid, ("out",), "1")
    out, defined = table.evaluate(np.array([0.5, 1.5, 1.5, 3.0]), np.array([10**0.5, 10**0.5, 10**1.5, 10.0]))
    assert defined.tolist() == [True, True, False, False]
    # cell (0, 0) corners 0, 1, 3, 4 at fractions (0.5, 0.5) in (x, log10 y): mean 2.0; cell (1, 0): 5.0
    np.testing.assert_allclose(out[:2, 0], [2.0, 5.0])


def test_unreachable_request_reports_location_and_nearest():
    with pytest.raises(OutOfRangeError) as caught:
        modulus_toughness.modulus_toughness_to_fractions(
            np.array([10.0, 1000.0]), np.array([1.0, 6.0]), where="gauge", points=np.zeros((2, 3))
        )
    assert "sample 1" in str(caught.value) and "gauge" in str(caught.value)
    assert "nearest reachable" in str(caught.value)
    with pytest.raises(OutOfRangeError, match="outside the calibrated range"):
        modulus_toughness.modulus_toughness_to_fractions(np.array([5000.0]), np.array([1.0]))


def test_nearest_reachable_is_defined_and_nearest():
    table = modulus_toughness.load_modulus_toughness_table()
    nearest = modulus_toughness.nearest_reachable(np.array([1000.0, 10.0]), np.array([6.0, 1.0]), table)
    _, defined = table.evaluate(nearest.modulus, nearest.toughness)
    assert defined.all()
    assert nearest.distance[1] == pytest.approx(0.0, abs=1e-12)  # (10, 1) is reachable itself
    # brute force: no defined point on a fine grid is nearer than the returned one
    e_fine = np.logspace(-1, np.log10(3162), 700)
    t_fine = np.linspace(0, 6.5, 700)
    grid_e, grid_t = np.meshgrid(e_fine, t_fine, indexing="ij")
    _, fine_defined = table.evaluate(grid_e, grid_t)
    u = table.x_axis.fractional_index(grid_e[fine_defined]) / 127
    v = table.y_axis.fractional_index(grid_t[fine_defined]) / 127
    query_u, query_v = table.x_axis.fractional_index(1000.0) / 127, table.y_axis.fractional_index(6.0) / 127
    brute = np.hypot(u - query_u, v - query_v).min()
    assert nearest.distance[0] <= brute + 1e-9 and nearest.distance[0] > brute - 0.01


def test_clamp_policy_uses_nearest_reachable():
    fractions, defined = modulus_toughness.modulus_toughness_to_fractions(
        np.array([1000.0]), np.array([6.0]), policy="clamp"
    )
    nearest = modulus_toughness.nearest_reachable(1000.0, 6.0)
    assert defined.all()
    np.testing.assert_allclose(fractions[0], nearest.fractions)


# ---------------------------------------------------------------- radiodensity


@pytest.mark.parametrize(
    "preset, window, level", [("bone", 1800, 400), ("soft_tissue", 400, 40), ("lung", 1500, -600)]
)
def test_rgba_presets_follow_their_window_level(preset, window, level):
    table = radiodensity.load_transfer_function(preset)
    assert (table.provenance["window"], table.provenance["level"]) == (window, level)
    rgba = radiodensity.hu_to_rgba(np.array([level - window / 2, level, level + window / 2, 5000.0]), preset)
    np.testing.assert_allclose(rgba[:, 3], [0.0, 0.5, 1.0, 1.0])
    assert np.all(np.diff(radiodensity.hu_to_rgba(np.linspace(-1024, 3071, 500), preset)[:, 3]) >= 0)


def test_custom_window_level_transfer_function(tmp_path):
    table = radiodensity.window_level_transfer_function(100.0, 50.0, (0, 0, 0), (1, 1, 1))
    rgba = radiodensity.hu_to_rgba(np.array([25.0, 200.0]), table)
    np.testing.assert_allclose(rgba, [[0.25, 0.25, 0.25, 0.25], [1, 1, 1, 1]])
    path = tmp_path / "mine.json"
    save_table1d(table, path)
    np.testing.assert_allclose(radiodensity.hu_to_rgba(np.array([25.0]), str(path)), rgba[:1])


def test_hu_to_modulus_toughness_matches_published_relations():
    modulus, toughness, defined = radiodensity.hu_to_modulus_toughness(np.array([200.0]))
    assert defined.all()
    assert modulus[0] == pytest.approx(4730 * 0.2**1.56)  # Morgan et al. 2003, vertebra, rho = 0.2 g/cm3
    assert toughness[0] == pytest.approx(0.5 * modulus[0] * 0.0077**2)
    with pytest.raises(OutOfRangeError, match="radiodensity 1000 HU"):
        radiodensity.hu_to_modulus_toughness(np.array([1000.0]))


@pytest.mark.parametrize(
    "kv, radio_slope, radio_intercept, tissue_slope, tissue_intercept",
    [
        (100, 8.8332, 107.97, -1.5036, 100.71),
        (120, 7.3156, 124.04, -1.5219, 117.65),
        (140, 6.2856, 127.65, -1.5214, 121.56),
    ],
)
def test_radiomatrix_fractions_invert_the_anchors(
    kv, radio_slope, radio_intercept, tissue_slope, tissue_intercept
):
    hu = np.array(
        [
            radio_intercept + 40 * radio_slope,
            tissue_intercept + 70 * tissue_slope,
            (radio_intercept + tissue_intercept) / 2,
        ]
    )
    radio, tissue, base, defined = radiodensity.hu_to_radiomatrix_fractions(hu, kv=kv)
    assert defined.all()
    np.testing.assert_allclose(radio, [0.40, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(tissue, [0.0, 0.70, 0.0], atol=1e-12)
    np.testing.assert_allclose(base, [0.60, 0.30, 1.0], atol=1e-12)


def test_radiomatrix_unknown_kv_and_out_of_range():
    with pytest.raises(DesignError, match="110 kV"):
        radiodensity.hu_to_radiomatrix_fractions(np.array([200.0]), kv=110)
    with pytest.raises(OutOfRangeError, match="at 120 kV"):
        radiodensity.hu_to_radiomatrix_fractions(np.array([2000.0]), kv=120)


# ---------------------------------------------------------------- loaders


def test_table1d_round_trips_csv_and_json(tmp_path):
    original = foaming.load_foaming_table("tpu_temperature_to_flow")
    for name in ("copy.csv", "copy.json"):
        save_table1d(original, tmp_path / name)
        loaded = load_table1d(tmp_path / name)
        np.testing.assert_array_equal(loaded.x, original.x)
        np.testing.assert_array_equal(loaded.y, original.y)
        assert (loaded.x_units, loaded.y_units, loaded.y_names) == (
            original.x_units,
            original.y_units,
            original.y_names,
        )
        assert loaded.provenance["source"] == original.provenance["source"]


def test_step_interpolation():
    table = Table1D("s", np.array([0.0, 1.0, 2.0]), np.array([10.0, 20.0, 30.0]), "1", "1", "step")
    np.testing.assert_array_equal(table.evaluate(np.array([-1.0, 0.0, 0.99, 1.0, 5.0])), [10, 10, 10, 20, 30])


def test_table2d_round_trip(tmp_path):
    table = Table2D(
        "t",
        AxisSpec("a", "MPa", 0.1, 10.0, 3, "log10"),
        AxisSpec("b", "1", 0.0, 1.0, 2),
        np.arange(12.0).reshape(3, 2, 2) / 7,
        np.array([[1, 1], [0, 1], [1, 0]], bool),
        ("p", "q"),
        "1",
        {"source": "test"},
    )
    save_table2d(table, tmp_path / "t.json")
    loaded = load_table2d(tmp_path / "t.json")
    np.testing.assert_array_equal(loaded.valid, table.valid)
    np.testing.assert_array_equal(loaded.values[loaded.valid], table.values[table.valid])
    assert loaded.x_axis == table.x_axis and loaded.provenance == {"source": "test"}


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


HEADER = "# name: t\n# x_units: degC\n# y_units: 1\n# source: me\n"


@pytest.mark.parametrize(
    "body, fragment",
    [
        (HEADER + "t,flow\n200,1.0\n204,abc\n", "bad.csv:7"),
        (HEADER + "t,flow\n200,1.0\n200,0.9\n", "bad.csv:7"),
        (HEADER + "t,flow\n200,1.0\n204\n", "bad.csv:7"),
        ("# name: t\nt,flow\n200,1\n204,2\n", "missing header"),
        (HEADER, "no header row"),
    ],
)
def test_malformed_csv_gives_typed_error_with_line(tmp_path, body, fragment):
    path = _write(tmp_path, "bad.csv", body)
    with pytest.raises(DesignFileError, match=fragment.replace(".", r"\.")):
        load_table1d(path)


def test_malformed_json_files(tmp_path):
    with pytest.raises(DesignFileError, match=r"bad\.json:3"):
        load_table1d(_write(tmp_path, "bad.json", '{\n "format": "wfab.table1d",\n "name": ,\n}'))
    document = json.loads((DATA / "hu_rgba_bone.json").read_text())
    document["points"][1] = [1.0, "red"]
    with pytest.raises(DesignFileError, match=r"points\[1\]"):
        load_table1d(_write(tmp_path, "p.json", json.dumps(document)))
    fit = json.loads((DATA / "j750_shore_fit.json").read_text())
    del fit["coefficients"]
    with pytest.raises(DesignFileError, match="coefficients"):
        load_polynomial_fit(_write(tmp_path, "f.json", json.dumps(fit)))
    grid = {
        "format": "wfab.table2d",
        "name": "g",
        "x_axis": {"name": "a", "units": "1", "start": 0, "stop": 1, "count": 2},
        "y_axis": {"name": "b", "units": "1", "start": 0, "stop": 1, "count": 2},
        "output_names": ["p"],
        "output_units": "1",
        "provenance": {},
        "values": [[[1.0], None], [[1.0], [1, 2]]],
    }
    with pytest.raises(DesignFileError, match=r"values\[1\]\[1\]"):
        load_table2d(_write(tmp_path, "g.json", json.dumps(grid)))


def test_raw_shore_csv_rejects_bad_mixture(tmp_path):
    path = _write(tmp_path, "raw.csv", "# source: me\nagilus,vero,r1\n100,0,40\n90,5,60\n")
    with pytest.raises(DesignFileError, match=r"raw\.csv:4"):
        shore_j750.load_j750_shore_raw(path)
