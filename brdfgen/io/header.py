"""C/C++, HLSL and GLSL source headers holding a LUT as an array of IEEE 754 bit patterns.

The data are written as hex words, the way Filament ships its DFG LUT (``dfg.inc``,
docs/luts.md §5): the dataset in C order, channels interleaved (the last index fastest).
The stored precision follows the dataset: float16 data (``brdfgen lut --dtype float16``)
become binary16 words, float32 and float64 data binary32 words (float64 is narrowed, and
the header says so) -- or ``dtype=`` picks one.  A comment block in front says which and
carries everything else -- axes with their values, warps, sampling, channel names and the
metadata -- as one JSON document, which :func:`read` parses back, so a file round-trips
bit-exactly to a Dataset of the stored dtype.

The extension picks the flavour (option ``flavor`` overrides it):

===========  ==========================================================================
``.h``       C/C++: ``static const uint16_t <symbol>[N] = { ... };`` (uint32_t for
             float32; stdint.h)
``.inc``     the words alone, comma separated, to ``#include`` inside an initializer
             (Filament's dfg.inc convention)
``.hlsl``    ``static const uint <symbol>[M] = { ... };`` -- float16: two values per
             uint, value i = ``f16tof32(w[i >> 1] >> ((i & 1) * 16))``; float32:
             ``asfloat(w[i])``
``.glsl``    ``const uint <symbol>[M] = uint[M](...);`` -- float16: two values per uint
             in packHalf2x16's layout (value 2k in the low 16 bits, 2k + 1 in the high
             ones), value i = ``unpackHalf2x16(w[i >> 1])[i & 1]`` (GLSL 4.20 / ES 3.00);
             float32: ``uintBitsToFloat(w[i])``
===========  ==========================================================================

2D LUTs are rows of the first axis (v) of columns of the second (u), so the array is the
texture in memory order; 3D/4D data are the stacked slices of brdfgen's other formats.
Files of format_version 1 (binary16, one value per word in every flavour) still read.
"""

from __future__ import annotations

import json
import re

import numpy as np

from ..errors import InputError
from .atomic import atomic_write_bytes
from .dataset import Axis, Dataset

FORMAT = "header"
EXTENSIONS = (".h", ".inc", ".hlsl", ".glsl")
MAGIC = "/* brdfgen LUT header"
FORMAT_VERSION = 2
_BEGIN, _END = "brdfgen-json-begin", "brdfgen-json-end"
_FLAVORS = {".h": "c", ".inc": "inc", ".hlsl": "hlsl", ".glsl": "glsl"}
#: Stored dtypes -> (bits of one value, the unsigned type of its bit pattern).
_DTYPES = {"float16": (16, np.uint16), "float32": (32, np.uint32)}
#: Flavours whose words are 32-bit shader uints: two binary16 values share one.
_PACKED = ("hlsl", "glsl")
_SYMBOL = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def _word_pattern(hex_digits: int):
    return re.compile(r"(?<![A-Za-z0-9_])0x([0-9a-fA-F]{%d})u?(?![A-Za-z0-9_])" % hex_digits)


def sniff(head: bytes) -> bool:
    return head.startswith(MAGIC.encode())


def stored_dtype(ds: Dataset, dtype: str | None = None) -> str:
    """The dtype a header of ``ds`` stores: ``dtype`` if given, else float16 for float16
    data and float32 for everything else (float64 is narrowed)."""
    if dtype is None:
        return "float16" if np.asarray(ds.data).dtype == np.float16 else "float32"
    if dtype not in _DTYPES:
        raise InputError("dtype", f"{dtype!r} is not one of {', '.join(_DTYPES)} (header "
                         "words hold IEEE binary16 or binary32 bit patterns)")
    return dtype


def _symbol(ds: Dataset, symbol: str | None) -> str:
    if symbol is None:
        name = str(ds.meta.get("lut", {}).get("name", "lut"))
        symbol = "brdfgen_" + re.sub(r"[^A-Za-z0-9_]", "_", name)
    if not _SYMBOL.match(symbol):
        raise InputError("symbol", f"{symbol!r} is not a C identifier")
    return symbol


def _comment_json(doc: dict) -> str:
    text = json.dumps(doc, sort_keys=True)
    # JSON may escape '/' as '\/': that keeps a '*/' in a string from closing the comment
    return text.replace("*/", "*\\/")


