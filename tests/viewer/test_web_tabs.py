"""``wfab view DESIGN`` in two browser contexts of different sizes at once (headless Chromium): each tab has
its own state (attribute, camera, probe, picture), a new tab starts fresh, a square box is drawn square in
both, "geometry only" shows no attribute colours, the colour bar never covers the object in any preset
view, a preset re-applies after rotating in the browser, the probe marks where it landed, a volume, also cut by
a plane, is drawn in the browser, and a burst of redraws leaves no page error."""

import json
import time

import numpy as np
import pytest
from viewer_browser import (
    CHROMIUM,
    CHROMIUM_FLAGS,
    ViewServer,
    assert_stopped_cleanly,
    near,
    need_browser,
    set_range,
    settle,
    view_pixels,
    wait_for_picture,
)

DESIGN = """import wfab as wf
# a square 20 x 20 mm plate, 6 mm thick, Shore 60 on the left (-x) to Shore 90 on the right (+x), coloured
# saturated sRGB green (beyond the inkjet printer's gamut)
design = wf.box((20, 20, 6)).with_attribute("shore_hardness", wf.linear(60, 90, (-10, 0, 0), (10, 0, 0)))
design = design.with_attribute("color_rgba", wf.vec4(0, 1, 0, 1))
"""
SIZES = ({"width": 1100, "height": 650}, {"width": 760, "height": 900})
MARKER = (255, 45, 149)
BROWSER_ERRORS: list[str] = []  # uncaught errors in any tab's page (vtk.js failing to apply a scene)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    sync_api = need_browser()
    path = tmp_path_factory.mktemp("tabs") / "plate.py"
    path.write_text(DESIGN)
    server = ViewServer(str(path), "--coarse", "16", "--fine", "32")
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
        yield server, browser
        browser.close()
    print(server.errors()[-3000:])
    assert_stopped_cleanly(server)


def open_tab(browser, url: str, size: dict):
    """A page in a context of its own (as another window or another person's browser would be)."""
    page = browser.new_context(viewport=size).new_page()
    page.on("console", lambda message: message.type == "error" and print("browser:", message.text[:300]))
    page.on("pageerror", lambda error: BROWSER_ERRORS.append(str(error)[:500]))
    page.goto(url)
    page.wait_for_function("document.querySelector('#status') && "
                           "document.querySelector('#status').innerText.startsWith('refined')", timeout=90000)
    return page


@pytest.fixture(scope="module")
def tabs(served):
    server, browser = served
    pages = [open_tab(browser, server.url, size) for size in SIZES]
    yield pages
    for page in pages:
        page.context.close()


def coloured(pixels: np.ndarray) -> np.ndarray:
    """Mask of saturated pixels: a colour map's colours, not the white background, grey outline or grey body."""
    return (pixels.max(axis=-1) - pixels.min(axis=-1)) > 40


def object_box(pixels: np.ndarray) -> tuple[int, int, int, int]:
    """(left, top, right, bottom) of the coloured object in the view, in view pixels."""
    rows, cols = np.nonzero(coloured(pixels))
    assert rows.size > 500, "no coloured object in the view"
    return int(cols.min()), int(rows.min()), int(cols.max()), int(rows.max())


def aspect(pixels: np.ndarray) -> float:
    left, top, right, bottom = object_box(pixels)
    return (right - left + 1) / (bottom - top + 1)


def test_each_tab_has_its_own_state(tabs, served):
    first, second = tabs
    assert first.url != second.url  # a session each
    default = second.input_value("#attribute")
    second.select_option("#attribute", "shore_hardness:scalar")
    first.click("#camera_top")
    first.select_option("#attribute", "")
    first.fill("#probe_input", "5, 0, 0")
    first.click("#probe_button")
    first.wait_for_function("document.querySelector('#probe_json').textContent.length > 0")
    top = wait_for_picture(first, lambda p: coloured(p).sum() == 0 and (p.min(axis=-1) < 230).mean() > 0.05)
    assert first.locator("#colour_bar").is_hidden()
    shown = settle(second)  # the other tab still shows the hardness, from its own camera, with no probe
    assert second.input_value("#attribute") == "shore_hardness:scalar"
    assert coloured(shown).sum() > 2000 and abs(aspect(shown) - 1.0) > 0.15  # isometric: not a square
    assert second.text_content("#probe_json") == ""
    assert "Shore" in second.inner_text("#bar_title")
    assert top.shape != shown.shape  # the tabs' views differ in size: each is drawn at its own
    third = open_tab(served[1], served[0].url, SIZES[1])  # a new tab starts fresh, not in another's state
    assert third.input_value("#attribute") == default
    assert third.text_content("#probe_json") == ""
    third.context.close()


def test_a_square_is_square_in_tabs_of_different_sizes(tabs):
    for page in tabs:
        page.select_option("#attribute", "shore_hardness:scalar")
        page.click("#camera_top")
    shots = [wait_for_picture(page, lambda p: coloured(p).sum() > 5000 and abs(aspect(p) - 1) < 0.06)
             for page in tabs]
    heights = [object_box(shot)[3] - object_box(shot)[1] for shot in shots]
    assert shots[0].shape != shots[1].shape and min(heights) > 100


