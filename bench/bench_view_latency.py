"""Interaction latency of ``wfab view DESIGN`` measured in headless Chromium (Debian's /usr/bin/chromium).

Measured, each from the browser's side:
  * url: seconds from starting ``wfab view`` to the printed URL;
  * first picture: seconds from opening the URL to a non-blank view;
  * rotation (browser): intervals between the frames vtk.js drew (WebGL draw calls seen in an animation
    frame) while dragging in the view;
  * volume and cut volume rotation: in the browser, frame intervals as above; on the server (an older
    viewer), a drag in the view to the next changed picture;
  * plane / attribute / geometry-only / volume: a control change to a changed picture (screenshot polling,
    whose own cost, printed as ``poll``, bounds the resolution).

Usage: python bench/bench_view_latency.py [DESIGN] [--coarse 32] [--fine 64] [--repeats 3]
Prints one line per measurement and the load average (the machine may be shared).
"""

from __future__ import annotations

import argparse
import io
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "viewer"))
from viewer_browser import CHROMIUM, CHROMIUM_FLAGS, ViewServer, set_range  # noqa: E402

COUNT_DRAWS_JS = """(() => { window.__wfabDraws = 0;
  for (const proto of [WebGLRenderingContext.prototype, WebGL2RenderingContext.prototype]) {
    for (const name of ['drawArrays', 'drawElements']) {
      const original = proto[name];
      proto[name] = function (...args) { window.__wfabDraws++; return original.apply(this, args); };
    }
  } })();"""
START_FRAMES_JS = """() => { window.__wfabFrames = []; window.__wfabRecording = true;
  let draws = window.__wfabDraws;
  function tick(now) {
    if (window.__wfabDraws !== draws) { window.__wfabFrames.push(now); draws = window.__wfabDraws; }
    if (window.__wfabRecording) requestAnimationFrame(tick);
  }
  requestAnimationFrame(tick); }"""
STOP_FRAMES_JS = "() => { window.__wfabRecording = false; return window.__wfabFrames; }"


def view(page) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(page.locator("#view").screenshot())).convert("RGB")).astype(int)


def changed(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape != b.shape or (np.abs(a - b).max(axis=-1) > 30).mean() > 0.002


def time_to_change(page, action, timeout: float = 60.0) -> float:
    """Seconds from ``action()`` to the first screenshot of the view that differs from the one before."""
    before = view(page)
    start = time.perf_counter()
    action()
    while time.perf_counter() - start < timeout:
        if changed(view(page), before):
            return time.perf_counter() - start
    return float("nan")


def drag(page, dx: float = 160, dy: float = 90, steps: int = 30) -> None:
    """A drag from the view's centre, its moves spread over ``steps`` times 15 ms (as a hand's are)."""
    box = page.locator("#view").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for step in range(1, steps + 1):
        page.mouse.move(x + dx * step / steps, y + dy * step / steps)
        time.sleep(0.015)
    page.mouse.up()


def browser_rotation(page) -> list[float]:
    """Intervals (ms) between frames the browser drew (WebGL draw calls seen) while a drag rotates the view."""
    page.evaluate(START_FRAMES_JS)
    drag(page, steps=60)
    time.sleep(0.3)
    return list(np.diff(page.evaluate(STOP_FRAMES_JS)))


def report(name: str, values: list[float], unit: str = "s") -> None:
    values = [v for v in values if np.isfinite(v)]
    if not values:
        print(f"{name:34s} no measurement")
        return
    median = statistics.median(values)
    print(f"{name:34s} median {median:8.3f} {unit}  max {max(values):8.3f} {unit}  (n={len(values)})")


def measure(page, repeats: int) -> None:
    poll = []
    for _ in range(3):
        start = time.perf_counter()
        view(page)
        poll.append(time.perf_counter() - start)
    report("poll (one screenshot of the view)", poll)
    intervals = browser_rotation(page)
    report("rotation (browser), frame interval", intervals, "ms")
    print(f"{'':34s} {len(intervals) + 1} frames drawn during the drag")
    attribute = page.input_value("#attribute")
    page.check("#plane0_on")
    plane = [time_to_change(page, lambda v=v: set_range(page, "#plane0_pos", v)) for v in (300, 700, 400)[:repeats]]
    report("plane slider -> new picture", plane)
    geometry = [time_to_change(page, lambda: page.select_option("#attribute", "")),
                time_to_change(page, lambda: page.select_option("#attribute", attribute))]
    report("attribute change -> new picture", geometry)
    page.uncheck("#plane0_on")
    volume = [time_to_change(page, lambda: page.select_option("#mode", "volume"))]
    where = drawn_where(page)
    report(f"surface -> volume ({where}) picture", volume)
    volume_rotation(page, "volume", repeats)
    page.check("#plane0_on")
    time.sleep(2.0)
    volume_rotation(page, "cut volume", repeats)
    page.uncheck("#plane0_on")
    page.select_option("#mode", "surface")


def volume_rotation(page, name: str, repeats: int) -> None:
    """Rotating the volume: frame intervals where the browser draws it, drag -> picture where the server does."""
    where = drawn_where(page)
    if where == "browser":
        time.sleep(1.0)
        intervals = browser_rotation(page)
        report(f"{name} rotation (browser), frame interval", intervals, "ms")
        print(f"{'':34s} {len(intervals) + 1} frames drawn during the drag")
        return
    report(f"{name} rotation (server), drag -> picture",
           [time_to_change(page, lambda: drag(page, 60, 0, 5)) for _ in range(repeats)])


def drawn_where(page) -> str:
    """Where the view is drawn now: "browser" or "server" (a viewer without the line: volumes on the server)."""
    line = page.locator("#drawn_where")
    if not line.count():
        return "server" if page.input_value("#mode") == "volume" else "browser"
    return "browser" if "browser" in line.inner_text() else "server"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("design", nargs="?", default="examples/10_calibration_bar.py")
    parser.add_argument("--coarse", type=int, default=32)
    parser.add_argument("--fine", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs)")
    start = time.perf_counter()
    server = ViewServer(args.design, "--coarse", str(args.coarse), "--fine", str(args.fine), "--device", "cpu")
    report("start -> URL printed", [time.perf_counter() - start])
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
            page = browser.new_context(viewport={"width": 1200, "height": 760}).new_page()
            page.add_init_script(COUNT_DRAWS_JS)
            start = time.perf_counter()
            page.goto(server.url)
            page.wait_for_selector("#view", timeout=60000)
            while (np.abs(view(page) - 255).max(axis=-1) > 40).mean() < 0.02:
                time.sleep(0.05)
            report("URL opened -> first picture", [time.perf_counter() - start])
            page.wait_for_function("(document.querySelector('#status')?.innerText || '').startsWith('refined')",
                                   timeout=300000)
            report("URL opened -> refined sampling", [time.perf_counter() - start])
            measure(page, args.repeats)
            browser.close()
    finally:
        server.stop()
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
