"""``brdfgen lut NAME -o PATH``: bake a LUT of the catalogue (brdfgen.lut.LUTS) to a file.

Every choice is validated before anything is baked or written (docs/design.md §7); the write is
atomic.  ``brdfgen lut --list`` prints the catalogue.
"""

from __future__ import annotations

import time
from pathlib import Path

_SWITCHES = ("nov", "roughness", "sampling", "row_order", "side", "precision", "dtype")
#: The brdfgen.io formats that hold a LUT (the table formats merl/merl4d hold BRDF tables).
LUT_FORMATS = ("exr", "npy", "header")


def _format_module(path: Path, fmt: str | None):
    from ..errors import InputError
    from ..io import formats
    mods = {k: m for k, m in formats().items() if k in LUT_FORMATS}
    if fmt is not None:
        if fmt not in mods:
            raise InputError("format", f"{fmt!r} is not one of {', '.join(LUT_FORMATS)}")
        return fmt
    name = path.name.lower()
    for key, module in mods.items():
        if any(name.endswith(ext) for ext in module.EXTENSIONS):
            return key
    exts = ", ".join(e for k in LUT_FORMATS for e in mods[k].EXTENSIONS)
    raise InputError("output", f"cannot tell the format of {path.name!r} from its extension "
                     f"({exts}); give --format {'|'.join(LUT_FORMATS)}")


def _list() -> int:
    from ..lut import LUTS
    for name, spec in LUTS.items():
        axes = " x ".join(f"{a.name}[{a.size}]" for a in spec.axes)
        print(f"{name:28s} {axes:44s} ({', '.join(spec.channels)})  {spec.title}")
        for key in sorted(spec.switches, key=_SWITCHES.index):
            sw = spec.switches[key]
            values = ", ".join(f"{v} (default)" if v == sw.default else v for v in sw.values)
            print(f"    {'--' + key.replace('_', '-'):12s} {values}")
    return 0


def _stored_dtype(fmt: str, ds, options: dict) -> str:
    """The dtype the file holds (what brdfgen.io.read gives back), which can differ from
    the baked data's: EXR pixels are half or float, headers binary16 or binary32 words."""
    if fmt == "exr":
        return "float16" if options.get("pixel_type") == "half" else "float32"
    if fmt == "header":
        from ..io.header import stored_dtype
        return stored_dtype(ds)
    return str(ds.data.dtype)


def run(args) -> int:
    from ..errors import InputError
    from ..io import write
    from ..lut import bake_spec, resolve
    if args.list:
        return _list()
    if args.name is None:
        raise InputError("name", "give a LUT name (brdfgen lut --list shows them)")
    if args.output is None:
        raise InputError("output", "give the output file with -o PATH")
    switches = {k: getattr(args, k) for k in _SWITCHES if getattr(args, k) is not None}
    resolution = args.resolution
    if resolution is not None and len(resolution) == 1:
        resolution = resolution[0]
    spec = resolve(args.name, resolution, args.samples, **switches)
    path = Path(args.output)
    fmt = _format_module(path, args.format)
    options = {}
    if fmt == "exr":
        pixel = args.pixel_type or ("half" if spec.dtype == "float16" else "float")
        if pixel not in ("half", "float"):
            raise InputError("pixel_type", f"{pixel!r} is not one of half, float")
        options = {"pixel_type": pixel, "compression": args.compression}
    elif fmt == "header" and args.symbol is not None:
        options = {"symbol": args.symbol}
    from ..progress import Progress
    t0 = time.perf_counter()
    with Progress(None, f"baking {spec.name}", enabled=not args.no_progress) as bar:
        ds = bake_spec(spec, device=args.device, progress=bar)
    seconds = time.perf_counter() - t0
    write(path, ds, format=fmt, **options)
    shape = " x ".join(str(n) for n in ds.data.shape)
    stored = _stored_dtype(fmt, ds, options)
    computed = f", computed in {spec.precision}" if stored != spec.precision else ""
    print(f"{spec.name}: {shape} ({', '.join(ds.channels)}) {stored}{computed} -> {path} "
          f"[{fmt}; spec {ds.meta['spec_hash']}; baked in {seconds:.2f} s]")
    return 0


def register(sub):
    p = sub.add_parser("lut", help="bake a LUT (FGD, TIR, DFG, Kulla-Conty, ...) to a file",
                       description="Bake a LUT of the catalogue. Switches not offered by a "
                                   "LUT are refused (see brdfgen lut --list and docs/luts.md).")
    p.add_argument("name", nargs="?", help="LUT name (see --list)")
    p.add_argument("--list", action="store_true", help="list the LUTs and exit")
    p.add_argument("-o", "--output", help="output file (.exr, .npy, .h/.inc/.hlsl/.glsl)")
    p.add_argument("--format", help=f"{' | '.join(LUT_FORMATS)} (default: from the extension)")
    p.add_argument("--resolution", type=int, nargs="+", metavar="N",
                   help="samples per axis in data order (one value: every axis)")
    p.add_argument("--samples", type=int, help="Gauss-Legendre order of the quadrature")
    p.add_argument("--nov", help="linear | sqrt: NoV axis spacing")
    p.add_argument("--roughness", help="perceptual | alpha: roughness axis spacing")
    p.add_argument("--sampling", help="centers | nodes (edge-aligned)")
    p.add_argument("--row-order", dest="row_order", help="bottom_up (GL) | top_down (image)")
    p.add_argument("--side", help="enter | exit (dielectric LUTs)")
    p.add_argument("--precision", help="float64 | float32 compute precision")
    p.add_argument("--dtype", help="float32 | float16 | float64 stored dtype (headers hold "
                                   "float16 or float32 words; float64 is stored as float32)")
    p.add_argument("--pixel-type", dest="pixel_type", help="exr: half | float")
    p.add_argument("--compression", default="zip", help="exr: zip | piz")
    p.add_argument("--symbol", help="header: array name (default brdfgen_<name>)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run)
