"""Damaged files (issue 15): every reader -- brdfgen.io.read, each format's reader,
``brdfgen info`` and the manifest reader -- turns every malformed file into one
brdfgen.DamagedFileError / InputError naming the file and what is wrong (CLI: exit 2),
and checks every size a header states against the file before allocating it."""

from __future__ import annotations

import json
import os
import re
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest

from brdfgen.scene import verify as scene_verify
from brdfgen.cli import main
from brdfgen.errors import DamagedFileError, InputError
from brdfgen.io import exr, header, merl, merl4d, npy, read, rgl
from brdfgen.manifest import load_manifest

from damaged_files import (EXT, assert_valid_dataset, make_valid, set_field, sidecar,
                           traced_peak, with_json)

READERS = {"merl4d": merl4d.read, "npy": npy.read, "exr": exr.read, "header": header.read,
           "merl": merl.read, "rgl": rgl.read}
#: Allocation a refused crafted header may cost (parsing it, the error message).
SMALL = 1 << 20


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    folder = tmp_path_factory.mktemp("valid")
    return {fmt: make_valid(folder, fmt) for fmt in EXT}


def _copy(valid, fmt, folder: Path, name: str = None) -> Path:
    src = valid[fmt]
    dst = folder / (name or src.name)
    dst.write_bytes(src.read_bytes())
    if sidecar(src).is_file():
        sidecar(dst).write_bytes(sidecar(src).read_bytes())
    return dst


def _refused(path: Path, fmt: str, pattern: str) -> DamagedFileError:
    """path read by its format's reader and by brdfgen.io.read: DamagedFileError naming
    the file and matching pattern, both times, with little allocated."""
    for reader in (READERS[fmt], read):
        exc, peak = traced_peak(lambda: reader(path))
        assert isinstance(exc, DamagedFileError), f"{reader.__module__}: {exc!r}"
        assert str(exc).startswith(f"{path}: not a valid "), str(exc)
        assert re.search(pattern, str(exc)), str(exc)
        assert exc.path == path and exc.parameter == str(path)
        assert peak < SMALL + 2 * path.stat().st_size, peak
    return exc


