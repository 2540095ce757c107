"""Off-screen renders of known designs read back as pixels: the top view shows a red → blue gradient left
to right, a section shows the interior gradient that the surface does not, the volume rendering shows the
interior through the surface, and nothing warns about a missing X display."""

import subprocess
import sys

import numpy as np
import pytest
import pyvista as pv
from matplotlib import colormaps
from PIL import Image

import wfab as wf
from wfab.cli import main
from wfab.viewer import render_preview
from wfab.viewer.fields import DesignFields
from wfab.viewer.scene import SceneSettings, SectionPlane, TransferFunction, draw_scene


def red_to_blue_bar():
    t = wf.clamp((wf.X + 40) / 80, 0, 1)
    return wf.box((80, 30, 10)).with_attribute("color_rgba", wf.vec4(1 - t, 0, t, 1))


def hard_core_sphere():
    """Shore 60 on the surface, rising 1 Shore A per mm of depth to 80 at the centre."""
    return wf.sphere(20).with_attribute("shore_hardness", wf.clamp(60 - wf.D, 60, 90))


def pixels(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def near_viridis(image: np.ndarray, low: float, high: float, tolerance: int = 25) -> int:
    """Pixels within ``tolerance`` of viridis colours between ``low`` and ``high`` (0..1 of the colour bar)."""
    colours = (colormaps["viridis"](np.linspace(low, high, 16))[:, :3] * 255).astype(int)
    distance = np.abs(image[:, :, None, :] - colours[None, None]).max(axis=-1).min(axis=-1)
    return int((distance < tolerance).sum())


def test_top_view_gradient_runs_red_to_blue_left_to_right(tmp_path):
    image = pixels(render_preview(red_to_blue_bar(), tmp_path / "top.png", "color_rgba", 40, view="top"))
    body = (np.abs(image[..., 0] - image[..., 2]) > 60) & (image[..., 1] < 40)  # saturated red/blue, not axes
    assert body.sum() > 20000
    rows, cols = np.nonzero(body)
    redness = (image[rows, cols, 0] - image[rows, cols, 2]).astype(float)
    assert np.corrcoef(cols, redness)[0, 1] < -0.95  # red on the left (-x), blue on the right (+x)
    left, right = cols < np.percentile(cols, 10), cols > np.percentile(cols, 90)
    assert image[rows[left], cols[left], 0].mean() > 150 and image[rows[left], cols[left], 2].mean() < 60
    assert image[rows[right], cols[right], 2].mean() > 150 and image[rows[right], cols[right], 0].mean() < 60


def test_section_shows_an_interior_gradient_the_surface_hides(tmp_path):
    surface = pixels(render_preview(hard_core_sphere(), tmp_path / "iso.png", "shore_hardness", 40))
    section = pixels(render_preview(hard_core_sphere(), tmp_path / "cut.png", "shore_hardness", 40,
                                    view="section"))
    bar = slice(None, 760)  # leave the colour bar (right) out of the count
    assert near_viridis(section[:, bar], 0.75, 1.0) > 300  # the hard core on the cut
    assert near_viridis(surface[:, bar], 0.5, 1.0) == 0  # the surface is Shore 60 everywhere
    assert near_viridis(surface[:, bar], 0.0, 0.1) > 20000


def test_volume_rendering_shows_the_core_through_the_surface():
    fields = DesignFields(hard_core_sphere(), device="cpu")
    image = fields.sample_image(40)
    plotter = pv.Plotter(off_screen=True, window_size=(400, 400))
    plotter.set_background("black")
    transfer = TransferFunction(low=60.0, high=80.0, opacity_low=0.0, opacity_high=0.05)  # soft: transparent
    draw_scene(plotter, image, SceneSettings(fields.entry("shore_hardness"), mode="volume", transfer=transfer,
                                             axes=False))
    plotter.view_isometric()
    shot = plotter.screenshot(return_img=True).astype(int)
    plotter.close()
    centre, rim = shot[180:220, 180:220], shot[20:40, 180:220]
    green, blue = centre[..., 1].mean(), centre[..., 2].mean()
    assert green > 80 and green > 1.3 * blue  # the green-yellow core, not the purple of Shore 60 (G = 1)
    assert rim.max() < 30  # outside the sphere: background


def test_cli_section_view_without_display_warnings(tmp_path):
    design = tmp_path / "d.py"
    design.write_text("import wfab as wf\n"
                      "design = wf.sphere(20).with_attribute('shore_hardness', wf.clamp(60 - wf.D, 60, 90))\n")
    env = {k: v for k, v in __import__("os").environ.items() if k not in ("DISPLAY", "VTK_DEFAULT_OPENGL_WINDOW")}
    result = subprocess.run([sys.executable, "-m", "wfab", "preview", str(design), "--attr", "shore_hardness",
                             "--view", "section", "--resolution", "32", "-o", str(tmp_path / "s.png")],
                            capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stderr[-1500:]
    assert "X server" not in result.stderr and "WARN" not in result.stderr
    assert near_viridis(pixels(tmp_path / "s.png")[:, :760], 0.75, 1.0) > 200


def test_cli_unknown_view_is_refused(tmp_path, capsys):
    design = tmp_path / "d.py"
    design.write_text("import wfab as wf\ndesign = wf.sphere(5)\n")
    with pytest.raises(SystemExit) as exit_:
        main(["preview", str(design), "--view", "side", "-o", str(tmp_path / "s.png")])
    assert exit_.value.code != 0 and "side" in capsys.readouterr().err
    assert not (tmp_path / "s.png").exists()


def test_volume_rendering_is_cut_open_by_a_section_plane():
    fields = DesignFields(hard_core_sphere(), device="cpu")
    image = fields.sample_image(40)
    shots = []
    for planes in ([], [SectionPlane("z", 0.0)]):
        plotter = pv.Plotter(off_screen=True, window_size=(400, 400))
        draw_scene(plotter, image, SceneSettings(fields.entry("shore_hardness"), mode="volume", planes=planes,
                                                 axes=False))
        plotter.view_isometric()
        shots.append(plotter.screenshot(return_img=True).astype(int)[:, :340])  # colour bar left out
        plotter.close()
    whole, cut = shots
    assert near_viridis(cut, 0.85, 1.0) > 300  # the hard core on the cut, not hidden by the volume above it
    assert near_viridis(whole, 0.85, 1.0) < near_viridis(cut, 0.85, 1.0) / 10