def _decode_line(flavor: str, dtype: str, symbol: str) -> str:
    """How a shader or program gets value i back (the summary's last line)."""
    if dtype == "float16":
        return {"c": "convert each uint16_t with an IEEE binary16-to-float routine",
                "inc": "static const uint16_t T[] = {\\n#include \"this file\"\\n}; then "
                       "convert each word with an IEEE binary16-to-float routine",
                "hlsl": f"float v = f16tof32({symbol}[i >> 1] >> ((i & 1) * 16));",
                "glsl": f"float v = unpackHalf2x16({symbol}[i >> 1])[i & 1];"}[flavor]
    return {"c": f"float v; memcpy(&v, &{symbol}[i], 4); (string.h)",
            "inc": "static const uint32_t T[] = {\\n#include \"this file\"\\n}; then "
                   "memcpy each word into a float",
            "hlsl": f"float v = asfloat({symbol}[i]);",
            "glsl": f"float v = uintBitsToFloat({symbol}[i]);"}[flavor]


def _summary(ds: Dataset, symbol: str, flavor: str, dtype: str, n: int, n_words: int) -> list:
    axes = " x ".join(f"{a.name}[{a.values.size}]" for a in ds.axes)
    kind = {"float16": "half floats (IEEE binary16)",
            "float32": "floats (IEEE binary32)"}[dtype]
    narrowed = " (computed in float64, stored as float32)" \
        if dtype == "float32" and np.asarray(ds.data).dtype == np.float64 else ""
    per = f", packed two per uint ({n_words} words)" if n_words != n else ""
    lines = [f"{MAGIC} (format_version {FORMAT_VERSION}) -- generated by brdfgen, do not edit.",
             f" * {symbol}: {n} {kind}{narrowed}{per} = {axes} x channels"
             f"[{len(ds.channels)}] ({', '.join(ds.channels)}), C order, channels interleaved.",
             " * Index i of (i0, i1, ..., c): ((i0 * n1 + i1) * ... ) * n_channels + c."]
    for a in ds.axes:
        lo, hi = a.range
        lines.append(f" * axis {a.name}: {a.values.size} {a.sampling} over [{lo:.9g}, "
                     f"{hi:.9g}], evenly spaced in {a.warp}({a.name}).")
    lut = ds.meta.get("lut", {})
    if lut.get("integrand"):
        lines.append(f" * integrand: {lut['integrand']}.".replace("*/", "* /"))
    lines.append(f" * decode: {_decode_line(flavor, dtype, symbol)}")
    return lines