@pytest.mark.parametrize("fmt", list(EXT))
def test01_empty_and_truncated_files(valid, tmp_path, fmt):
    p = _copy(valid, fmt, tmp_path)
    raw = p.read_bytes()
    p.write_bytes(b"")
    _refused(p, fmt, "the file is empty")
    # the last cut removes the last data value's last byte (a header ends in "};" lines)
    last = raw.rindex(b"0x") + 5 if fmt == "header" else len(raw) - 1
    for cut in (1, 7, len(raw) // 2, last):
        p.write_bytes(raw[:cut])
        _refused(p, fmt, ".")


def test02_merl4d_crafted_header_sizes(valid, tmp_path):
    p = _copy(valid, "merl4d", tmp_path)
    raw = bytearray(p.read_bytes())
    cases = [((12, "<I", 0), "header size 0"), ((12, "<I", 0xFFFFFFC0), "header size 4294967232"),
             ((12, "<I", 32), "header size 32"),
             ((32 + 16, "<Q", 1 << 31), f"{(1 << 31) * 24} cells"),
             ((32 + 16, "<Q", 1 << 40), f"{(1 << 40) * 24} cells"),
             ((32 + 16, "<Q", (1 << 64) - 1), "cells"),
             ((32 + 16, "<Q", 0), "at least one sample"),
             ((28, "<I", 0xFFFFFFFF), "metadata of 4294967295 bytes"),
             ((24, "<I", 12), "dtype code 12"), ((16, "<I", 9), "9 axes"),
             ((32 + 24, "<d", float("nan")), "not finite"),
             ((32 + 56, "<I", 6), "unknown flags")]
    for (offset, fmt, value), pattern in cases:
        bad = bytearray(raw)
        set_field(bad, offset, fmt, value)
        p.write_bytes(bad)
        _refused(p, "merl4d", re.escape(pattern))
    # non-ASCII / non-printable names in the fixed records
    for offset, name in ((32, b"th\xe9ta_h"), (32, b"\x01"), (32 + 3 * 64, b"\xff")):
        bad = bytearray(raw)
        bad[offset:offset + len(name)] = name
        p.write_bytes(bad)
        _refused(p, "merl4d", "name")
    # metadata that is not UTF-8 / not an object
    h, used = struct.unpack_from("<I", raw, 12)[0], 32 + 3 * 64 + 3 * 8
    bad = bytearray(raw)
    bad[used] = 0xFF
    p.write_bytes(bad)
    _refused(p, "merl4d", "metadata is not UTF-8")
    assert h % 64 == 0


def test03_npy_crafted_shape_dtype_and_sidecars(valid, tmp_path):
    p = _copy(valid, "npy", tmp_path)
    raw = p.read_bytes()
    head_len = struct.unpack_from("<H", raw, 8)[0]
    text = raw[10:10 + head_len].decode("latin1")

    def with_header(new: str) -> bytes:
        return raw[:10] + new.ljust(head_len - 1).encode("latin1") + b"\n" + raw[10 + head_len:]
    p.write_bytes(with_header(re.sub(r"'shape': \([^)]*\)",
                                     "'shape': (100000, 100000, 100000, 3)", text)))
    _refused(p, "npy", r"3000000000000000 values")
    p.write_bytes(with_header(text.replace("'<f4'", "'|O'")))
    _refused(p, "npy", "dtype")
    p.write_bytes(with_header(text.replace("'<f4'", "'<c8'")))
    _refused(p, "npy", "dtype")
    p.write_bytes(with_header(text.replace("'shape': (", "'shape': (0, ")))
    _refused(p, "npy", "shape")
    bad = bytearray(raw)
    set_field(bad, 8, "<H", 0xFFFF)
    p.write_bytes(bad)
    _refused(p, "npy", "array header of 65535 bytes")
    p.write_bytes(raw)
    side = sidecar(p)
    good = side.read_text()
    with_json(side, lambda d: d.pop("layout"))
    _refused(p, "npy", "layout: must be a JSON object")
    side.write_text(good)
    with_json(side, lambda d: d["layout"].update(shape=[5, 4, 7, 3]))
    _refused(p, "npy", "layout.shape")
    side.write_text(good)
    with_json(side, lambda d: d["layout"]["axes"][0].update(values=[0.1, float("nan")]))
    _refused(p, "npy", ".")
    side.write_text(good.replace('"theta_h"', '"\\udcff"', 1))
    _refused(p, "npy", "not a name")
    side.write_text(good.replace('"R"', '"G"', 1))
    _refused(p, "npy", "repeats a name")
    side.write_bytes(b"\xff\xfe" + good.encode())
    _refused(p, "npy", "not UTF-8")
    side.write_text("[" * 100000)
    _refused(p, "npy", "nested too deeply|not JSON")
    side.write_text("[1, 2]")
    _refused(p, "npy", "not an object")
    side.unlink()
    _refused(p, "npy", "missing metadata sidecar")


def test04_exr_channels_attributes_and_crafted_window(valid, tmp_path):
    p = _copy(valid, "exr", tmp_path)
    raw = p.read_bytes()
    # wrong channel set: the layout names channels the image does not have
    p.write_bytes(raw.replace(b'"exr_channels": ["R", "G", "B"]',
                              b'"exr_channels": ["R", "G", "X"]'))
    _refused(p, "exr", "the image has channels")
    p.write_bytes(raw.replace(b'"exr_channels": ["R", "G", "B"]',
                              b'"exr_channels": ["R", "G", "G"]'))
    _refused(p, "exr", "exr_channels")
    # an attribute that is not JSON / not brdfgen's
    p.write_bytes(raw.replace(b'{"format_version":', b'{"format_version";', 1))
    _refused(p, "exr", "not JSON")
    p.write_bytes(raw.replace(b"brdfgen\x00string", b"brdfgeX\x00string", 1))
    _refused(p, "exr", "no 'brdfgen' attribute")
    # a channel name that is not UTF-8 (in the chlist attribute)
    i = raw.index(b"channels\x00chlist\x00") + len(b"channels\x00chlist\x00") + 4
    assert raw[i:i + 2] == b"B\x00"
    p.write_bytes(raw[:i] + b"\xff" + raw[i + 1:])
    _refused(p, "exr", ".")
    # a data window of 2^30 x 2^30 pixels in a 3 KB file: refused before any pixel
    key = b"dataWindow\x00box2i\x00"
    j = raw.index(key) + len(key) + 4
    for x1, y1 in ((1 << 30, 1 << 30), (4, (1 << 31) - 2), (1000, 15)):
        bad = bytearray(raw)
        struct.pack_into("<4i", bad, j, 0, 0, x1, y1)
        p.write_bytes(bad)
        _refused(p, "exr", ".")


def test05_exr_declared_size_is_checked_before_the_pixels_are_read(tmp_path, monkeypatch):
    """The decoded size a header claims is compared with the file's size (at most
    MAX_EXPANSION:1, deflate's bound) before the binding is asked for any pixel."""
    import OpenEXR
    from brdfgen.io import Axis, Dataset, write
    ds = Dataset(np.zeros((256, 64, 3), np.float32), [Axis.regular("a", 0.0, 1.0, 256),
                                                      Axis.regular("b", 0.0, 1.0, 64)],
                 ("R", "G", "B"))
    p = tmp_path / "zeros.exr"
    write(p, ds)
    assert_valid_dataset(exr.read(p))
    ratio = ds.data.nbytes / p.stat().st_size
    assert ratio > 4                                 # zeros compress
    opened = []
    real = OpenEXR.File

    def spy(*args, **kwargs):
        opened.append(kwargs.get("header_only", False))
        return real(*args, **kwargs)
    monkeypatch.setattr(OpenEXR, "File", spy)
    monkeypatch.setattr(exr, "MAX_EXPANSION", 2)
    exc = _refused(p, "exr", "more than the 2:1 any lossless compression reaches")
    assert opened and all(opened), opened            # header-only opens, never the pixels
    assert f"{ds.data.nbytes} bytes of pixels" in str(exc)


def test06_header_files(valid, tmp_path):
    p = _copy(valid, "header", tmp_path)
    text = p.read_text()
    p.write_text(text.replace('"words": 360', '"words": 10000000000'))
    _refused(p, "header", "states 10000000000 words")
    p.write_text(text.replace('"words": 360', '"words": 361'))
    _refused(p, "header", "states 361 words")
    p.write_text(text[: text.rindex("0x")])
    _refused(p, "header", "359 words, expected 360")
    p.write_bytes(text.encode().replace(b"generated by", b"gener\xe9ted by"))
    _refused(p, "header", "non-ASCII")
    p.write_text(text.replace('"shape": [5, 4, 6, 3]', '"shape": [5, 4, 6, 30000000000]'))
    _refused(p, "header", "layout.shape")
    p.write_text(text.replace("*/", "*", 1))
    _refused(p, "header", ".")
    p.write_text(text + "0x12345678,\n")
    _refused(p, "header", "more data words than the 360")
    p.write_text(text.replace('"word_hex_digits": 8', '"word_hex_digits": 4'))
    _refused(p, "header", "is not a layout brdfgen writes")
    # float16 packed two per uint (shader flavours): 180 words hold the 360 values
    from brdfgen.io import write
    from damaged_files import small_dataset
    g = tmp_path / "packed.glsl"
    write(g, small_dataset(np.float16))
    assert np.array_equal(header.read(g).data, small_dataset(np.float16).data)
    packed = g.read_text()
    g.write_text(packed.replace('"values_per_word": 2', '"values_per_word": 1'))
    _refused(g, "header", "is not a layout brdfgen writes")
    g.write_text(packed.replace('"values": 360', '"values": 359'))
    _refused(g, "header", "states 180 words of 359 values")


def test07_header_word_scan_matches_the_pattern():
    """The vectorised scan finds exactly what the documented pattern finds."""
    import io
    rng = np.random.default_rng(7)
    alphabet = list("0x3cAfu, _z\n}{;(") + ["0x", "0x3c00", "0x3c00u", "u0x1111", "a0x2222",
                                            "0x3f800000", "0x3f800000u"]
    for digits, dtype in ((4, np.uint16), (8, np.uint32)):
        pattern = header._word_pattern(digits)
        for trial in range(300):
            text = "".join(rng.choice(alphabet, rng.integers(0, 60)))
            want = [int(m, 16) for m in pattern.findall(text)]
            raw = text.encode()
            out = np.empty(len(want) + 1, dtype)
            got = header._scan_words(io.BytesIO(raw), 0, len(raw), out, digits, "x")
            assert list(out[:got]) == want, text
    # across block boundaries
    body = ("0x0001, " * 70000).encode()
    out = np.empty(70000, np.uint16)
    assert header._scan_words(io.BytesIO(body), 0, len(body), out, 4, "x") == 70000
    assert np.all(out == 1)


def test08_merl_sidecars(valid, tmp_path):
    p = _copy(valid, "merl", tmp_path)
    side = sidecar(p)
    good = side.read_text()
    with_json(side, lambda d: d.update(dtype="float128"))
    _refused(p, "merl", "dtype 'float128' is not one of float32, float64")
    side.write_text(good)
    with_json(side, lambda d: d.update(meta=[1]))
    _refused(p, "merl", "'meta' is not an object")
    side.write_text(good)
    raw = p.read_bytes()
    p.write_bytes(struct.pack("<3i", 90, 90, 1 << 30) + raw[12:])
    _refused(p, "merl", "header")
    # any bit pattern is a value: a signalling NaN (found by the slow fuzz) reads as NaN,
    # with no floating-point warning
    snan = bytearray(raw)
    snan[100:108] = struct.pack("<Q", 0x7FF0000000000001)
    p.write_bytes(snan)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        warnings.simplefilter("ignore", UserWarning)      # the sidecar no longer matches
        assert np.isnan(merl.read(p).data).sum() == 1
    # a sidecar that does not belong (or cannot be read) is ignored with a warning: MERL
    # files come from elsewhere too
    p.write_bytes(raw)
    side.write_text("{")
    with pytest.warns(UserWarning, match="unreadable sidecar ignored"):
        assert_valid_dataset(merl.read(p))


def test08b_rgl_tensor_files(valid, tmp_path):
    from damaged_files import rgl_fields
    from brdfgen.io.tensor_file import write_tensor_file
    p = _copy(valid, "rgl", tmp_path)
    raw = p.read_bytes()
    for (offset, fmt, value), pattern in (((14, "<I", 0xFFFFFFFF), ""),
                                          ((42, "<Q", 1 << 40), "runs past the end"),
                                          ((33, "<B", 99), "unknown dtype code 99"),
                                          ((12, "<B", 2), "version 2.0"),
                                          # the last field's ndim (found by the slow fuzz)
                                          ((raw.index(b"\x07\x00brdfgen") + 9, "<H", 255),
                                           "255 dimensions")):
        bad = bytearray(raw)
        set_field(bad, offset, fmt, value)
        p.write_bytes(bad)
        _refused(p, "rgl", re.escape(pattern))
    # two fields claiming the same bytes, each alone fitting the file: together they are
    # more than the file holds, so neither is allocated
    from brdfgen.io import tensor_file
    x = np.zeros(1000)
    head, offsets = tensor_file._header({"a": x, "b": x})
    head = bytearray(head)
    at = head.rindex(struct.pack("<Q", offsets[1]))
    head[at:at + 8] = struct.pack("<Q", offsets[0])
    p.write_bytes(bytes(head).ljust(offsets[0], b"\0") + x.tobytes())
    exc, peak = traced_peak(lambda: rgl.read(p))
    assert isinstance(exc, DamagedFileError) and "overlaps" in str(exc), exc
    assert peak < p.stat().st_size + SMALL
    fields = rgl_fields()
    for name, value, pattern in (("theta_i", np.float32([0.0, np.nan, 1.0]), "finite"),
                                 ("theta_i", np.float32([0.0, 0.0, 1.0]), "increasing"),
                                 ("rgb", np.zeros((1, 3, 3, 4, 5), np.float32), "inconsistent"),
                                 ("ndf", None, "missing field")):
        bad = dict(fields)
        if value is None:
            bad.pop(name)
        else:
            bad[name] = value
        write_tensor_file(p, bad)
        _refused(p, "rgl", pattern)


def test09_io_read_refuses_what_is_not_a_file(tmp_path):
    for bad, pattern in ((tmp_path, "is a folder"), (tmp_path / "none.npy", "not found"),
                         ("a\0b.npy", "NUL"), ("", "empty path")):
        with pytest.raises(InputError, match=pattern):
            read(bad)
    fifo = tmp_path / "pipe.npy"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="not a regular file"):
        read(fifo)


