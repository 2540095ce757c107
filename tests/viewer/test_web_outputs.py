"""``wfab view OUT_DIR`` (inkjet stack) and ``wfab view part.gcode`` in headless Chromium: the layer scrubber
shows the stack's slice in the material colours next to the fidelity report; G-code layers are coloured by
feature type and by temperature, the feature legend only with feature colours, a constant width as one
value; both servers stop cleanly (no traceback after the tab closed)."""

import numpy as np
import pytest
from PIL import Image
from viewer_browser import (
    CHROMIUM,
    CHROMIUM_FLAGS,
    ViewServer,
    assert_stopped_cleanly,
    near,
    need_browser,
    open_page,
    set_range,
    wait_for_picture,
)

from wfab.cli import main
from wfab.compilers.base import compile_design
from wfab.design_files import load_design

TWO_LAYERS = """import wfab as wf
lower = wf.box((30, 12, 2)).translate((0, 0, -1)).with_attribute("volume_fractions", wf.fractions(vero=1.0))
upper = wf.box((30, 12, 2)).translate((0, 0, 1)).with_attribute("volume_fractions", wf.fractions(agilus30=1.0))
design = wf.union(lower, upper)
"""
GCODE = """; two layers: a perimeter square at 210 C, then an infill diagonal at 240 C and 150 % flow
G21
G90
M83
M104 S210
G1 Z0.2 F600
;LAYER_CHANGE
;Z:0.2
;HEIGHT:0.2
;TYPE:External perimeter
;WIDTH:0.45
G1 X0 Y0 F3000
G1 X40 Y0 E2
G1 X40 Y40 E2
G1 X0 Y40 E2
G1 X0 Y0 E2
;LAYER_CHANGE
;Z:0.4
G1 Z0.4
M104 S240
M221 S150
;TYPE:Internal infill
G1 X40 Y40 E3
"""
PERIMETER, INFILL = (255, 125, 56), (176, 48, 41)  # PrusaSlicer's preview colours
PLASMA_LOW, PLASMA_HIGH = (13, 8, 135), (240, 249, 33)


@pytest.fixture(scope="module")
def browser():
    sync_api = need_browser()
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
        yield browser
        browser.close()


@pytest.fixture(scope="module")
def stack_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("stack")
    (folder / "d.py").write_text(TWO_LAYERS)
    compile_design(load_design(str(folder / "d.py")), "inkjet", folder / "out", coarse=True)
    return folder / "out"


def slice_colours(path) -> set[tuple[int, int, int]]:
    """The opaque colours of a slice PNG (read with Pillow, independently of the viewer)."""
    rgba = np.asarray(Image.open(path).convert("RGBA"))
    return {tuple(int(c) for c in colour) for colour in np.unique(rgba[rgba[..., 3] > 0][:, :3], axis=0)}


def test_stack_layer_scrubber_shows_the_slice(browser, stack_dir):
    server = ViewServer(str(stack_dir))
    page = open_page(browser, server.url)
    slices = sorted(stack_dir.glob("slice_*.png"))
    bottom, top = slice_colours(slices[0]), slice_colours(slices[-1])
    assert len(bottom) == len(top) == 1 and bottom != top  # one material per half
    (white,), (orange,) = bottom, top
    first = wait_for_picture(page, lambda p: near(p, white, 12) > 5000)
    assert near(first, orange, 12) == 0
    set_range(page, "#layer", len(slices) - 1)
    last = wait_for_picture(page, lambda p: near(p, orange, 12) > 5000)
    assert near(last, white, 12) == 0
    assert f"layer {len(slices) - 1} of {len(slices) - 1}" in page.inner_text("#layer_text")
    report = page.inner_text("#fidelity")
    assert "VeroPureWhite" in report and "Agilus30Clear" in report and "realised" in report
    page.close()
    assert_stopped_cleanly(server)


def scene(pixels: np.ndarray) -> np.ndarray:
    """The view without its colour bar (the right-hand 16 %)."""
    return pixels[:, : int(0.84 * pixels.shape[1])]


def test_gcode_layers_by_feature_and_temperature(browser, tmp_path):
    path = tmp_path / "part.gcode"
    path.write_text(GCODE)
    server = ViewServer(str(path))
    page = open_page(browser, server.url)
    both = wait_for_picture(page, lambda p: near(p, PERIMETER) > 300 and near(p, INFILL) > 300)
    set_range(page, "#layer", 0)
    infill = near(both, INFILL)
    wait_for_picture(page, lambda p: near(p, PERIMETER) > 300 and near(p, INFILL) < infill / 20)
    assert "z = 0.200 mm" in page.inner_text("#layer_text")
    set_range(page, "#layer", 1)
    page.check("#only_layer")
    page.select_option("#colour_by", "temperature")
    only = wait_for_picture(page, lambda p: near(scene(p), PERIMETER) < 20 and near(scene(p), PLASMA_HIGH, 40) > 100)
    assert near(scene(only), PLASMA_LOW, 40) == 0  # 210 C is on layer 0 only
    assert page.locator("#legend").is_hidden()  # the feature legend goes with the feature colours
    assert "temperature" in page.inner_text("#bar_title")
    page.uncheck("#only_layer")
    wait_for_picture(page, lambda p: near(scene(p), PLASMA_LOW, 40) > 100)
    assert both.shape == only.shape
    page.select_option("#colour_by", "width")  # 0.45 mm on every move: one value, not a made-up range
    page.wait_for_function("document.querySelector('#colour_bar').innerText.includes('everywhere')")
    assert page.locator(".bar_tick").all_inner_texts() == ["0.45 everywhere"]
    page.select_option("#colour_by", "feature")
    page.wait_for_function("getComputedStyle(document.querySelector('#colour_bar')).display === 'none'")
    assert page.locator("#legend").is_visible()
    page.close()
    assert_stopped_cleanly(server)


def test_view_of_a_folder_without_manifest_is_one_line_error(tmp_path, capsys):
    assert main(["view", str(tmp_path)]) == 1
    error = capsys.readouterr().err
    assert "VolumeReadError" in error and "manifest.json" in error and str(tmp_path) in error
    assert len(error.strip().splitlines()) == 1



def test_view_on_a_port_in_use_is_one_line_error(tmp_path, capsys):
    import socket

    path = tmp_path / "part.gcode"
    path.write_text(GCODE)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["view", str(path), "--port", str(port)]) == 1
    error = capsys.readouterr().err
    assert "cannot serve on 127.0.0.1" in error and f"--port {port}" in error
    assert len(error.strip().splitlines()) == 1
