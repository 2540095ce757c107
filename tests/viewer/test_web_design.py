"""``wfab view DESIGN --target inkjet`` on localhost, driven by headless Chromium: the page loads and the view
is not blank, the refined sampling replaces the coarse one, changing the attribute or moving a section plane
changes the picture, the probe shows the values wfab.sample gives, and the server stops cleanly."""

import json

import numpy as np
import pytest
from matplotlib import colormaps
from viewer_browser import (
    CHROMIUM,
    CHROMIUM_FLAGS,
    ViewServer,
    assert_stopped_cleanly,
    near,
    need_browser,
    open_page,
    set_range,
    settle,
    wait_for_new_picture,
    wait_for_picture,
)

import wfab as wf
from wfab.design_files import load_design
from wfab.translation.resolver import resolve_for

DESIGN = """import wfab as wf
# Shore 60 on the surface, 4 Shore A harder per mm of depth (to 80 at the mid-plane, 5 mm deep)
design = wf.box((60, 20, 10)).with_attribute("shore_hardness", wf.clamp(60 - 4 * wf.D, 60, 80))
"""
VIRIDIS_TOP = (np.asarray(colormaps["viridis"](1.0)[:3]) * 255).astype(int)


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("view") / "graded.py"
    path.write_text(DESIGN)
    return path


@pytest.fixture(scope="module")
def page(design_file):
    sync_api = need_browser()
    server = ViewServer(str(design_file), "--target", "inkjet", "--coarse", "20", "--fine", "48")
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
        page = open_page(browser, server.url)
        yield page
        browser.close()
    print(server.errors()[-3000:])
    assert_stopped_cleanly(server)


def hard(pixels: np.ndarray) -> int:
    """Pixels of the scene (the colour bar on the right left out) in the colour of the hardest value."""
    return near(pixels[:, : int(0.84 * pixels.shape[1])], VIRIDIS_TOP, 40)


def not_blank(pixels: np.ndarray) -> bool:
    return (np.abs(pixels - 255).max(axis=-1) > 40).mean() > 0.05


def test_page_shows_the_design_and_refines(page):
    page.wait_for_function("document.querySelector('#status').innerText.startsWith('refined')", timeout=60000)
    assert not_blank(wait_for_picture(page, not_blank))
    labels = page.locator("#attribute option").all_inner_texts()
    assert "shore_hardness (design, Shore A)" in labels
    assert any(label.startswith("volume_fractions (realization") for label in labels)
    assert "shore_hardness --j750_shore@1--> volume_fractions" in page.inner_text("#chain")


def test_attribute_and_section_plane_change_the_picture(page):
    page.select_option("#attribute", "shore_hardness:scalar")
    page.click("#camera_top")
    surface = wait_for_picture(page, not_blank)
    assert hard(surface) < 50  # the top surface is Shore 60: no hard (yellow) colour
    page.check("#plane0_on")  # z normal, at the middle of the body
    section = wait_for_picture(page, lambda p: hard(p) > 2000)  # the hard core on the cut
    set_range(page, "#plane0_pos", 900)  # near the top: the cut shows softer material again
    moved = wait_for_new_picture(page, section)
    assert hard(moved) < hard(section) / 4
    page.select_option("#attribute", "volume_fractions:fractions")
    wait_for_new_picture(page, moved)
    page.uncheck("#plane0_on")


def test_dragging_the_plane_in_the_view_moves_it(page):
    page.click("#camera_iso")
    page.check("#plane0_on")
    set_range(page, "#plane0_pos", 500)
    page.check("#drag_planes")
    page.wait_for_function("document.querySelector('#panel').innerText.includes('z = 0.00 mm')")
    before = wait_for_picture(page, lambda p: hard(p) > 1000)  # the mid-plane cut, seen from above
    box = page.locator("#view").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2  # the plane passes through the centre
    page.mouse.move(x, y)
    page.mouse.down()
    for step in range(1, 6):
        page.mouse.move(x, y - 8 * step)
    page.mouse.up()
    page.wait_for_function("!document.querySelector('#panel').innerText.includes('z = 0.00 mm')")
    caption = page.inner_text("#panel").split("Plane 1")[1]
    assert float(caption.split("z = ")[1].split(" mm")[0]) > 0.5  # dragged up
    wait_for_new_picture(page, before)
    page.uncheck("#drag_planes")
    page.uncheck("#plane0_on")


def probe_json(page, previous: str = "") -> dict:
    page.wait_for_function(f"document.querySelector('#probe_json').textContent !== {json.dumps(previous)}",
                           timeout=30000)
    return json.loads(page.text_content("#probe_json"))


def expected_values(design_file, point) -> tuple[float, dict]:
    resolved = resolve_for(load_design(str(design_file)), {"volume_fractions"})
    result = wf.sample(resolved, [point], ["shore_hardness", "volume_fractions"])
    fractions = [float(v) for v in result.values["volume_fractions"][0]]
    return float(result.sdf[0]), {"shore_hardness:scalar": [float(result.values["shore_hardness"][0])],
                                  "volume_fractions:fractions": fractions}


def assert_same_values(shown: dict, design_file) -> None:
    sdf, values = expected_values(design_file, shown["point"])
    assert shown["sdf"] == pytest.approx(sdf, abs=1e-5)
    for key, value in values.items():
        assert shown["values"][key] == pytest.approx(value, abs=1e-5), key


def test_probe_typed_point_matches_wf_sample(page, design_file):
    page.fill("#probe_input", "12.5, -3, 1.25")
    page.click("#probe_button")
    shown = probe_json(page)
    assert shown["point"] == [12.5, -3.0, 1.25]
    assert_same_values(shown, design_file)
    assert "Shore" in page.inner_text("#probe_table")


def test_probe_click_in_the_view_matches_wf_sample(page, design_file):
    page.click("#camera_top")
    settle(page)  # click on what the view shows
    before = page.text_content("#probe_json")
    page.check("#probe_on")
    box = page.locator("#probe_overlay").bounding_box()
    page.click("#probe_overlay", position={"x": box["width"] * 0.45, "y": box["height"] * 0.5})
    shown = probe_json(page, before)
    page.uncheck("#probe_on")
    assert shown["sdf"] <= 0  # the click lands on the body, the probe half a voxel inside
    assert abs(shown["point"][0]) < 30 and abs(shown["point"][1]) < 10
    assert_same_values(shown, design_file)
    assert shown["values"]["shore_hardness:scalar"] is not None