def test10_info_exit_2_naming_the_file_and_escaped_names(valid, tmp_path, capsys):
    for fmt in EXT:
        p = _copy(valid, fmt, tmp_path)
        p.write_bytes(p.read_bytes()[:100])
        assert main(["info", str(p)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"brdfgen: error: {p}: not a valid {fmt} file: ")
        assert err.count("\n") == 1 and "Traceback" not in err
    # a file name that is not UTF-8 prints escaped (stdout is strict UTF-8)
    odd = _copy(valid, "npy", tmp_path, name=os.fsdecode(b"t\xff\x01.npy"))
    assert main(["info", str(odd)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == f"file: {tmp_path}/t\\xff\\x01.npy"
    out.encode("utf-8")
    odd.write_bytes(b"")
    assert main(["info", str(odd)]) == 2
    assert "t\\xff\\x01.npy: not a valid npy file: the file is empty" in capsys.readouterr().err


# -- manifests ------------------------------------------------------------------------------

def _manifest(tmp_path, outputs) -> Path:
    p = tmp_path / "m.json"
    p.write_text(json.dumps({"brdfgen_manifest": 1, "outputs": outputs}))
    return p


ENTRY = {"output": "outputs[0]", "format": "merl4d", "kind": "table",
         "recipe": {"kind": "table"}, "data_hash": "0" * 64}


def test11_malformed_manifests(tmp_path):
    cases = [({"x.brdf4d": 5}, "an entry must be a JSON object, got int"),
             ({"x.brdf4d": [ENTRY]}, "got list"),
             ({"../../../../etc/hostname": ENTRY}, "does not end in a merl4d extension"),
             ({"/etc/x.brdf4d": ENTRY}, "absolute path"),
             ({"a/../../b.brdf4d": ENTRY}, "normalised"),
             ({"a//b.brdf4d": ENTRY}, "normalised"),
             ({"a\u0000.brdf4d": ENTRY}, "NUL"),
             ({"a\\b.brdf4d": ENTRY}, "backslash"),
             ({"x.brdf4d": dict(ENTRY, format="tiff")}, "format 'tiff'"),
             ({"x.brdf4d": dict(ENTRY, output=3)}, r"output: expected str, got int"),
             ({"x.brdf4d": dict(ENTRY, tolerance={"rtol": "a"})}, "tolerance.rtol"),
             ({"x.brdf4d": dict(ENTRY, tolerance=[1])}, "tolerance: expected dict"),
             ({"x.brdf4d": dict(ENTRY, recipe={"kind": "lut"})}, "recipe"),
             ({"x.brdf4d": {"format": "merl4d"}}, "needs 'output'")]
    for outputs, pattern in cases:
        p = _manifest(tmp_path, outputs)
        with pytest.raises(InputError, match=pattern) as exc:
            load_manifest(p)
        assert str(exc.value).startswith(f"{p}: ")
    p = tmp_path / "m.json"
    for raw, pattern in ((b"\xff{}", "not UTF-8"), (b"[" * 100000, "nested|JSON"),
                         (b"", "empty"), (b"[]", "not an object")):
        p.write_bytes(raw)
        with pytest.raises(InputError, match=pattern):
            load_manifest(p)
    # "../" keys as os.path.relpath writes them (a manifest outside the output folder)
    load_manifest(_manifest(tmp_path, {"../out/x.brdf4d": ENTRY}))


def test12_verify_never_reads_a_file_a_manifest_key_points_outside(tmp_path, capsys,
                                                                   monkeypatch):
    victim = tmp_path / "secret"
    victim.write_text("password")
    deep = tmp_path / "a" / "b"
    deep.mkdir(parents=True)
    key = os.path.relpath(victim, deep)
    p = _manifest(deep, {key: ENTRY})
    read_paths = []
    monkeypatch.setattr(scene_verify, "fingerprint_file", lambda path: read_paths.append(path))
    assert main(["verify", str(p)]) == 2
    err = capsys.readouterr().err
    assert f"outputs[{key!r}]: the key does not end in a merl4d extension" in err
    assert read_paths == []
