"""Fuzzing every reader (issue 15): valid files of each format mutated by hypothesis --
bit flips, bytes set to 0x00/0xff, truncations, appended junk, header fields and JSON
numbers set to extremes, damaged sidecars -- are read by the format's own reader.  Each
read returns a valid Dataset or raises brdfgen.InputError, nothing else, and allocates
(tracemalloc) at most the file's size plus a fixed bound: the readers check every stated
size against the file before they allocate it (brdfgen/io/checks.py).

The default suite runs a few seconds per reader (derandomized: the same examples every
run); ``-m slow`` runs many more, randomized."""

from __future__ import annotations

import re
import shutil
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from brdfgen.errors import InputError
from brdfgen.io import exr, header, merl, merl4d, npy, read, rgl
from brdfgen.manifest import load_manifest

from damaged_files import (EXT, EXTREME_FLOATS, EXTREME_INTS, MERL4D_FIELDS,
                           NPY_FIELDS, RGL_FIELDS, assert_valid_dataset, make_valid, set_field,
                           sidecar, total_size, traced_peak)

READERS = {"merl4d": merl4d.read, "npy": npy.read, "exr": exr.read, "header": header.read,
           "merl": merl.read, "rgl": rgl.read}
FIELDS = {"merl4d": MERL4D_FIELDS, "npy": NPY_FIELDS, "rgl": RGL_FIELDS}
#: The fixed bound of the allocation a read may add to the file's size: a block being read
#: and decoded (brdfgen.io.checks.READ_BLOCK, 1 MiB; MERL's decoding holds three of its
#: size) plus parsing a small file's JSON.
FIXED_BOUND = 4 << 20
#: OpenEXR decodes into the binding's arrays, then into the dataset: twice the decoded
#: size, which a header may state up to MAX_EXPANSION times the file's size.
SIZE_FACTOR = {"exr": 2 * 1032}
#: examples per reader: (default suite, -m slow)
EXAMPLES = {"merl4d": (250, 5000), "npy": (250, 5000), "exr": (120, 2500),
            "header": (200, 4000), "merl": (12, 200), "rgl": (250, 5000),
            "manifest": (250, 5000)}
_NUMBER = re.compile(rb"-?\d+(\.\d+)?(e[-+]?\d+)?")


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz-valid")
    files = {fmt: make_valid(folder, fmt) for fmt in EXT}
    files["manifest"] = _valid_manifest(folder)
    return files


def _valid_manifest(folder: Path) -> Path:
    import json
    entry = {"output": "outputs[0]", "kind": "table", "name": "t", "format": "merl4d",
             "describe": "merl4d, t", "spec_hash": "a" * 64, "spec_parts": {"material": "b"},
             "data_hash": "c" * 64, "hash_of": "decoded data",
             "summary": {"R": {"min": 0.0, "max": 1.0, "mean": 0.5, "non_finite": 0,
                               "negative": 0}},
             "shape": [5, 4, 6, 3], "channels": ["R", "G", "B"], "dtype": "float32",
             "device": "cpu", "device_id": "cpu 1", "precision": "float32",
             "tolerance": {"rtol": 0.001, "atol": 1e-06},
             "recipe": {"kind": "table", "format": "merl4d", "resolution": [5, 4, 6]},
             "source": "baked", "brdfgen_version": "0", "local": {"size": 1, "mtime_ns": 2}}
    doc = {"brdfgen_manifest": 1, "scene": "../s.toml", "brdfgen_version": "0",
           "kernels_digest": "d" * 64, "outputs": {"out/t.brdf4d": entry,
                                                    "../x/u.npy": dict(entry, format="npy")}}
    path = folder / "m.manifest.json"
    path.write_text(json.dumps(doc, indent=1))
    return path


# -- mutations ------------------------------------------------------------------------------

@st.composite
def mutation(draw, size: int, fields):
    """One edit of a file of ``size`` bytes, as a (kind, arguments) tuple."""
    kinds = ["flip", "byte", "truncate", "append", "number"] + (["field"] if fields else [])
    kind = draw(st.sampled_from(kinds))
    if kind == "flip":
        return kind, draw(st.integers(0, max(0, size - 1))), draw(st.integers(0, 7))
    if kind == "byte":
        return kind, draw(st.integers(0, max(0, size - 1))), draw(
            st.sampled_from([0x00, 0xFF, 0x80, ord('"'), ord("{"), ord("9")]))
    if kind == "truncate":
        return kind, draw(st.integers(0, max(0, size - 1)))
    if kind == "append":
        return kind, draw(st.binary(min_size=1, max_size=64))
    if kind == "number":
        return kind, draw(st.integers(0, 10 ** 6)), draw(st.sampled_from(
            [b"0", b"-1", b"1e308", b"-1e308", b"1e999", b"2147483648", b"18446744073709551615",
             b"4294967232", b"100000", b"NaN", b"null", b'"x"', b"[]", b"{}", b"true",
             b"9" * 5000]))
    offset, fmt = draw(st.sampled_from(fields))
    values = EXTREME_FLOATS if fmt.endswith("d") else EXTREME_INTS
    return kind, offset, fmt, draw(st.sampled_from(values))


