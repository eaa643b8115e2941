"""brdfgen/io/header.py: C/HLSL/GLSL half-float header arrays that round-trip bit-exactly."""

import re
import shutil
import subprocess

import numpy as np
import pytest

from brdfgen import io
from brdfgen.errors import InputError
from brdfgen.io import Axis, Dataset
from brdfgen.io import header


def _dataset(rng, meta=None):
    axes = [Axis.regular("alpha", 0.0, 1.0, 3, "sqrt", "centers"),
            Axis.regular("cos_theta", 0.0, 1.0, 4, "linear", "nodes")]
    data = rng.random((3, 4, 2)).astype(np.float16)
    data[0, 0] = [0.0, -0.0]
    data[0, 1] = [np.float16(6.1e-5), np.float16(65504.0)]          # subnormal-ish, max
    return Dataset(data, axes, ("scale", "bias"), meta or {"lut": {"name": "dfg"}})


@pytest.mark.parametrize("suffix,decl", [
    (".h", "static const uint16_t brdfgen_dfg[24] = {"),
    (".hlsl", "static const uint brdfgen_dfg[24] = {"),
    (".glsl", "const uint brdfgen_dfg[24] = uint[24]("),
    (".inc", None),
])
def test01_flavours_round_trip(tmp_path, rng, suffix, decl):
    ds = _dataset(rng)
    path = tmp_path / f"lut{suffix}"
    io.write(path, ds)
    text = path.read_text()
    assert text.startswith(header.MAGIC)
    if decl:
        assert decl in text
    else:
        assert "static" not in text.split("*/", 1)[1]        # the words alone
    back = io.read(path)
    assert back.data.dtype == np.float16
    assert back.data.tobytes() == ds.data.tobytes()
    assert back.meta == ds.meta and back.channels == ds.channels
    words = re.findall(r"0x[0-9a-f]{4}", text.split("*/", 1)[1])
    assert words[0] == "0x0000" and words[1] == "0x8000" and words[3] == "0x7bff"


def test02_words_follow_c_order_with_interleaved_channels(tmp_path, rng):
    ds = _dataset(rng)
    io.write(tmp_path / "x.h", ds)
    body = (tmp_path / "x.h").read_text().split("*/", 1)[1]
    words = np.array([int(w, 16) for w in re.findall(r"0x([0-9a-f]{4})", body)], np.uint16)
    np.testing.assert_array_equal(words, ds.data.view(np.uint16).ravel())


def test03_comment_cannot_be_closed_early(tmp_path, rng):
    ds = _dataset(rng, {"note": "a */ in a string, and a 0x1234 too", "lut": {"name": "x"}})
    io.write(tmp_path / "x.h", ds)
    text = (tmp_path / "x.h").read_text()
    assert text.count("*/") == 1
    assert io.read(tmp_path / "x.h").meta == ds.meta


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test04_c_header_compiles(tmp_path, rng):
    ds = _dataset(rng)
    io.write(tmp_path / "lut.h", ds)
    io.write(tmp_path / "lut.inc", ds)
    src = tmp_path / "main.c"
    src.write_text('#include "lut.h"\nstatic const uint16_t again[] = {\n#include "lut.inc"\n};\n'
                   "int main(void) { return (int)(sizeof(brdfgen_dfg) != sizeof(again)) + "
                   "(brdfgen_dfg[5] != again[5]); }\n")
    exe = tmp_path / "main"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Werror", "-o", str(exe), str(src)],
                   check=True, cwd=tmp_path)
    assert subprocess.run([str(exe)]).returncode == 0


def test05_bad_input(tmp_path, rng):
    ds = _dataset(rng)
    with pytest.raises(InputError) as exc:
        io.write(tmp_path / "x.h", ds, symbol="3d-lut")
    assert exc.value.parameter == "symbol"
    with pytest.raises(InputError) as exc:
        io.write(tmp_path / "x.h", ds, flavor="rust")
    assert exc.value.parameter == "flavor"
    big = Dataset(np.full((3, 4, 2), 1e6), ds.axes, ds.channels, {})
    with pytest.raises(InputError) as exc:
        io.write(tmp_path / "y.h", big)
    assert exc.value.parameter == "data" and not (tmp_path / "y.h").exists()


def test06_damaged_files_are_refused(tmp_path, rng):
    ds = _dataset(rng)
    io.write(tmp_path / "x.h", ds)
    text = (tmp_path / "x.h").read_text()
    cut = tmp_path / "cut.h"
    cut.write_text(text[: text.rindex("0x")])                 # a word missing
    with pytest.raises(InputError, match="damaged"):
        io.read(cut)
    bad = tmp_path / "bad.h"
    bad.write_text(text.replace('"format_version": 1', '"format_version": 1,,'))
    with pytest.raises(InputError, match="damaged"):
        io.read(bad)
    other = tmp_path / "other.h"
    other.write_text("static const int x = 0x1234;\n")
    with pytest.raises(InputError, match="not a brdfgen LUT header"):
        io.read(other)


def test07_sniffed_whatever_the_extension(tmp_path, rng):
    ds = _dataset(rng)
    io.write(tmp_path / "lut.h", ds)
    renamed = tmp_path / "lut.txt"
    renamed.write_bytes((tmp_path / "lut.h").read_bytes())
    assert io.read(renamed).data.tobytes() == ds.data.tobytes()
