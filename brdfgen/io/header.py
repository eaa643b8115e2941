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
from .checks import MAX_JSON_BYTES, damaged, exact_product, open_regular, parse_json, \
    read_exact
from .dataset import Dataset, layout_from_json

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
    """One data word: 0x and ``hex_digits`` hex digits, an optional u (shader flavours),
    not inside an identifier.  :func:`_scan_words` finds exactly its matches, vectorised."""
    return re.compile(r"(?<![A-Za-z0-9_])0x([0-9a-fA-F]{%d})u?(?![A-Za-z0-9_])" % hex_digits)


#: Bytes of the file scanned for words at once (bounds the scan's temporaries).
_SCAN_BLOCK = 1 << 18
#: Bytes each block is read with beyond its end: what the pattern's look-ahead needs.
_LOOKAHEAD = 12
_IDENT = np.zeros(256, bool)
for _c in b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_":
    _IDENT[_c] = True
_HEX = np.full(256, -1, np.int64)
for _i, _c in enumerate(b"0123456789abcdef"):
    _HEX[_c] = _i
for _i, _c in enumerate(b"ABCDEF"):
    _HEX[_c] = 10 + _i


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


def _values(words: np.ndarray, doc: dict, n_values: int) -> np.ndarray:
    """The values' bit patterns from the file's words, undoing the two-per-uint packing in
    place (the words' array is reused: no copy of the data beyond the result)."""
    if doc.get("values_per_word", 1) != 2:
        return words
    out = np.empty(2 * words.size, np.uint16)
    out[0::2] = words                     # the low 16 bits (the cast truncates)
    np.right_shift(words, np.uint32(16), out=words)
    out[1::2] = words
    return out[:n_values]


def _scan_words(f, start: int, size: int, out: np.ndarray, digits: int, path) -> int:
    """Fill ``out`` with the data words of the file ``f`` from byte ``start`` to ``size``
    (what follows the comment block): the matches of :func:`_word_pattern` in order,
    found :data:`_SCAN_BLOCK` bytes at a time with array operations (each block is read
    with the byte before it and the bytes after it the pattern's look-around needs).
    Returns how many there are; more than ``out`` holds is an error."""
    k = 0
    pad = np.full(_LOOKAHEAD, ord(" "), np.uint8)
    shifts = (4 * np.arange(digits - 1, -1, -1, dtype=np.int64))[:, None]
    for s in range(start, size, _SCAN_BLOCK):
        e = min(size, s + _SCAN_BLOCK)
        lo = max(start, s - 1)
        f.seek(lo)
        raw = np.frombuffer(f.read(min(size, e + _LOOKAHEAD) - lo), np.uint8)
        blk = np.concatenate([pad[:1 - (s - lo)], raw, pad])
        m = e - s
        i = 1 + np.flatnonzero((blk[1:1 + m] == ord("0")) & (blk[2:2 + m] == ord("x")))
        hexes = _HEX[np.stack([blk[i + 2 + j] for j in range(digits)])]
        after = blk[i + 2 + digits]
        end = np.where(after == ord("u"), blk[i + 3 + digits], after)
        ok = ~_IDENT[blk[i - 1]] & np.all(hexes >= 0, axis=0) & ~_IDENT[end]
        words = (hexes[:, ok] << shifts).sum(axis=0)
        if k + words.size > out.size:
            raise damaged(path, FORMAT, f"more data words than the {out.size} the header "
                          "states")
        out[k:k + words.size] = words
        k += words.size
    return k


def _stored_layout(doc: dict, path) -> tuple:
    """(stored dtype, hex digits per word, values per word) the JSON block states,
    checked against each other (format_version 1: binary16, 4 digits, one per word)."""
    lay = doc["layout"]
    dtype = lay.get("stored_dtype", "float16")
    digits = doc.get("word_hex_digits", 4)
    per = doc.get("values_per_word", 1)
    if dtype not in _DTYPES or (digits, per) not in ((_DTYPES[dtype][0] // 4, 1), (8, 2)) or \
            (per == 2 and dtype != "float16"):
        raise damaged(path, FORMAT, f"stored dtype {dtype!r} in {digits!r}-digit words, "
                      f"{per!r} per word, is not a layout brdfgen writes")
    return dtype, digits, per


def read(path) -> Dataset:
    """Read a brdfgen LUT header (format_version 1 or 2).  The JSON block is parsed
    first and the word count it states checked against the file's size before the words
    are read, block by block, into the returned array; a file that is not valid raises
    :class:`~brdfgen.errors.DamagedFileError`."""
    f, size = open_regular(path, FORMAT)
    with f:
        magic = MAGIC.encode()
        limit = len(magic) + MAX_JSON_BYTES + 4096
        head = read_exact(f, min(size, limit + 2), path, FORMAT, "comment block")
        if not head.startswith(magic):
            raise damaged(path, FORMAT, "no leading brdfgen comment block (not a brdfgen LUT "
                          "header)")
        end_comment = head.find(b"*/", len(magic))
        if end_comment < 0:
            raise damaged(path, FORMAT, "the leading comment block does not end (no '*/' in "
                          f"its first {limit} bytes)")
        comment = head[:end_comment]
        del head
        if not comment.isascii():
            raise damaged(path, FORMAT, "the comment block holds non-ASCII bytes")
        text = comment.decode("ascii")
        b, e = text.find(_BEGIN), text.find(_END)
        if not 0 <= b < e:
            raise damaged(path, FORMAT, "JSON block not found in the comment")
        lines = (line.strip() for line in text[b + len(_BEGIN):e].splitlines())
        block = "".join(line[1:].strip() if line.startswith("*") else line for line in lines)
        doc = parse_json(block.encode("ascii"), path, FORMAT, "the JSON block")
        try:
            axes, channels, shape = layout_from_json(doc.get("layout"))
        except InputError as exc:
            raise damaged(path, FORMAT, str(exc)) from None
        dtype, digits, per = _stored_layout(doc, path)
        n_values = exact_product(shape)
        n_words = -(-n_values // per)
        stated = doc.get("words"), doc.get("values", n_values)
        if stated != (n_words, n_values) or any(isinstance(v, bool) for v in stated):
            raise damaged(path, FORMAT, f"the JSON block states {stated[0]!r} words of "
                          f"{stated[1]!r} values, the layout {list(shape)} needs {n_words} "
                          f"of {n_values}")
        body = size - end_comment
        if n_words > body // (2 + digits):
            raise damaged(path, FORMAT, f"{n_words} words cannot fit in the {body} bytes "
                          "after the comment (truncated)")
        meta = doc.get("meta", {})
        if not isinstance(meta, dict):
            raise damaged(path, FORMAT, "'meta' is not an object")
        words = np.empty(n_words, np.uint32 if digits == 8 else np.uint16)
        got = _scan_words(f, end_comment, size, words, digits, path)
    if got != n_words:
        raise damaged(path, FORMAT, f"{got} words, expected {n_words} (truncated or edited)")
    bits = _values(words, doc, n_values)
    return Dataset(bits.view(dtype).reshape(shape), axes, channels, meta)
