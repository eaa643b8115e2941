"""``brdfgen info FILE``: what a file brdfgen wrote holds — format, table spec, axes,
per-channel statistics (over cells with a value; counts of negative = no-value and of
non-finite cells) and metadata.  Works for every format brdfgen.io reads; large files are
memory-mapped and scanned in blocks.  A damaged file is one error naming it and what is
wrong (exit status 2), never a traceback; file names print escaped where they are not
text (brdfgen.errors.display_path)."""

from __future__ import annotations

import json

import numpy as np

#: Cells scanned per block for the statistics.
BLOCK = 1 << 22


def detect_format(path) -> str:
    """The brdfgen.io format name of a file (content sniffing first, as io.read does)."""
    from ..io import detect
    module = detect(path)
    return module.FORMAT if module is not None else "unknown"


def _blocks(data):
    """(m, C) float64 blocks of about BLOCK cells, sliced along the leading axes so a
    memory-mapped (possibly non-contiguous) table is never copied whole."""
    c = data.shape[-1]
    if data.ndim == 1 or int(np.prod(data.shape[:-1])) <= BLOCK or data.ndim == 2:
        flat = data.reshape(-1, c)
        for s in range(0, flat.shape[0], BLOCK):
            yield np.asarray(flat[s:s + BLOCK], np.float64)
        return
    for i in range(data.shape[0]):
        yield from _blocks(data[i])


def channel_stats(data) -> list:
    """Per channel: dict(min, max, mean over cells >= 0, negative, nonfinite, cells)."""
    c = data.shape[-1]
    n = int(np.prod(data.shape[:-1], dtype=np.int64))
    acc = [dict(min=np.inf, max=-np.inf, total=0.0, valid=0, negative=0, nonfinite=0)
           for _ in range(c)]
    for block in _blocks(data):
        for k in range(c):
            v = block[:, k]
            finite = np.isfinite(v)
            good = finite & (v >= 0.0)
            a = acc[k]
            a["nonfinite"] += int((~finite).sum())
            a["negative"] += int((finite & (v < 0.0)).sum())
            if good.any():
                g = v[good]
                a["min"] = min(a["min"], float(g.min()))
                a["max"] = max(a["max"], float(g.max()))
                a["total"] += float(g.sum())
                a["valid"] += int(good.sum())
    out = []
    for a in acc:
        mean = a["total"] / a["valid"] if a["valid"] else float("nan")
        out.append(dict(min=a["min"] if a["valid"] else float("nan"),
                        max=a["max"] if a["valid"] else float("nan"), mean=mean,
                        negative=a["negative"], nonfinite=a["nonfinite"], cells=n))
    return out


def _axis_line(a) -> str:
    extra = ", periodic" if a.periodic else ""
    return (f"  {a.name:10s} {a.values.size:6d} samples  range [{a.range[0]:.6g}, "
            f"{a.range[1]:.6g}]  warp {a.warp}  sampling {a.sampling}{extra}  "
            f"first {a.values[0]:.6g}  last {a.values[-1]:.6g}")


def describe(path) -> str:
    """The text ``brdfgen info`` prints."""
    from ..errors import display_path
    from ..io import read
    ds = read(path)
    fmt = detect_format(path)
    meta = ds.meta if isinstance(ds.meta, dict) else {}
    lines = [f"file: {display_path(path)}", f"format: {fmt}",
             f"shape: {'x'.join(str(n) for n in ds.data.shape[:-1])} x {len(ds.channels)} "
             f"channels, {ds.data.dtype}, {ds.data.size * ds.data.dtype.itemsize} bytes"]
    table = meta.get("table")
    if isinstance(table, dict):
        lines.append("spec: " + ", ".join(
            f"{k} {v}" for k, v in (("parameterization", table.get("parameterization")),
                                    ("folds", table.get("folds")),
                                    ("symmetries", table.get("symmetries")),
                                    ("inexact folds", table.get("inexact_folds")),
                                    ("units", table.get("units")),
                                    ("cosine weighted", table.get("cosine_weighted")))
            if v not in (None, [])))
    lines.append("axes:")
    lines += [_axis_line(a) for a in ds.axes]
    lines.append("channels (statistics over cells with a value):")
    for name, s in zip(ds.channels, channel_stats(ds.data)):
        lines.append(f"  {name:6s} min {s['min']:.6g}  max {s['max']:.6g}  mean {s['mean']:.6g}"
                     f"  invalid/negative {s['negative']} of {s['cells']}  non-finite "
                     f"{s['nonfinite']}")
    rest = {k: v for k, v in meta.items() if k != "table"}
    lines.append("metadata:")
    lines += ["  " + ln for ln in json.dumps(rest, indent=2, sort_keys=True).splitlines()]
    return "\n".join(lines)


def run(args) -> int:
    for i, path in enumerate(args.files):
        if i:
            print()
        print(describe(path))
    return 0


def register(sub):
    p = sub.add_parser("info", help="spec, axes, statistics and metadata of a baked file")
    p.add_argument("files", nargs="+", metavar="FILE", help="a file brdfgen wrote")
    p.set_defaults(func=run)