def _words(bits: np.ndarray, dtype: str, flavor: str) -> tuple:
    """(words, hex digits per word): the values' bit patterns, two binary16 values per
    32-bit word in the shader flavours (packHalf2x16's layout; an odd count is padded with
    +0.0)."""
    if dtype == "float16" and flavor in _PACKED:
        pairs = np.zeros(-(-bits.size // 2) * 2, np.uint32)
        pairs[:bits.size] = bits
        return pairs[0::2] | (pairs[1::2] << np.uint32(16)), 8
    return bits, 4 if dtype == "float16" else 8


def write(path, ds: Dataset, flavor: str | None = None, symbol: str | None = None,
          words_per_line: int = 8, dtype: str | None = None, **_):
    """Write ``ds`` as a header of binary16 or binary32 words (see :func:`stored_dtype`;
    values beyond the stored type's range would become inf and are refused)."""
    from pathlib import Path
    path = Path(path)
    if flavor is None:
        flavor = _FLAVORS.get(path.suffix.lower(), "c")
    if flavor not in _FLAVORS.values():
        raise InputError("flavor", f"{flavor!r} is not one of {', '.join(_FLAVORS.values())}")
    dtype = stored_dtype(ds, dtype)
    data = np.asarray(ds.data)
    with np.errstate(over="ignore"):
        stored = data.astype(dtype)
    if not np.all(np.isfinite(stored)) and np.all(np.isfinite(data)):
        raise InputError("data", f"values exceed the {dtype} range "
                         f"({float(np.finfo(dtype).max):.6g})")
    bits = np.ascontiguousarray(stored).view(_DTYPES[dtype][1]).ravel()
    words, digits = _words(bits, dtype, flavor)
    symbol = _symbol(ds, symbol)
    layout = ds.layout_json()
    layout["stored_dtype"] = dtype
    doc = {"format_version": FORMAT_VERSION, "layout": layout, "meta": ds.meta,
           "symbol": symbol, "flavor": flavor, "values": int(bits.size),
           "words": int(words.size), "word_hex_digits": digits,
           "values_per_word": 2 if dtype == "float16" and flavor in _PACKED else 1}
    lines = _summary(ds, symbol, flavor, dtype, bits.size, words.size)
    lines += [f" * {_BEGIN}", " * " + _comment_json(doc), f" * {_END}", " */"]
    suffix = "u" if flavor in ("glsl", "hlsl") else ""
    body = []
    for i in range(0, words.size, words_per_line):
        chunk = words[i:i + words_per_line]
        body.append("    " + ", ".join(f"0x{int(w):0{digits}x}{suffix}" for w in chunk) + ",")
    if body and flavor == "glsl":
        body[-1] = body[-1].rstrip(",")
    n = words.size
    guard = f"{symbol.upper()}_H"
    ctype = "uint16_t" if digits == 4 else "uint32_t"
    if flavor == "c":
        out = lines + [f"#ifndef {guard}", f"#define {guard}", "#include <stdint.h>", "",
                       f"static const {ctype} {symbol}[{n}] = {{"] + body + ["};", "",
                                                                             "#endif"]
    elif flavor == "hlsl":
        out = lines + [f"static const uint {symbol}[{n}] = {{"] + body + ["};"]
    elif flavor == "glsl":
        out = lines + [f"const uint {symbol}[{n}] = uint[{n}]("] + body + [");"]
    else:
        out = lines + body
    atomic_write_bytes(path, ("\n".join(out) + "\n").encode("ascii"))


def _values(words: np.ndarray, doc: dict) -> np.ndarray:
    """The values' bit patterns from the file's words (undoing the two-per-uint packing)."""
    if doc.get("values_per_word", 1) == 2:
        words = words.astype(np.uint32)
        lo = (words & np.uint32(0xFFFF)).astype(np.uint16)
        hi = (words >> np.uint32(16)).astype(np.uint16)
        return np.stack([lo, hi], -1).ravel()[:doc["values"]]
    return words


def read(path) -> Dataset:
    text = open(path, "rb").read().decode("ascii", errors="replace")
    if not text.startswith(MAGIC):
        raise InputError(str(path), "not a brdfgen LUT header (no leading comment block)")
    end_comment = text.find("*/", len(MAGIC))
    b, e = text.find(_BEGIN), text.find(_END)
    if end_comment < 0 or not 0 <= b < e < end_comment:
        raise InputError(str(path), "damaged brdfgen header: JSON block not found")
    raw = "".join(line.strip()[1:].strip() if line.strip().startswith("*") else line.strip()
                  for line in text[b + len(_BEGIN):e].splitlines())
    try:
        doc = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise InputError(str(path), f"damaged brdfgen header: bad JSON ({exc})") from None
    lay = doc["layout"]
    # format_version 1: one binary16 value per 4-digit word in every flavour
    dtype = lay.get("stored_dtype", "float16")
    digits = doc.get("word_hex_digits", 4)
    if dtype not in _DTYPES or digits not in (4, 8):
        raise InputError(str(path), f"damaged brdfgen header: stored dtype {dtype!r}, "
                         f"{digits}-digit words")
    words = np.array([int(m, 16) for m in _word_pattern(digits).findall(text, end_comment)],
                     np.uint32 if digits == 8 else np.uint16)
    n_values = int(np.prod(lay["shape"]))
    if words.size != doc["words"] or doc.get("values", words.size) != n_values:
        raise InputError(str(path), f"damaged brdfgen header: {words.size} words, expected "
                         f"{doc['words']}")
    bits = _values(words, doc).astype(_DTYPES[dtype][1])
    if bits.size != n_values:
        raise InputError(str(path), f"damaged brdfgen header: {bits.size} values, expected "
                         f"{n_values}")
    data = bits.view(dtype).reshape(lay["shape"])
    return Dataset(data, [Axis.from_json(a) for a in lay["axes"]], lay["channels"], doc["meta"])
