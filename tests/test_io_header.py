"""brdfgen/io/header.py: C/HLSL/GLSL header arrays of binary16 or binary32 words that
round-trip bit-exactly, say their real precision, pack two halves per shader uint in
packHalf2x16's layout, and compile (gcc; glslangValidator when installed)."""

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
    (".hlsl", "static const uint brdfgen_dfg[12] = {"),
    (".glsl", "const uint brdfgen_dfg[12] = uint[12]("),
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
    assert "24 half floats (IEEE binary16)" in text.split("\n")[1]
    if suffix in (".h", ".inc"):
        words = re.findall(r"0x[0-9a-f]{4}", text.split("*/", 1)[1])
        assert words[0] == "0x0000" and words[1] == "0x8000" and words[3] == "0x7bff"
    else:   # two halves per uint, the first in the low 16 bits
        words = re.findall(r"0x[0-9a-f]{8}", text.split("*/", 1)[1])
        assert words[0] == "0x80000000" and words[1] == "0x7bff03ff"


def test02_words_follow_c_order_with_interleaved_channels(tmp_path, rng):
    ds = _dataset(rng)
    io.write(tmp_path / "x.h", ds)
    body = (tmp_path / "x.h").read_text().split("*/", 1)[1]
    words = np.array([int(w, 16) for w in re.findall(r"0x([0-9a-f]{4})", body)], np.uint16)
    np.testing.assert_array_equal(words, ds.data.view(np.uint16).ravel())


