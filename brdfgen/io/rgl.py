"""RGL ``.bsdf`` files: the tabulated-BRDF format of the RGL material database (Dupuy &
Jakob 2018), which Mitsuba 3's and pbrt-v4's ``measured`` BSDFs load — the way a
brdfgen material reaches a renderer.

The file is made from a **material**, not from a dense table: its samples sit where the
material's visible-normal distribution puts them (:mod:`brdfgen.adaptive`).  Entry
points::

    brdfgen.io.rgl.write_material("gold.bsdf", material)           # RGB (Mitsuba RGB variants)
    brdfgen.io.rgl.write_material("gold.bsdf", material, spectral=True)   # spectral variants, pbrt-v4
    brdfgen.io.write("gold.bsdf", material)                         # the same, by extension
    fields = brdfgen.io.rgl.material_fields(material)               # in memory (name → array)
    ds = brdfgen.io.read("gold.bsdf")                               # an RGLData (a Dataset)
    f = ds.evaluate(wi, wo)                                         # f in 1/sr, as Mitsuba reads it

In a scene file the same file is a table output with ``format = "rgl"``
(:class:`brdfgen.scene.RGLOutput`, docs/scenes.md).

Fields (container: :mod:`brdfgen.io.tensor_file`; layout and semantics in
docs/formats.md): ``description`` (uint8 text), ``jacobian`` (uint8 [1] = 1),
``theta_i``, ``phi_i`` (float32, radians), ``ndf`` and ``sigma`` (float32 2D), ``vndf``
and ``luminance`` (float32 [phi_i, theta_i, n, n]), then ``rgb`` (float32 [phi_i,
theta_i, 3, n, n]) or ``spectra`` (float32 [phi_i, theta_i, n_λ, n, n]) with
``wavelengths`` (float32, nm), and ``brdfgen`` (uint8 JSON: material, options, version,
how the file was made; renderers ignore fields they do not know).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .._version import __version__
from ..errors import InputError
from .dataset import Axis, Dataset
from .tensor_file import read_tensor_file, read_tensor_header, sniff as _sniff, \
    write_tensor_file

__all__ = ["FORMAT", "EXTENSIONS", "RGLData", "write_material", "material_fields",
           "write_fields", "relabel", "write", "read", "sniff", "data_shape",
           "REQUIRED_FIELDS"]

FORMAT = "rgl"
EXTENSIONS = (".bsdf",)
META_FIELD = "brdfgen"
#: brdfgen.io.write passes Materials (not only Datasets) to this module.
WRITES_MATERIALS = True
REQUIRED_FIELDS = ("description", "jacobian", "theta_i", "phi_i", "ndf", "sigma", "vndf",
                   "luminance")


class RGLData(Dataset):
    """A ``.bsdf`` file in memory.  ``data``: the colour field as (phi_i, theta_i,
    sample_y, sample_x, channel) — the renderer's sample square, not angles —
    ``channels``: R, G, B or the wavelengths ("380nm", …); ``fields``: every field of the
    file by name (arrays as stored); ``meta``: ``rgl`` (layout facts) and, for files
    brdfgen wrote, its metadata.  :meth:`evaluate` gives BRDF values at direction
    pairs as Mitsuba 3's ``measured`` plugin computes them."""

    def __init__(self, fields: dict, meta: dict | None = None):
        check_fields(fields)
        spectral = "wavelengths" in fields
        colour = fields["spectra" if spectral else "rgb"]
        n_phi, n_theta, n_c, h, w = colour.shape
        axes = [Axis("phi_i", fields["phi_i"].astype(np.float64), sampling="nodes"),
                Axis("theta_i", fields["theta_i"].astype(np.float64), sampling="nodes"),
                Axis.regular("sample_y", 0.0, 1.0, h, sampling="nodes"),
                Axis.regular("sample_x", 0.0, 1.0, w, sampling="nodes")]
        channels = tuple(f"{float(x):g}nm" for x in fields["wavelengths"]) if spectral \
            else ("R", "G", "B")
        data = np.moveaxis(colour, 2, -1)
        desc = bytes(fields["description"].astype(np.uint8)).decode("utf-8", "replace")
        phi = fields["phi_i"].astype(np.float64)
        rgl = {"description": desc, "form": "spectral" if spectral else "rgb",
               "jacobian": int(fields["jacobian"].ravel()[0]),
               "isotropic": bool(phi.size <= 2),
               "reduction": 1 if phi.size <= 2 else int(np.rint(2 * np.pi / (phi[-1] - phi[0]))),
               "fields": {k: {"dtype": str(v.dtype), "shape": list(v.shape)}
                          for k, v in fields.items()}}
        meta = dict(meta or {})
        meta["rgl"] = rgl
        super().__init__(data, axes, channels, meta)
        self.fields = fields
        self._lookup = None

    def digest_fields(self) -> dict:
        """The file's arrays besides the colour field (``data``) and its text (the
        description, brdfgen's metadata): what brdfgen.manifest hashes after the data,
        so a file's data hash covers everything the renderer reads."""
        colour = "spectra" if "wavelengths" in self.fields else "rgb"
        return {k: v for k, v in self.fields.items()
                if k not in (colour, "description", META_FIELD)}

    @property
    def lookup(self):
        from ..adaptive.lookup import MeasuredLookup
        if self._lookup is None:
            self._lookup = MeasuredLookup(self.fields)
        return self._lookup

    def evaluate(self, wi, wo) -> np.ndarray:
        """f(wi, wo) (..., channels) in 1/sr without the cosine, brdfgen's convention
        (wi toward the light, wo toward the viewer: the renderer conditions on wo), as
        the renderer interpolates the file; 0 where a direction is at or below the
        horizon."""
        from ..directions import check_direction_pairs
        wi, wo, shape = check_direction_pairs(wi, wo)
        fc = self.lookup.eval(wo, wi)
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.where(wi[:, 2:3] > 0.0, fc / np.where(wi[:, 2:3] > 0, wi[:, 2:3], 1.0), 0.0)
        return f.reshape(shape + (f.shape[-1],))

    def pdf(self, wi, wo) -> np.ndarray:
        """The renderer's sampling density (1/sr) of wi given wo (measured.cpp ``pdf``)."""
        from ..directions import check_direction_pairs
        wi, wo, shape = check_direction_pairs(wi, wo)
        return self.lookup.pdf(wo, wi).reshape(shape)


