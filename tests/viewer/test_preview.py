"""The off-screen preview: the rendered PNG shows the surface coloured by the attribute, grey where the
attribute is undefined, on a white background."""

import numpy as np
from PIL import Image

import wfab as wf
from wfab.cli import main
from wfab.viewer import preview_grid, render_preview

VIRIDIS_LOW, VIRIDIS_HIGH = np.array([68, 1, 84]), np.array([253, 231, 37])


def design():
    bar = wf.box((100, 30, 10)).with_attribute("shore_hardness", wf.linear(65, 85, (-38, 0, 0), (38, 0, 0)))
    return bar | wf.box((20, 40, 4)).translate((-55, 0, 0))


def near(pixels: np.ndarray, colour: np.ndarray, tolerance: int = 40) -> int:
    return int((np.abs(pixels[..., :3].astype(int) - colour).max(axis=-1) < tolerance).sum())


def test_preview_grid_carries_the_attribute():
    image = preview_grid(design(), "shore_hardness", resolution=40)
    values = image.point_data["value"]
    inside = image.point_data["sdf"] <= 0
    assert np.nanmin(values[inside]) >= 65 - 1e-4 and np.nanmax(values[inside]) <= 85 + 1e-4
    assert np.isnan(values[inside]).any()  # the tab has no hardness


def test_render_shows_gradient_ends_and_undefined_grey(tmp_path):
    out = render_preview(design(), tmp_path / "bar.png", "shore_hardness", resolution=48)
    pixels = np.asarray(Image.open(out).convert("RGB"))
    assert pixels.shape[:2] == (600, 900)
    assert near(pixels, VIRIDIS_LOW) > 500 and near(pixels, VIRIDIS_HIGH) > 500
    greys = (np.ptp(pixels.astype(int), axis=-1) < 8) & (pixels[..., 0] > 60) & (pixels[..., 0] < 200)
    assert greys.sum() > 500
    assert (pixels == 255).all(axis=-1).mean() > 0.3  # background


def test_cli_preview(tmp_path, capsys):
    path = tmp_path / "d.py"
    path.write_text("import wfab as wf\ndesign = wf.sphere(5).with_attribute('color_rgba', wf.vec4(1, 0, 0, 1))\n")
    code = main(["preview", str(path), "--attr", "color_rgba", "--resolution", "32", "-o", str(tmp_path / "s.png")])
    assert code == 0, capsys.readouterr().err
    pixels = np.asarray(Image.open(tmp_path / "s.png").convert("RGB")).astype(int)
    reddish = (pixels[..., 0] > 100) & (pixels[..., 1] < 60) & (pixels[..., 2] < 60)
    assert reddish.sum() > 1000