@pytest.mark.parametrize("suffix", [".glsl", ".hlsl"])
@pytest.mark.parametrize("n", [5, 6])
def test02b_shader_words_are_pack_half_2x16(tmp_path, rng, suffix, n):
    """Value i is unpackHalf2x16(w[i >> 1])[i & 1]: value 2k in bits 0-15 of word k,
    value 2k + 1 in bits 16-31 (GLSL 4.60 §8.4); an odd count ends in +0.0."""
    axes = [Axis.regular("cos_theta", 0.0, 1.0, n, "linear", "nodes")]
    ds = Dataset(rng.random((n, 1)).astype(np.float16), axes, ("E",), {"lut": {"name": "e"}})
    io.write(tmp_path / f"e{suffix}", ds)
    body = (tmp_path / f"e{suffix}").read_text().split("*/", 1)[1]
    words = np.array([int(w, 16) for w in re.findall(r"0x([0-9a-f]{8})u", body)], np.uint32)
    assert words.size == -(-n // 2)
    i = np.arange(n)
    halves = ((words[i >> 1] >> (16 * (i & 1)).astype(np.uint32)) & 0xFFFF).astype(np.uint16)
    np.testing.assert_array_equal(halves.view(np.float16), ds.data[:, 0])
    if n % 2:
        assert words[-1] >> 16 == 0


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("suffix", [".h", ".inc", ".hlsl", ".glsl"])
def test02c_float32_words(tmp_path, rng, dtype, suffix):
    """float32 (and float64, narrowed) data are stored as binary32 words, and the header
    says so; read() gives the float32 values back bit-exactly."""
    axes = [Axis.regular("alpha", 0.0, 1.0, 3, "sqrt", "centers"),
            Axis.regular("cos_theta", 0.0, 1.0, 4, "linear", "nodes")]
    ds = Dataset(rng.random((3, 4, 2)).astype(dtype), axes, ("scale", "bias"),
                 {"lut": {"name": "dfg"}})
    io.write(tmp_path / f"x{suffix}", ds)
    text = (tmp_path / f"x{suffix}").read_text()
    assert "24 floats (IEEE binary32)" in text.split("\n")[1]
    assert ("stored as float32" in text.split("\n")[1]) == (dtype == np.float64)
    assert header.stored_dtype(ds) == "float32"
    if suffix == ".h":
        assert "static const uint32_t brdfgen_dfg[24] = {" in text
    words = np.array([int(w, 16) for w in re.findall(r"0x([0-9a-f]{8})", text.split("*/", 1)[1])],
                     np.uint32)
    np.testing.assert_array_equal(words.view(np.float32), ds.data.astype(np.float32).ravel())
    back = io.read(tmp_path / f"x{suffix}")
    assert back.data.dtype == np.float32
    assert back.data.tobytes() == ds.data.astype(np.float32).tobytes()
    # dtype= picks the other encoding
    io.write(tmp_path / f"y{suffix}", ds, dtype="float16")
    assert io.read(tmp_path / f"y{suffix}").data.dtype == np.float16
    with pytest.raises(InputError) as exc:
        io.write(tmp_path / f"z{suffix}", ds, dtype="float64")
    assert exc.value.parameter == "dtype"


#: A file written by format_version 1 (one binary16 value per word, also in GLSL).
V1_GLSL = """/* brdfgen LUT header (format_version 1) -- generated by brdfgen, do not edit.
 * brdfgen_dfg: 12 half floats = alpha[2] x cos_theta[3] x channels[2] (scale, bias), C order, channels interleaved.
 * decode: float v = unpackHalf2x16(brdfgen_dfg[i]).x;
 * brdfgen-json-begin
 * {"flavor": "glsl", "format_version": 1, "layout": {"axes": [{"name": "alpha", "periodic": false, "range": [0.0, 1.0], "sampling": "centers", "size": 2, "values": [0.0625, 0.5625], "warp": "sqrt"}, {"name": "cos_theta", "periodic": false, "range": [0.0, 1.0], "sampling": "nodes", "size": 3, "values": [0.0, 0.5, 1.0], "warp": "linear"}], "channels": ["scale", "bias"], "dtype": "float16", "shape": [2, 3, 2], "stored_dtype": "float16"}, "meta": {"lut": {"name": "dfg"}}, "symbol": "brdfgen_dfg", "words": 12}
 * brdfgen-json-end
 */
const uint brdfgen_dfg[12] = uint[12](
    0x0000u, 0x3000u, 0x3400u, 0x3600u, 0x3800u, 0x3900u, 0x3a00u, 0x3b00u,
    0x3c00u, 0x3c80u, 0x3d00u, 0x3d80u
);
"""


def test02d_reads_format_version_1(tmp_path):
    (tmp_path / "old.glsl").write_text(V1_GLSL)
    ds = io.read(tmp_path / "old.glsl")
    assert ds.data.dtype == np.float16 and ds.channels == ("scale", "bias")
    np.testing.assert_array_equal(ds.data.ravel(), np.arange(12) / 8)


def test03_comment_cannot_be_closed_early(tmp_path, rng):
    ds = _dataset(rng, {"note": "a */ in a string, and a 0x1234 too", "lut": {"name": "x"}})
    io.write(tmp_path / "x.h", ds)
    text = (tmp_path / "x.h").read_text()
    assert text.count("*/") == 1
    assert io.read(tmp_path / "x.h").meta == ds.meta


_HALF_TO_FLOAT_C = """
#include <math.h>
static double half_to_double(unsigned h) {   /* IEEE binary16, finite values */
    int e = (h >> 10) & 31; double m = h & 1023; double s = (h >> 15) ? -1.0 : 1.0;
    return s * (e ? ldexp(1024.0 + m, e - 25) : ldexp(m, -24));
}
"""


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test04_c_header_compiles(tmp_path, rng):
    """The .h and .inc of a float16 and of a float32 LUT compile with -Wall -Werror, and a
    program decoding them as the header's comment says prints the dataset's values."""
    ds = _dataset(rng)
    ds32 = Dataset(rng.random((3, 4, 2)).astype(np.float32), ds.axes, ds.channels,
                   {"lut": {"name": "dfg32"}})
    io.write(tmp_path / "lut.h", ds)
    io.write(tmp_path / "lut.inc", ds)
    io.write(tmp_path / "lut32.h", ds32)
    src = tmp_path / "main.c"
    src.write_text('#include <stdio.h>\n#include <string.h>\n#include "lut.h"\n'
                   '#include "lut32.h"\n' + _HALF_TO_FLOAT_C +
                   "static const uint16_t again[] = {\n#include \"lut.inc\"\n};\n"
                   "int main(void) {\n"
                   "  for (unsigned i = 0; i < 24; i++) printf(\"%.17g\\n\", "
                   "half_to_double(brdfgen_dfg[i]));\n"
                   "  for (unsigned i = 0; i < 24; i++) { float v; "
                   "memcpy(&v, &brdfgen_dfg32[i], 4); printf(\"%.9g\\n\", v); }\n"
                   "  return (int)(sizeof(brdfgen_dfg) != sizeof(again)) + "
                   "(brdfgen_dfg[5] != again[5]);\n}\n")
    exe = tmp_path / "main"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Werror", "-o", str(exe), str(src), "-lm"],
                   check=True, cwd=tmp_path)
    out = subprocess.run([str(exe)], capture_output=True, text=True)
    assert out.returncode == 0
    got = np.array([float(x) for x in out.stdout.split()])
    np.testing.assert_array_equal(got[:24], ds.data.astype(np.float64).ravel())
    np.testing.assert_array_equal(got[24:].astype(np.float32), ds32.data.ravel())