def test_geometry_only_clears_the_attribute_colours(tabs):
    page = tabs[0]
    page.select_option("#attribute", "shore_hardness:scalar")
    wait_for_picture(page, lambda p: coloured(p).sum() > 5000)
    assert page.locator("#colour_bar").is_visible()
    page.select_option("#attribute", "")
    grey = wait_for_picture(page, lambda p: coloured(p).sum() == 0)
    assert (grey.min(axis=-1) < 230).mean() > 0.05  # the body is still drawn, in grey
    assert page.locator("#colour_bar").is_hidden()
    assert page.locator("#cmap").is_disabled() and page.locator("#tf_low").is_disabled()


def boxes_overlap(a: dict, b: dict) -> bool:
    return a["x"] < b["x"] + b["width"] and b["x"] < a["x"] + a["width"] and \
        a["y"] < b["y"] + b["height"] and b["y"] < a["y"] + a["height"]


@pytest.mark.parametrize("preset", ["iso", "top", "front"])
def test_colour_bar_stays_clear_of_the_object(tabs, preset):
    page = tabs[1]
    page.select_option("#attribute", "shore_hardness:scalar")
    page.click(f"#camera_{preset}")
    shot = settle(page)
    left, top, right, bottom = object_box(shot)
    view = page.locator("#view").bounding_box()
    drawn = {"x": view["x"] + left, "y": view["y"] + top, "width": right - left + 1, "height": bottom - top + 1}
    bar = page.locator("#colour_bar").bounding_box()
    assert bar["width"] > 0 and not boxes_overlap(drawn, bar)
    assert bar["x"] + bar["width"] <= page.viewport_size["width"]
    title = page.locator("#bar_title")
    assert title.evaluate("e => e.scrollWidth <= e.clientWidth")  # the title wraps, it does not run off
    labels = [float(t) for t in page.locator(".bar_tick").all_inner_texts()]
    assert min(labels) == pytest.approx(60, abs=2) and max(labels) == pytest.approx(90, abs=2)


def drag(page, dx: float, dy: float, steps: int = 20) -> None:
    """Drag from the view's centre as a hand does: moves spread over a third of a second (vtk.js rotates by
    the moves it sees while its interaction runs; a burst sent before its first frame would be lost)."""
    box = page.locator("#view").bounding_box()
    x, y = box["x"] + box["width"] * 0.5, box["y"] + box["height"] * 0.5
    page.mouse.move(x, y)
    page.mouse.down()
    for step in range(1, steps + 1):
        page.mouse.move(x + dx * step / steps, y + dy * step / steps)
        time.sleep(0.015)
    page.mouse.up()


def test_a_preset_reapplies_after_rotating_in_the_browser(tabs):
    page = tabs[0]
    page.select_option("#attribute", "shore_hardness:scalar")
    page.click("#camera_top")
    top = wait_for_picture(page, lambda p: coloured(p).sum() > 5000 and abs(aspect(p) - 1) < 0.06)
    for _ in range(4):  # a loaded machine's browser may see only part of a drag: drag again until it turned
        drag(page, 10, 60)  # some 30 to 60 degrees about the horizontal axis
        time.sleep(0.5)
        if abs(aspect(view_pixels(page)) - 1) > 0.1:
            break
    wait_for_picture(page, lambda p: abs(aspect(p) - 1) > 0.1)  # rotated in the browser
    page.click("#camera_top")  # the same preset again
    again = wait_for_picture(page, lambda p: abs(aspect(p) - 1) < 0.06)
    assert abs(np.subtract(object_box(again), object_box(top))).max() <= 3


def test_probe_click_is_marked_and_stays_in_its_tab(tabs):
    page, other = tabs
    other_before = other.text_content("#probe_json")
    page.select_option("#attribute", "shore_hardness:scalar")
    page.click("#camera_top")
    wait_for_picture(page, lambda p: abs(aspect(p) - 1) < 0.06)
    before = page.text_content("#probe_json")
    page.check("#probe_on")
    overlay = page.locator("#probe_overlay").bounding_box()
    page.click("#probe_overlay", position={"x": overlay["width"] * 0.5, "y": overlay["height"] * 0.5})
    page.wait_for_function(f"document.querySelector('#probe_json').textContent !== {json.dumps(before)}")
    page.uncheck("#probe_on")
    shown = json.loads(page.text_content("#probe_json"))
    assert shown["sdf"] <= 0 and abs(shown["point"][0]) < 3 and abs(shown["point"][1]) < 3  # the centre
    assert shown["values"]["shore_hardness:scalar"][0] == pytest.approx(75 + 1.5 * shown["point"][0], abs=1e-3)
    marked = wait_for_picture(page, lambda p: near(p, MARKER, 30) > 40)
    rows, cols = np.nonzero((np.abs(marked - np.asarray(MARKER)) < 30).all(axis=-1))
    assert abs(cols.mean() - marked.shape[1] / 2) < 30 and abs(rows.mean() - marked.shape[0] / 2) < 30
    assert other.text_content("#probe_json") == other_before