def check_fields(fields: dict) -> None:
    """The structure Mitsuba 3 (measured.cpp) and pbrt-v4 (bxdfs.cpp) check, as an
    InputError naming the first field that fails."""
    missing = [k for k in REQUIRED_FIELDS if k not in fields]
    spectral = "wavelengths" in fields
    colour = "spectra" if spectral else "rgb"
    if colour not in fields:
        missing.append(colour)
    if missing:
        raise InputError("file", f"not an RGL material file: missing field(s) "
                         f"{', '.join(missing)}")

    def need(name, ndim, dtype):
        a = fields[name]
        if a.ndim != ndim or a.dtype != np.dtype(dtype):
            raise InputError(f"fields.{name}", f"must be {dtype} with {ndim} dimension(s), "
                             f"got {a.dtype} {list(a.shape)}")
    need("description", 1, np.uint8)
    need("jacobian", 1, np.uint8)
    for k in ("theta_i", "phi_i"):
        need(k, 1, np.float32)
    for k in ("ndf", "sigma"):
        need(k, 2, np.float32)
    for k in ("vndf", "luminance"):
        need(k, 4, np.float32)
    need(colour, 5, np.float32)
    if spectral:
        need("wavelengths", 1, np.float32)
    n_phi, n_theta = fields["phi_i"].size, fields["theta_i"].size
    c = fields[colour].shape
    n_c = fields["wavelengths"].size if spectral else 3
    lum = fields["luminance"].shape
    if fields["jacobian"].shape != (1,) or fields["vndf"].shape[:2] != (n_phi, n_theta) or \
            lum[:2] != (n_phi, n_theta) or lum[2] != lum[3] or \
            c[:3] != (n_phi, n_theta, n_c) or c[3] != c[4] or c[3:] != lum[2:]:
        raise InputError("file", "inconsistent RGL field shapes: "
                         + ", ".join(f"{k} {list(v.shape)}" for k, v in fields.items()))


def _description(material) -> np.ndarray:
    text = material.name + (f": {material.description}" if material.description else "")
    text += f" (brdfgen {__version__})"
    return np.frombuffer(text.encode("utf-8"), np.uint8).copy()