def _shader(tmp_path, ds, suffix):
    io.write(tmp_path / f"lut{suffix}", ds)
    return (tmp_path / f"lut{suffix}").read_text()


@pytest.mark.skipif(shutil.which("glslangValidator") is None,
                    reason="glslangValidator not installed (Debian glslang-tools)")
@pytest.mark.parametrize("dtype", [np.float16, np.float32])
def test04b_shader_headers_compile(tmp_path, rng, dtype):
    """The .glsl header compiles as GLSL 4.50 (to SPIR-V) and ES 3.00, the .hlsl one as
    HLSL (glslang's front end to SPIR-V), each with its decode line from the comment."""
    ds = _dataset(rng)
    ds = Dataset(ds.data.astype(dtype), ds.axes, ds.channels, ds.meta)
    decode = {np.float16: ("unpackHalf2x16(brdfgen_dfg[i >> 1])[i & 1u]",
                           "f16tof32(brdfgen_dfg[i >> 1] >> ((i & 1u) * 16u))"),
              np.float32: ("uintBitsToFloat(brdfgen_dfg[i])", "asfloat(brdfgen_dfg[i])")}[dtype]
    glsl = _shader(tmp_path, ds, ".glsl")
    assert decode[0].replace("1u]", "1]") in glsl or decode[0] in glsl
    spv = ["-V", "-o", str(tmp_path / "t.spv")]
    for version, args in (("#version 450", spv), ("#version 300 es\nprecision highp float;", [])):
        src = tmp_path / "t.frag"
        src.write_text(f"{version}\n{glsl}\nlayout(location = 0) out vec4 color;\n"
                       "void main() {\n  uint i = uint(gl_FragCoord.x) % 24u;\n"
                       f"  color = vec4({decode[0]}, 0.0, 0.0, 1.0);\n}}\n")
        r = subprocess.run(["glslangValidator", *args, str(src)],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stdout + r.stderr
    hlsl = _shader(tmp_path, ds, ".hlsl")
    src = tmp_path / "t.hlsl"
    src.write_text(f"{hlsl}\nfloat4 main(float4 pos : SV_Position) : SV_Target {{\n"
                   f"  uint i = uint(pos.x) % 24u;\n  return float4({decode[1]}, 0, 0, 1);\n}}\n")
    r = subprocess.run(["glslangValidator", "-V", "-D", "-e", "main", "-S", "frag", "-o",
                        str(tmp_path / "h.spv"), str(src)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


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
        io.write(tmp_path / "y.h", big, dtype="float16")
    assert exc.value.parameter == "data" and not (tmp_path / "y.h").exists()
    huge = Dataset(np.full((3, 4, 2), 1e39), ds.axes, ds.channels, {})
    with pytest.raises(InputError) as exc:
        io.write(tmp_path / "y.h", huge)
    assert exc.value.parameter == "data" and "float32 range" in str(exc.value)
    assert not (tmp_path / "y.h").exists()


def test06_damaged_files_are_refused(tmp_path, rng):
    ds = _dataset(rng)
    io.write(tmp_path / "x.h", ds)
    text = (tmp_path / "x.h").read_text()
    cut = tmp_path / "cut.h"
    cut.write_text(text[: text.rindex("0x")])                 # a word missing
    with pytest.raises(InputError, match="damaged"):
        io.read(cut)
    bad = tmp_path / "bad.h"
    bad.write_text(text.replace('"format_version": 2', '"format_version": 2,,'))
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
