"""The PNG codec, colour maps and text/figure helpers the plots are built from."""

import numpy as np
import pytest

from brdfgen.errors import InputError
from brdfgen.plot.colormap import apply_colormap, colormap_table, scalar_to_unit, tonemap
from brdfgen.plot.png import decode_png, encode_png, read_png, write_png
from brdfgen.plot.raster import Canvas, format_value, nice_ticks, text_mask


@pytest.mark.parametrize("channels", [None, 2, 3, 4])
def test01_round_trip(rng, channels):
    shape = (17, 23) if channels is None else (17, 23, channels)
    img = rng.integers(0, 256, shape, dtype=np.uint8)
    back = decode_png(encode_png(img))
    np.testing.assert_array_equal(back.reshape(img.shape), img)


def test02_reads_vtk_png_with_row_filters(tmp_path, rng):
    """VTK's writer (libpng) picks its own row filters: the decoder handles all five."""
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
    data = bytearray(encode_png(np.zeros((4, 4, 3), np.uint8)))
    data[40] ^= 0xFF
    with pytest.raises(InputError):
        decode_png(bytes(data))
    with pytest.raises(InputError):
        decode_png(b"GIF89a")
    with pytest.raises(InputError) as exc:
        encode_png(np.zeros((4, 4, 3), np.float32))
    assert exc.value.parameter == "image"
    write_png(tmp_path / "a.png", np.full((3, 5, 3), 7, np.uint8))
    assert read_png(tmp_path / "a.png").shape == (3, 5, 3)


def test04_colormaps_and_scales():
    v = colormap_table("viridis", 5)
    # the published viridis table's end points, within the fit's 0.013
    np.testing.assert_allclose(v[0], [0.267004, 0.004874, 0.329415], atol=0.013)
    np.testing.assert_allclose(v[-1], [0.993248, 0.906157, 0.143936], atol=0.013)
    assert np.all(np.diff(colormap_table("viridis", 64) @ [0.2126, 0.7152, 0.0722]) > 0)
    mid = apply_colormap(np.array([0.5]), "coolwarm")[0]
    assert abs(int(mid[0]) - int(mid[2])) < 3          # diverging: neutral in the middle
    t = scalar_to_unit(np.array([1e-3, 1e-2, 1.0, 0.0, np.nan]), 1e-3, 1.0, "log")
    np.testing.assert_allclose(t[:4], [0.0, 1 / 3, 1.0, 0.0])
    assert np.isnan(t[4])
    assert tuple(apply_colormap(np.array([np.nan]), nan_color=(1, 0, 0))[0]) == (255, 0, 0)
    np.testing.assert_array_equal(tonemap(np.array([[0.0, 1.0, 4.0]]), 0.0)[0], [0, 255, 255])
    assert tonemap(np.array([[0.5, 0.5, 0.5]]), 1.0)[0, 0] == 255
    assert tonemap(np.array([[0.2158, 0.2158, 0.2158]]))[0, 0] == 128   # sRGB 128 = 0.2158


def test05_ticks_and_text():
    assert nice_ticks(0.0, 1.0) == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert nice_ticks(1e-3, 1.0, "log") == [1e-3, 1e-2, 0.1, 1.0]
    assert [format_value(x) for x in (0, 0.5, 250, 2500, 1.5e-4)] == \
        ["0", "0.5", "250", "2.5e3", "1.5e-4"]
    m = text_mask("θh = 45°", 12)
    assert m.shape[0] >= 10 and m.shape[1] > 30 and 0.05 < m.mean() < 0.6
    cv = Canvas(80, 30)
    cv.text("Ag", 40, 15, 12, anchor="cm")
    assert (cv.pixels < 128).any() and (cv.pixels[:, :20] == 255).all()