def apply(raw: bytes, edit) -> bytes:
    kind, *args = edit
    data = bytearray(raw)
    if kind == "flip" and data:
        data[args[0] % len(data)] ^= 1 << args[1]
    elif kind == "byte" and data:
        data[args[0] % len(data)] = args[1]
    elif kind == "truncate":
        del data[args[0]:]
    elif kind == "append":
        data += args[0]
    elif kind == "number":
        found = list(_NUMBER.finditer(bytes(data)))
        if found:
            m = found[args[0] % len(found)]
            data[m.start():m.end()] = args[1]
    elif kind == "field":
        set_field(data, *args)
    return bytes(data)


def _fuzz(fmt: str, files: dict, work: Path, n: int, derandomize: bool):
    src = files[fmt]
    raw = src.read_bytes()
    side_raw = sidecar(src).read_bytes() if sidecar(src).is_file() else None
    target = work / src.name
    reader = load_manifest if fmt == "manifest" else READERS[fmt]
    fields = FIELDS.get(fmt, [])
    seen = {"examples": 0, "datasets": 0}

    @settings(max_examples=n, deadline=None, derandomize=derandomize, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(data=st.data())
    def run(data):
        on_sidecar = side_raw is not None and data.draw(st.booleans(), label="sidecar")
        base = side_raw if on_sidecar else raw
        edits = data.draw(st.lists(mutation(len(base), [] if on_sidecar else fields),
                                   min_size=1, max_size=4), label="edits")
        out = base
        for edit in edits:
            out = apply(out, edit)
        target.write_bytes(raw if on_sidecar else out)
        if side_raw is not None:
            sidecar(target).write_bytes(out if on_sidecar else side_raw)
        with warnings.catch_warnings():
            # a MERL sidecar that no longer matches is ignored with a warning, by design
            warnings.simplefilter("ignore", UserWarning)
            result, peak = traced_peak(lambda: reader(target))
        seen["examples"] += 1
        size = total_size(target)
        assert peak <= SIZE_FACTOR.get(fmt, 1) * size + FIXED_BOUND, (peak, size)
        if isinstance(result, InputError):
            assert str(result).startswith(f"{target}") or fmt == "manifest", str(result)
            return
        assert not isinstance(result, BaseException), repr(result)
        seen["datasets"] += 1
        if fmt == "manifest":
            assert isinstance(result, dict) and isinstance(result["outputs"], dict)
        else:
            assert_valid_dataset(result)
    run()
    print(f"fuzz {fmt}: {seen['examples']} examples, {seen['datasets']} read as valid")
    assert seen["examples"] >= n // 2


def _formats():
    return list(EXT) + ["manifest"]


@pytest.mark.parametrize("fmt", _formats())
def test01_mutated_files_give_a_dataset_or_input_error(valid, tmp_path, fmt):
    _fuzz(fmt, valid, tmp_path, EXAMPLES[fmt][0], derandomize=True)


@pytest.mark.slow
@pytest.mark.parametrize("fmt", _formats())
def test02_mutated_files_long_run(valid, tmp_path, fmt):
    _fuzz(fmt, valid, tmp_path, EXAMPLES[fmt][1], derandomize=False)


@pytest.mark.parametrize("fmt", ["merl4d", "npy", "rgl"])
def test03_dispatch_of_mutated_files(valid, tmp_path, fmt):
    """brdfgen.io.read picks the reader by the first bytes: a file damaged there still
    ends in InputError (whichever reader got it), never a traceback."""
    src = valid[fmt]
    raw = src.read_bytes()
    if sidecar(src).is_file():
        shutil.copy(sidecar(src), sidecar(tmp_path / src.name))
    for cut in range(0, 80):
        (tmp_path / src.name).write_bytes(raw[:cut] + bytes(80 - cut))
        with pytest.raises(InputError):
            read(tmp_path / src.name)


def test04_the_bounds_are_the_readers():
    from brdfgen.io.checks import MAX_EXPANSION, READ_BLOCK
    assert FIXED_BOUND == 4 * READ_BLOCK and SIZE_FACTOR["exr"] == 2 * MAX_EXPANSION