def write_material(path, material, resolution=None, options=None, *, spectral: bool = False,
                   wavelength_step: int = 5, ndf: str = "auto", reduction: int | None = None,
                   device: str | None = None, precision: str = "float64",
                   verify: bool = True) -> RGLData:
    """Write ``material`` as an RGL ``.bsdf`` file (atomically) and return it as read back
    (:func:`material_fields`, then :func:`write_fields`).
    """
    fields = material_fields(material, resolution, options, spectral=spectral,
                             wavelength_step=wavelength_step, ndf=ndf, reduction=reduction,
                             device=device, precision=precision, verify=verify)
    write_fields(path, fields)
    return _as_data(fields)


def write_fields(path, fields: dict) -> int:
    """Write the fields of a ``.bsdf`` file (name → array, as :func:`material_fields`
    makes them or ``RGLData.fields`` holds them) to ``path`` atomically; returns its size
    in bytes."""
    check_fields(fields)
    return write_tensor_file(path, fields)


def relabel(src, dst, material) -> None:
    """Write ``dst`` (atomically) as the ``.bsdf`` file ``src`` with ``material``'s name
    and description in its ``description`` text and brdfgen metadata: the file of an
    identical material under another name, every other field byte for byte."""
    from ..material import Material
    material = Material.coerce(material)
    fields = read_tensor_file(Path(src))
    check_fields(fields)
    fields["description"] = _description(material)
    raw = fields.get(META_FIELD)
    meta = {}
    if raw is not None and raw.dtype == np.uint8 and raw.ndim == 1:
        try:
            meta = json.loads(bytes(raw).decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            meta = {}
    if not isinstance(meta, dict):
        meta = {}
    meta["material"] = {"name": material.name, **material.to_dict()}
    fields[META_FIELD] = _meta_field(meta)
    write_tensor_file(dst, fields)


def material_fields(material, resolution=None, options=None, *, spectral: bool = False,
                    wavelength_step: int = 5, ndf: str = "auto", reduction: int | None = None,
                    device: str | None = None, precision: str = "float64",
                    verify: bool = True) -> dict:
    """The fields of the RGL ``.bsdf`` file of ``material`` (name → array), in memory.

    resolution: [theta_i, phi_i, grid] — incident elevation slices over [0°, 89°],
    incident azimuth slices over the file's φ range (ignored for isotropic materials,
    which have one), and n of the n × n sample tables; default
    :data:`brdfgen.adaptive.DEFAULT_RESOLUTION` ([24, 24, 80]; with ``reduction=1`` its
    φ count becomes 47, the same spacing over the full turn).  options: ModelOptions (or
    a dict).
    spectral: write ``spectra`` + ``wavelengths`` (Mitsuba's spectral variants,
    pbrt-v4) instead of ``rgb`` (Mitsuba's RGB variants), by Mallett 2019's recovery
    every ``wavelength_step`` nm (5, 10 or 20; :mod:`brdfgen.spectral_recovery`).
    ndf: "auto", "model", "retro" or "lobes" (:mod:`brdfgen.adaptive.ndf`).  reduction:
    None (by symmetry: 2 for anisotropic materials), 1 (full φ range; what pbrt-v4
    requires) or 2.  device, precision: of the evaluation (brdfgen.evaluate).  verify:
    check the symmetries numerically before folding by them.
    """
    from ..adaptive.build import build_fields
    from ..material import Material
    from ..options import ModelOptions
    material = Material.coerce(material)
    options = ModelOptions.coerce(options)
    if not isinstance(spectral, bool):
        raise InputError("spectral", f"must be true or false, got {spectral!r}")
    if spectral:
        from ..spectral_recovery import recovery_wavelengths
        wavelengths = recovery_wavelengths(wavelength_step)   # validates the step first
    built = build_fields(material, options, resolution=resolution, ndf=ndf,
                         reduction=reduction, device=device, verify=verify,
                         precision=precision)
    info = built.pop("info")
    rgb = built.pop("rgb")
    fields = {"description": _description(material), "jacobian": np.ones(1, np.uint8)}
    fields.update(built)
    colour = {"form": "rgb", "primaries": "linear Rec.709 (sRGB), D65"}
    if spectral:
        from ..spectral_recovery import rgb_to_spectra
        spectra = rgb_to_spectra(np.moveaxis(rgb, 2, -1), wavelength_step)
        fields["spectra"] = np.ascontiguousarray(np.moveaxis(spectra, -1, 2), np.float32)
        fields["wavelengths"] = wavelengths.astype(np.float32)
        colour = {"form": "spectral", "recovery": "Mallett & Yuksel 2019 (colour-science "
                  "MSDS_BASIS_FUNCTIONS_sRGB_MALLETT2019)", "wavelength_step_nm": wavelength_step}
    else:
        fields["rgb"] = rgb
    meta = {"brdfgen_format": "rgl", "format_version": 1,
            "material": {"name": material.name, **material.to_dict()},
            "options": options.to_dict(), "brdfgen_version": __version__,
            "precision": precision, "colour": colour, "parameterization": info}
    fields[META_FIELD] = _meta_field(meta)
    return fields


def _meta_field(meta: dict) -> np.ndarray:
    return np.frombuffer(json.dumps(meta, sort_keys=True).encode("utf-8"), np.uint8).copy()


def _as_data(fields: dict) -> RGLData:
    meta = {}
    fields = dict(fields)
    raw = fields.pop(META_FIELD, None)
    if raw is not None and raw.dtype == np.uint8 and raw.ndim == 1:
        try:
            meta = json.loads(bytes(raw).decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
            meta = {}
        fields_meta = raw
    else:
        fields_meta = None
    ds = RGLData(fields, meta if isinstance(meta, dict) else {})
    if fields_meta is not None:
        ds.fields[META_FIELD] = fields_meta
    return ds


def write(path, obj, **options):
    """``brdfgen.io.write(path, material_or_rgldata, format="rgl")``: a Material (or its
    dict) goes through :func:`write_material` with ``options``; an :class:`RGLData`
    (as read) is written back field for field."""
    from ..material import Material
    if isinstance(obj, RGLData):
        if options:
            raise InputError("options", f"re-writing a read .bsdf takes no options, got "
                             f"{', '.join(options)}")
        write_tensor_file(path, obj.fields)
        return
    if isinstance(obj, (Material, dict)):
        write_material(path, obj, **options)
        return
    raise InputError("dataset", "the RGL .bsdf format is made from a material (its samples "
                     "follow the material's visible normals), not from a table: pass a "
                     "brdfgen.Material, e.g. brdfgen.io.write(path, material, format='rgl')")


def read(path) -> RGLData:
    """Read a ``.bsdf`` file.  A file that is not a valid tensor file, or whose fields are
    not an RGL material's (check_fields; angles that are not finite and increasing),
    raises :class:`~brdfgen.errors.DamagedFileError`."""
    from ..errors import DamagedFileError
    path = Path(path)
    fields = read_tensor_file(path, FORMAT)
    try:
        check_fields(fields)
    except InputError as exc:
        raise DamagedFileError(path, FORMAT, str(exc)) from None
    for name in ("theta_i", "phi_i") + (("wavelengths",) if "wavelengths" in fields else ()):
        v = fields[name].astype(np.float64)
        if not np.all(np.isfinite(v)) or np.any(np.diff(v) <= 0) or \
                (name == "phi_i" and v.size > 2 and v[-1] == v[0]):
            raise DamagedFileError(path, FORMAT, f"field {name!r}: angles must be finite "
                                   "and increasing")
    return _as_data(fields)


def sniff(head: bytes) -> bool:
    return _sniff(head)


#: Bytes read for a header by :func:`data_shape` (a file brdfgen writes has ~12 fields,
#: ~600 header bytes).
HEADER_PROBE_BYTES = 1 << 16


def data_shape(path) -> tuple:
    """The shape of :attr:`RGLData.data` (phi_i, theta_i, n, n, channels) of the file at
    ``path`` from its header alone: the fields' structure checked as
    :func:`check_fields` does and the file's size against every field's end; no field
    is read (InputError otherwise)."""
    path = Path(path)
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = read_tensor_header(f.read(HEADER_PROBE_BYTES))
    for name, (dt, off, shape) in head.items():
        if off + int(np.prod(shape, dtype=np.int64)) * dt.itemsize > size:
            raise InputError(str(path), f"field {name!r} runs past the end of the file "
                             "(truncated)")
    fields = {k: np.broadcast_to(np.zeros((), dt), shape) for k, (dt, _, shape) in head.items()}
    check_fields(fields)
    colour = fields["spectra" if "wavelengths" in fields else "rgb"].shape
    return (colour[0], colour[1], colour[3], colour[4], colour[2])
