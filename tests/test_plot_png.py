"""The building blocks of the pictures: PNG files through Pillow, matplotlib's colour maps,
colour-science's sRGB transfer, and the pixel-exact matplotlib figure the plots compose."""

import numpy as np
import pytest

from brdfgen.errors import InputError
from brdfgen.plot.colormap import (LUMINANCE_WEIGHTS, apply_colormap, colormap_table,
                                   luminance, scalar_to_unit, srgb_encode, tonemap)
from brdfgen.plot.figure import PixelFigure, text_size
from brdfgen.plot.png import decode_png, encode_png, read_png, write_png


@pytest.mark.parametrize("channels", [None, 2, 3, 4])
def test01_round_trip(rng, channels):
    shape = (17, 23) if channels is None else (17, 23, channels)
    img = rng.integers(0, 256, shape, dtype=np.uint8)
    back = decode_png(encode_png(img))
    np.testing.assert_array_equal(back.reshape(img.shape), img)


def test02_reads_png_written_by_vtk(tmp_path, rng):
    """A PNG from another writer (VTK's libpng, with its own row filters) reads back."""
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonDataModel import vtkImageData
    from vtkmodules.vtkIOImage import vtkPNGWriter
    h, w = 31, 45
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.stack([(xx * 5) % 256, (yy * 7) % 256, (xx * yy) % 256], -1).astype(np.uint8)
    img[5:9, 5:30] = rng.integers(0, 256, (4, 25, 3))
    vimg = vtkImageData()
    vimg.SetDimensions(w, h, 1)
    arr = numpy_to_vtk(img[::-1].reshape(-1, 3), deep=True)
    vimg.GetPointData().SetScalars(arr)
    wr = vtkPNGWriter()
    wr.SetFileName(str(tmp_path / "v.png"))
    wr.SetInputData(vimg)
    wr.Write()
    np.testing.assert_array_equal(read_png(tmp_path / "v.png"), img)


def test03_damaged_and_bad_input(tmp_path):
    data = bytearray(encode_png(np.arange(48, dtype=np.uint8).reshape(4, 4, 3)))
    data[-20] ^= 0xFF                     # inside the image data
    with pytest.raises(InputError) as exc:
        decode_png(bytes(data))
    assert exc.value.parameter == "png"
    with pytest.raises(InputError):
        decode_png(b"GIF89a")
    with pytest.raises(InputError) as exc:
        encode_png(np.zeros((4, 4, 3), np.float32))
    assert exc.value.parameter == "image"
    write_png(tmp_path / "a.png", np.full((3, 5, 3), 7, np.uint8))
    assert read_png(tmp_path / "a.png").shape == (3, 5, 3)


def test04_colormaps_and_scales():
    v = colormap_table("viridis", 5)
    # the published viridis table's end points (matplotlib's _cm_listed data)
    np.testing.assert_allclose(v[0], [0.267004, 0.004874, 0.329415], atol=1e-6)
    np.testing.assert_allclose(v[-1], [0.993248, 0.906157, 0.143936], atol=1e-6)
    assert np.all(np.diff(colormap_table("viridis", 64) @ [0.2126, 0.7152, 0.0722]) > 0)
    # Moreland's cool-warm: blue to red through a neutral grey
    cw = colormap_table("coolwarm", 3)
    np.testing.assert_allclose(cw[0], [0.2298, 0.2987, 0.7537], atol=2e-3)
    np.testing.assert_allclose(cw[-1], [0.7057, 0.0156, 0.1502], atol=2e-3)
    mid = apply_colormap(np.array([0.5]), "coolwarm")[0]
    assert abs(int(mid[0]) - int(mid[2])) < 6          # diverging: neutral in the middle
    t = scalar_to_unit(np.array([1e-3, 1e-2, 1.0, 0.0, np.nan]), 1e-3, 1.0, "log")
    np.testing.assert_allclose(t[:4], [0.0, 1 / 3, 1.0, 0.0])
    assert np.isnan(t[4])
    assert tuple(apply_colormap(np.array([np.nan]), nan_color=(1, 0, 0))[0]) == (255, 0, 0)
    with pytest.raises(InputError) as exc:
        colormap_table("jet")
    assert exc.value.parameter == "colormap"


def test05_srgb_luminance_tonemap():
    # IEC 61966-2-1: linear below 0.0031308, then 1.055 x^(1/2.4) - 0.055
    x = np.array([0.0, 0.001, 0.0031308, 0.2158, 0.5, 1.0, 2.0])
    want = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.minimum(x, 1.0) ** (1 / 2.4) - 0.055)
    np.testing.assert_allclose(srgb_encode(x), want, atol=1e-12)
    np.testing.assert_allclose(LUMINANCE_WEIGHTS, [0.2126, 0.7152, 0.0722])
    assert luminance(np.array([1.0, 1.0, 1.0])) == pytest.approx(1.0)
    np.testing.assert_array_equal(tonemap(np.array([[0.0, 1.0, 4.0]]), 0.0)[0], [0, 255, 255])
    assert tonemap(np.array([[0.5, 0.5, 0.5]]), 1.0)[0, 0] == 255
    assert tonemap(np.array([[0.2158, 0.2158, 0.2158]]))[0, 0] == 128   # sRGB 128 = 0.2158
    r = tonemap(np.array([[1.0, 1.0, 1.0]]), 0.0, "reinhard")[0, 0]
    assert r == np.round(srgb_encode(0.5) * 255)


def test06_figure_places_pixels_exactly_and_draws_text(rng):
    img = rng.integers(0, 256, (37, 53, 3), dtype=np.uint8)
    fig = PixelFigure(200, 120)
    fig.image(img, 31, 17)
    fig.text("θh = 45°", 120, 100, 12, anchor="lt")
    out = fig.render()
    assert out.shape == (120, 200, 3) and out.dtype == np.uint8
    np.testing.assert_array_equal(out[17:54, 31:84], img)       # unresampled, in place
    (x0, y0, x1, y1), = fig.text_boxes()
    assert x0 == pytest.approx(120, abs=1) and y0 == pytest.approx(100, abs=1)
    inside = out[int(y0):int(y1) + 1, int(x0):int(x1) + 1]
    assert (inside < 128).any()                               # the glyphs are drawn
    w, h = text_size("θh = 45°", 12)
    assert x1 - x0 == pytest.approx(w, abs=1) and 8 < h < 20
    rest = out.copy()
    rest[17:54, 31:84] = 255
    rest[int(y0):int(y1) + 1, int(x0):int(x1) + 1] = 255
    assert (rest == 255).all()                                # and nothing else