def test_predicted_print_marks_what_the_printer_cannot_show(tabs):
    page = tabs[0]
    page.select_option("#attribute", "color_rgba:rgba")
    page.click("#camera_top")
    wait_for_picture(page, lambda p: near(p, (0, 255, 0), 40) > 5000 and abs(aspect(p) - 1) < 0.06)
    requested = settle(page)  # seen from the top, labels turned to it
    assert page.locator("#colour_bar").is_hidden() and page.locator("#colour_as").is_visible()
    left, top, right, bottom = object_box(requested)

    def body(pixels):  # the plate's face, inset from its edges (the axis numbers lie outside it)
        return pixels[top + 4: bottom - 3, left + 4: right - 3]

    assert near(body(requested), (90, 90, 90), 15) == 0
    page.select_option("#colour_as", "printed")
    printed = wait_for_picture(page, lambda p: near(body(p), (90, 90, 90), 15) > 2000)  # the hatch stripes
    assert near(body(printed), (0, 255, 0), 40) < near(body(requested), (0, 255, 0), 40) / 4  # not the green asked
    assert "out of gamut" in page.inner_text("#caption")
    page.select_option("#colour_as", "requested")


def test_volume_rendering_cut_by_a_plane_is_drawn_in_the_browser(tabs):
    page = tabs[1]
    page.select_option("#attribute", "shore_hardness:scalar")
    page.click("#camera_top")
    surface = wait_for_picture(page, lambda p: coloured(p).sum() > 5000 and abs(aspect(p) - 1) < 0.06)
    page.select_option("#mode", "volume")
    volume = wait_for_picture(page, lambda p: (np.abs(p - surface).max(axis=-1) > 30).mean() > 0.02)
    assert "drawn in the browser" in page.inner_text("#drawn_where")
    assert page.locator("#view canvas").count() == 1  # vtk.js's canvas (the server's view is an image)
    left, top, right, bottom = object_box(surface)
    face = (slice(top + 6, bottom - 6), slice(left + 6, right - 6))
    assert volume[face].mean() > surface[face].mean() + 10  # seen through: lighter than the opaque lit face
    whole = settle(page)  # from the top: x to the right, the harder (more opaque) side x > 0 on the right
    left, _, right, _ = object_box(whole)

    def right_half(pixels):
        return int(coloured(pixels)[:, (left + right) // 2 + 4: right + 1].sum())

    page.select_option("#plane0_axis", "x")
    set_range(page, "#plane0_pos", 500)
    page.check("#plane0_on")  # cut at x = 0: the half x > 0 is removed
    cut = wait_for_picture(page, lambda p: right_half(p) < right_half(whole) / 10)
    assert right_half(whole) > 1000 and coloured(cut).sum() > 200  # the half x < 0 is still drawn
    assert "drawn in the browser" in page.inner_text("#drawn_where")
    page.check("#drag_planes")  # VTK's plane widgets: the server draws the view
    page.wait_for_function("document.querySelector('#drawn_where').innerText.includes('server')")
    page.uncheck("#drag_planes")
    page.uncheck("#plane0_on")
    page.select_option("#mode", "surface")
    page.wait_for_function("document.querySelector('#drawn_where').innerText.includes('browser')")


def test_a_tab_keeps_applying_scenes_after_many_redraws(tabs):
    """Scene after scene sent faster than a loaded machine's browser applies them (each a new set of actors,
    mappers and lookup tables): none is applied wrongly and the last one is shown."""
    page = tabs[0]
    attributes = ("shore_hardness:scalar", "color_rgba:rgba", "")
    for step in range(30):
        page.select_option("#attribute", attributes[step % 3])
        page.click(f"#camera_{('iso', 'top', 'front')[step % 3]}")
        time.sleep(0.1)
    page.select_option("#attribute", "shore_hardness:scalar")
    page.click("#camera_top")
    wait_for_picture(page, lambda p: coloured(p).sum() > 5000 and abs(aspect(p) - 1) < 0.06
                     and near(p, (0, 255, 0), 40) < 100)  # the hardness, not the green of a scene before
    page.select_option("#attribute", "")  # grey (a probe marker from a test before may be drawn on it)
    wait_for_picture(page, lambda p: coloured(p).sum() < 400 and (p.min(axis=-1) < 230).mean() > 0.05)
    assert not BROWSER_ERRORS  # in any tab, in any test of this module so far


def test_controls_fit_the_panel(tabs):
    page = tabs[1]
    page.select_option("#attribute", "shore_hardness:scalar")
    panel = page.locator("#panel").bounding_box()
    for control in page.locator("#panel select, #panel input[type=range]").all():
        if control.is_visible():
            box = control.bounding_box()
            assert box["x"] >= panel["x"] and box["x"] + box["width"] <= panel["x"] + panel["width"] + 0.5
    assert page.locator("#panel").evaluate("e => e.scrollWidth <= e.clientWidth")  # nothing runs off sideways
