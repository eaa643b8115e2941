"""Material previews: a lit sphere (and optionally a tilted plane) shaded with the BRDF of
a material (the kernels through :func:`brdfgen.evaluate`, or the Monte Carlo reference)
or of a baked table (lookups), so a table can be judged as a material.

Scene (the camera frame: x right, y up, z toward the viewer; all directions in it):

- sphere: radius 1 at the origin, seen by an orthographic camera looking down −z, so
  wo = +z at every pixel.  Normal n = the surface point; tangent along the sphere's
  longitude -- t = ŷ × n normalised, the direction of increasing longitude about the
  vertical pole axis (``tangent="longitude"``, as pbrt's and Mitsuba's ∂p/∂u), or toward
  the north pole (``"latitude"``) -- so anisotropy shows; bitangent b = n × t.  The local
  frame of docs/design.md §1 is (x, y, z) = (t, b, n).
- plane (``plane=True``, a second panel): a 2 × 2 square through the origin, its normal
  turned from +z toward +y by ``tilt`` degrees (a floor seen from 90° − tilt above), its
  tangent +x; a pinhole camera at (0, 0, 4) looking down −z (an orthographic view of a
  plane would show one colour).
- light: a directional light from ``light`` (a vector, normalised) of irradiance
  ``intensity`` E on a surface facing it; radiance L = f(wi, wo) cos θi E.  The default
  E = π makes a white Lambertian surface facing the light L = 1.
- environment (optional): a constant radiance, or an equirectangular (lat-long) map
  whose row 0 is up (+y), whose centre column looks down −z (behind the sphere) and whose
  column index grows toward +x: u = ½ + atan2(x, −z)/2π, v = acos(y)/π.  It is
  integrated with a fixed, deterministic sample set: ``env_samples`` directions per
  pixel split evenly between cosine-weighted sampling, GGX visible-normal reflection
  sampling at α = 0.02, 0.1 and 0.3 (so sharp and rough lobes both find their
  highlight whatever the BRDF), and, for a map, the map's luminance; combined by the
  balance heuristic (Veach's multi-sample estimator Σ f cos L / Σ_k n_k p_k).  Each
  strategy's points are a Hammersley set (its radical inverse from scipy.stats.qmc),
  rotated per pixel by offsets from numpy's generator seeded by ``seed``
  (Cranley-Patterson), so errors show as fine noise instead of banding; why not a
  scrambled Sobol set: see the comment above :func:`_hammersley`.

Radiance is linear RGB (docs/design.md §1 primaries), in the units of E and of the environment.
Output: PNG (exposure, clip, sRGB) or, for ``.exr``, the linear radiance with an alpha
channel (1 on the object).

Why one module of ~700 lines: the scene geometry, the sample sets, the multi-sample
estimator and the image output above are one renderer whose parts share the per-pixel
frames and sample budgets; split, each piece would take the others' arrays as arguments
without being usable alone.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from .colormap import luminance, tonemap
from .source import ReferenceSource, load_source

__all__ = ["PreviewResult", "preview", "render_preview", "sphere_geometry", "plane_geometry",
           "Environment", "load_environment", "TANGENTS", "GGX_ALPHAS", "write_exr",
           "clipped_fraction", "plain_json", "hammersley_sets"]

TANGENTS = ("longitude", "latitude")
#: Roughnesses of the GGX reflection strategies of the environment integral.
GGX_ALPHAS = (0.02, 0.1, 0.3)
DEFAULT_LIGHT = (-1.0, 1.0, 2.0)
DEFAULT_INTENSITY = math.pi
#: Pinhole camera distance of the plane panel.
PLANE_CAMERA_Z = 4.0
_UP = np.array([0.0, 1.0, 0.0])


# -- geometry ---------------------------------------------------------------------------
def _normalize(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0.0, n, 1.0)


def sphere_geometry(size: int, tangent: str = "longitude") -> dict:
    """Per-pixel frame of the unit sphere in a size × size orthographic view (pixel
    centres; row 0 at the top).  Returns ``inside`` (size, size) bool and, in the camera
    frame, ``normal``, ``tangent``, ``bitangent`` and ``wo`` (size, size, 3) (zero
    outside)."""
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    x, y = np.meshgrid(c, -c)
    r2 = x * x + y * y
    inside = r2 < 1.0
    n = np.stack([x, y, np.sqrt(np.maximum(0.0, 1.0 - r2))], -1)
    if tangent == "longitude":
        t = np.stack([n[..., 2], np.zeros_like(x), -n[..., 0]], -1)       # ŷ × n
    else:
        t = _UP - n[..., 1:2] * n                                          # toward +y pole
    tl = np.linalg.norm(t, axis=-1)
    # at the poles (only on the silhouette) any tangent will do
    t = np.where((tl > 1e-12)[..., None], t / np.where(tl > 1e-12, tl, 1.0)[..., None],
                 np.array([1.0, 0.0, 0.0]))
    b = np.cross(n, t)
    wo = np.broadcast_to(np.array([0.0, 0.0, 1.0]), n.shape).copy()
    m = inside[..., None]
    return {"inside": inside, "normal": np.where(m, n, 0.0), "tangent": np.where(m, t, 0.0),
            "bitangent": np.where(m, b, 0.0), "wo": np.where(m, wo, 0.0)}


def plane_geometry(size: int, tilt_deg: float = 60.0) -> dict:
    """Per-pixel frame of the tilted 2 × 2 plane seen by the pinhole camera at
    (0, 0, PLANE_CAMERA_Z) (see the module docstring); same keys as
    :func:`sphere_geometry`, wo varying per pixel."""
    tau = math.radians(tilt_deg)
    n_p = np.array([0.0, math.sin(tau), math.cos(tau)])
    t_p = np.array([1.0, 0.0, 0.0])
    b_p = np.cross(n_p, t_p)
    cam = np.array([0.0, 0.0, PLANE_CAMERA_Z])
    tan_half = 1.08 / (PLANE_CAMERA_Z - math.sin(tau))
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    sx, sy = np.meshgrid(c, -c)
    d = _normalize(np.stack([sx * tan_half, sy * tan_half, -np.ones_like(sx)], -1))
    denom = d @ n_p
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(np.abs(denom) > 1e-12, -(cam @ n_p) / np.where(denom != 0, denom, 1.0),
                     -1.0)
    p = cam + s[..., None] * d
    inside = (s > 0.0) & (np.abs(p @ t_p) <= 1.0) & (np.abs(p @ b_p) <= 1.0) & (denom < 0.0)
    m = inside[..., None]
    shape = sx.shape + (3,)
    return {"inside": inside, "normal": np.where(m, np.broadcast_to(n_p, shape), 0.0),
            "tangent": np.where(m, np.broadcast_to(t_p, shape), 0.0),
            "bitangent": np.where(m, np.broadcast_to(b_p, shape), 0.0),
            "wo": np.where(m, -d, 0.0)}


def _to_local(w, g, mask):
    """Camera-frame directions (P, 3) or (3,) → local (t, b, n) frames of the pixels."""
    t, b, n = g["tangent"][mask], g["bitangent"][mask], g["normal"][mask]
    w = np.broadcast_to(w, t.shape)
    return _normalize(np.stack([np.sum(w * t, -1), np.sum(w * b, -1), np.sum(w * n, -1)], -1))


def _to_camera(wl, g, mask):
    t, b, n = g["tangent"][mask], g["bitangent"][mask], g["normal"][mask]
    return _normalize(wl[..., 0:1] * t + wl[..., 1:2] * b + wl[..., 2:3] * n)


# -- environment ------------------------------------------------------------------------
@dataclass
class Environment:
    """Distant lighting: ``constant`` RGB radiance, or ``image`` (H, W, 3) equirectangular
    linear radiance (orientation in the module docstring)."""

    constant: np.ndarray | None = None
    image: np.ndarray | None = None
    name: str = ""
    _cdf: tuple | None = field(default=None, repr=False)

    @property
    def is_constant(self) -> bool:
        return self.image is None

    def describe(self) -> dict:
        """What the settings record (plain JSON values): the constant radiance, or the
        map's name and size."""
        if self.is_constant:
            return {"constant": [float(x) for x in self.constant]}
        h, w = self.image.shape[:2]
        return {"map": self.name, "height": int(h), "width": int(w)}

    def radiance(self, w) -> np.ndarray:
        """L (..., 3) arriving from camera-frame directions w (..., 3) (nearest pixel)."""
        if self.is_constant:
            return np.broadcast_to(self.constant, np.shape(w)[:-1] + (3,))
        i, j = self._pixel(w)
        return self.image[i, j]

    def _pixel(self, w):
        h, wd = self.image.shape[:2]
        theta = np.arccos(np.clip(w[..., 1], -1.0, 1.0))
        u = 0.5 + np.arctan2(w[..., 0], -w[..., 2]) / (2.0 * math.pi)
        i = np.clip((theta / math.pi * h).astype(np.int64), 0, h - 1)
        j = np.mod((u * wd).astype(np.int64), wd)
        return i, j

    def _distribution(self):
        if self._cdf is None:
            h, wd = self.image.shape[:2]
            sin_t = np.sin((np.arange(h) + 0.5) / h * math.pi)
            weight = np.maximum(luminance(self.image), 0.0) * sin_t[:, None]
            total = weight.sum()
            if not total > 0:
                weight = np.broadcast_to(sin_t[:, None], (h, wd)).copy()
                total = weight.sum()
            prob = weight / total
            row = prob.sum(axis=1)
            row_cdf = np.concatenate([[0.0], np.cumsum(row)])
            cond = np.where(row[:, None] > 0, prob / np.where(row > 0, row, 1.0)[:, None], 1.0 / wd)
            cond_cdf = np.concatenate([np.zeros((h, 1)), np.cumsum(cond, axis=1)], axis=1)
            self._cdf = (prob, row_cdf, cond_cdf)
        return self._cdf

    def sample(self, u1, u2):
        """Directions (camera frame) drawn from the luminance × sin θ distribution of the
        map by inverting its CDFs at (u1, u2) ∈ [0, 1)² (1D arrays)."""
        prob, row_cdf, cond_cdf = self._distribution()
        h, wd = self.image.shape[:2]
        i = np.clip(np.searchsorted(row_cdf, u1, side="right") - 1, 0, h - 1)
        row_p = row_cdf[i + 1] - row_cdf[i]
        fi = np.where(row_p > 0, (u1 - row_cdf[i]) / np.where(row_p > 0, row_p, 1.0), 0.5)
        # every row's CDF lies in [0, 1]: shifted by the row index, all rows form one
        # non-decreasing array, so one searchsorted finds the column of every sample
        flat = (cond_cdf + np.arange(h)[:, None]).ravel()
        k = np.searchsorted(flat, i + u2, side="right") - 1
        j = np.clip(k - i * (wd + 1), 0, wd - 1)
        lo, hi = cond_cdf[i, j], cond_cdf[i, j + 1]
        fj = np.where(hi > lo, (u2 - lo) / np.where(hi > lo, hi - lo, 1.0), 0.5)
        v = (i + np.clip(fi, 0.0, 1.0)) / h
        u = (j + np.clip(fj, 0.0, 1.0)) / wd
        theta = np.clip(v, 1e-9, 1.0 - 1e-9) * math.pi
        phi = 2.0 * math.pi * (u - 0.5)
        return np.stack([np.sin(theta) * np.sin(phi), np.cos(theta),
                         -np.sin(theta) * np.cos(phi)], -1)

    def pdf(self, w) -> np.ndarray:
        """Solid-angle density (1/sr) of :meth:`sample` at camera-frame directions w."""
        prob = self._distribution()[0]
        h, wd = self.image.shape[:2]
        i, j = self._pixel(w)
        sin_t = np.sqrt(np.maximum(0.0, 1.0 - np.clip(w[..., 1], -1.0, 1.0) ** 2))
        with np.errstate(divide="ignore"):
            return np.where(sin_t > 1e-12, prob[i, j] * h * wd /
                            (2.0 * math.pi * math.pi * np.where(sin_t > 1e-12, sin_t, 1.0)), 0.0)


def load_environment(env) -> Environment | None:
    """None, a number or RGB triple (constant radiance), an (H, W, 3) array, an
    :class:`Environment`, or a path to an equirectangular OpenEXR file (channels R, G, B,
    or Y)."""
    if env is None or isinstance(env, Environment):
        return env
    if isinstance(env, (int, float)) and not isinstance(env, bool):
        env = (float(env),) * 3
    if isinstance(env, (tuple, list)) and len(env) == 3 and \
            all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in env):
        c = np.array(env, np.float64)
        if not np.all(np.isfinite(c)) or np.any(c < 0):
            raise InputError("environment", f"constant radiance must be finite and >= 0, got "
                             f"{list(env)}")
        return Environment(constant=c, name=f"constant {[float(x) for x in c]}")
    if isinstance(env, np.ndarray):
        return _image_environment(env, "array")
    if isinstance(env, (str, Path)):
        path = Path(env)
        if path.suffix.lower() != ".exr":
            raise InputError("environment", f"{path.name}: an environment map must be an "
                             "equirectangular OpenEXR file (.exr) or a constant radiance")
        if not path.is_file():
            raise InputError("environment", f"{path}: file not found")
        import OpenEXR
        try:
            with OpenEXR.File(str(path), separate_channels=True) as f:
                chans = {k: np.array(v.pixels, np.float64) for k, v in f.channels().items()}
        except Exception as exc:   # the binding raises plain exceptions for bad files
            raise InputError("environment", f"{path.name}: cannot read as OpenEXR ({exc})") \
                from None
        if all(c in chans for c in "RGB"):
            img = np.stack([chans["R"], chans["G"], chans["B"]], -1)
        elif "Y" in chans:
            img = np.repeat(chans["Y"][..., None], 3, -1)
        else:
            raise InputError("environment", f"{path.name}: needs channels R, G, B (or Y); has "
                             f"{sorted(chans)}")
        return _image_environment(img, path.name)
    raise InputError("environment", f"expected a path, a radiance or an (H, W, 3) array, got "
                     f"{type(env).__name__}")


def _image_environment(img, name) -> Environment:
    img = np.asarray(img, np.float64)
    if img.ndim != 3 or img.shape[2] != 3 or img.shape[0] < 2 or img.shape[1] < 2:
        raise InputError("environment", f"an environment map must be (H, W, 3), got {img.shape}")
    if not np.all(np.isfinite(img)):
        raise InputError("environment", f"{name}: contains NaN or infinity")
    return Environment(image=np.maximum(img, 0.0), name=name)


# -- deterministic sample sets ----------------------------------------------------------
# Why Hammersley with a per-pixel Cranley-Patterson rotation and not scipy's scrambled
# Sobol: each strategy gets env_samples / strategies points per pixel, 2 to 26 at the usual
# 8-128 samples, rarely a power of two.  Measured by `brdfgen bench preview` (RMS error
# over a 40 px sphere against an independent answer, mean of 4 seeds) at 8 / 16 / 32 /
# 64 / 128 samples: a Lambertian table under a sky/ground map 0.464 / 0.258 / 0.176 /
# 0.100 / 0.048 with these sets, 0.593 / 0.310 / 0.224 / 0.129 / 0.077 with scrambled
# Sobol sets (scipy.stats.qmc, one per strategy, a random digital shift per pixel); a
# rough dielectric in a constant environment 0.0239 / 0.0125 / 0.0065 / 0.0033 / 0.0016
# against 0.0267 / 0.0154 / 0.0083 / 0.0043 / 0.0020 (unscrambled Halton sets are no
# better).  A Sobol prefix of n points is balanced only for n = 2^m, and scrambling
# breaks the exact (i + 1/2)/n spacing that a rotated Hammersley set keeps for any n.
# The radical inverse comes from scipy.stats.qmc (the unscrambled base-2 Halton
# sequence), the rotations from numpy's seeded generator.
def _hammersley(n: int) -> np.ndarray:
    """(n, 2) Hammersley points: ((i + ½)/n, radical inverse of i in base 2)."""
    from scipy.stats import qmc
    radical_inverse = qmc.Halton(d=1, scramble=False).random(n)[:, 0]
    return np.stack([(np.arange(n) + 0.5) / n, radical_inverse], -1)


def _pixel_rotations(n_pixels: int, seed: int, stream: int) -> np.ndarray:
    """(n_pixels, 2) uniform offsets in [0, 1)², one per pixel, from numpy's generator
    seeded by (seed, stream): the Cranley-Patterson rotation of each pixel's copy of the
    set (the estimate stays unbiased, the points stay stratified per pixel, and the errors
    of neighbouring pixels are independent: fine noise instead of banding)."""
    return np.random.default_rng([int(seed), int(stream)]).random((n_pixels, 2))


def hammersley_sets(n_pixels: int, per: int, seed: int, stream: int):
    """The default sample sets of one environment strategy: ``per`` Hammersley points,
    rotated per pixel.  Returns draw(k) -> (u1, u2), the k-th point of every pixel's set
    ((n_pixels,) arrays in [0, 1))."""
    points = _hammersley(per)
    offset = _pixel_rotations(n_pixels, seed, stream)

    def draw(k):
        return (np.mod(points[k, 0] + offset[:, 0], 1.0),
                np.mod(points[k, 1] + offset[:, 1], 1.0))
    return draw


def _cosine_sample(u1, u2):
    r = np.sqrt(u1)
    phi = 2.0 * math.pi * u2
    return np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(0.0, 1.0 - u1))], -1)


def _rotate(w, c, s):
    """Turn directions (P, 3) about z by the angle with cosine c, sine s (per pixel)."""
    return np.stack([c * w[:, 0] - s * w[:, 1], s * w[:, 0] + c * w[:, 1], w[:, 2]], -1)


class _GGXStrategy:
    """Reflection about GGX visible normals of wo: (αx, αy) along the axis turned by ψ
    from the local x (scalars or per-pixel arrays)."""

    def __init__(self, alpha_x, alpha_y, cos_psi=1.0, sin_psi=0.0, name="ggx"):
        self.ax, self.ay, self.c, self.s, self.name = alpha_x, alpha_y, cos_psi, sin_psi, name

    def sample(self, wo_l, u1, u2):
        from ..reference.microfacet_ggx import sample_ggx_vndf
        wo_r = _rotate(wo_l, self.c, -self.s)
        h = sample_ggx_vndf(wo_r, self.ax, self.ay, u1, u2)
        wl = 2.0 * np.sum(wo_r * h, -1, keepdims=True) * h - wo_r
        return _normalize(_rotate(wl, self.c, self.s))

    def pdf(self, wo_l, wl):
        from ..reference.microfacet_ggx import ggx_vndf_pdf
        h = wo_l + wl
        hl = np.linalg.norm(h, axis=-1)
        ok = hl > 1e-12
        h = h / np.where(ok, hl, 1.0)[..., None]
        odh = np.sum(wo_l * h, -1)
        ok &= odh > 1e-12
        p = ggx_vndf_pdf(_rotate(wo_l, self.c, -self.s), _rotate(h, self.c, -self.s),
                         self.ax, self.ay)
        return np.where(ok, p / (4.0 * np.where(ok, odh, 1.0)), 0.0)


#: cos θo nodes of the per-pixel lobe table (nearest node per pixel).  The lobes only
#: shape importance-sampling strategies (the balance heuristic keeps the estimate
#: unbiased whatever their shape), so 16 nodes do: each brdfgen.lobes call of a refracted
#: stack fits the deeper lobes' outside roughness (0.1-0.2 s), and 64 nodes made that
#: fit 80 % of an environment preview's time.
_LOBE_COS = np.linspace(0.01, 1.0, 16)
#: lobe tables of the last materials previewed (a render_preview and a preview of the
#: same material, or a figure grid's analytic and reference panels, share one)
_LOBE_TABLES: dict = {}
_LOBE_TABLES_KEPT = 8
#: Lobes whose energy never reaches this (channel mean) get no samples.
_LOBE_MIN_ENERGY = 1e-3


def _lobe_material(src):
    from .source import TableSource
    if isinstance(src, TableSource):
        return src.recorded_material(), None
    return src.material, getattr(src, "options", None)


def _lobe_table(material, options) -> list:
    """brdfgen.lobes of ``material`` at each node of _LOBE_COS (w in the xz plane), kept
    for the last _LOBE_TABLES_KEPT (material, options)."""
    from ..layered import lobes
    from ..options import ModelOptions
    key = (material.canonical_json(), ModelOptions.coerce(options))
    table = _LOBE_TABLES.pop(key, None)
    if table is None:
        table = []
        for c in _LOBE_COS:
            w = np.array([math.sqrt(max(0.0, 1.0 - c * c)), 0.0, c])
            table.append(lobes(material, w / np.linalg.norm(w), options))
    _LOBE_TABLES[key] = table
    while len(_LOBE_TABLES) > _LOBE_TABLES_KEPT:
        _LOBE_TABLES.pop(next(iter(_LOBE_TABLES)))
    return table


def _lobe_strategies(src, wo_l):
    """GGX strategies shaped like the analytic model's lobes of the source's material at
    each pixel's cos θo (:func:`brdfgen.lobes`); [] without a material."""
    material, options = _lobe_material(src)
    if material is None:
        return []
    table = _lobe_table(material, options)
    k_idx = np.clip(np.rint((wo_l[:, 2] - _LOBE_COS[0]) / (_LOBE_COS[1] - _LOBE_COS[0])), 0,
                    _LOBE_COS.size - 1).astype(np.int64)
    out = []
    for k in range(len(table[0])):
        energy = np.array([float(np.mean(t[k].energy)) for t in table])
        if energy.max() < _LOBE_MIN_ENERGY:
            continue
        au = np.array([t[k].alpha_u for t in table])[k_idx]
        av = np.array([t[k].alpha_v for t in table])[k_idx]
        psi = np.radians(np.array([t[k].orientation_deg for t in table]))[k_idx]
        out.append(_GGXStrategy(np.clip(au, 1e-3, 1.0), np.clip(av, 1e-3, 1.0), np.cos(psi),
                                np.sin(psi), f"lobe:{k}"))
    return out


def _strategy_names(src, env):
    """The strategies the environment integral uses for ``src`` (for the settings)."""
    material, _ = _lobe_material(src)
    names = ["cosine"]
    if material is None:
        names += [f"ggx:{a}" for a in GGX_ALPHAS]
    else:
        names += ["lobes"]
    if env is not None and not env.is_constant:
        names.append("env")
    return names


def _environment_term(src, g, mask, wo_l, env, env_samples, seed, progress=None,
                      sample_sets=hammersley_sets):
    strategies = ["cosine"]
    lobe = _lobe_strategies(src, wo_l)
    # without a material to take lobes from, GGX at a few roughnesses covers sharp to
    # rough reflections; the cosine strategy is the defensive one for diffuse tails
    strategies += lobe or [_GGXStrategy(a, a, name=f"ggx:{a}") for a in GGX_ALPHAS]
    if not env.is_constant:
        strategies.append("env")
    per = max(1, -(-env_samples // len(strategies)))   # samples per strategy
    n_pix = int(np.count_nonzero(mask))
    if progress is not None:
        progress.add_total(len(strategies) * per)
    acc = np.zeros((n_pix, 3))
    for s_idx, strat in enumerate(strategies):
        # one set per strategy, each pixel its own rotation of it
        draw = sample_sets(n_pix, per, seed, s_idx)
        for k in range(per):
            u1, u2 = draw(k)
            if strat == "cosine":
                wl = _cosine_sample(u1, u2)
                wc = _to_camera(wl, g, mask)
            elif strat == "env":
                wc = env.sample(u1, u2)
                wl = _to_local(wc, g, mask)
            else:
                wl = strat.sample(wo_l, u1, u2)
                wc = _to_camera(wl, g, mask)
            above = wl[:, 2] > 0.0
            # balance heuristic over all strategies: Σ_k n_k p_k(w)
            denom = per * np.maximum(wl[:, 2], 0.0) / math.pi
            for other in strategies[1:]:
                denom = denom + per * (env.pdf(wc) if other == "env" else other.pdf(wo_l, wl))
            good = above & (denom > 0.0)
            if good.any():
                f, _ = _evaluate(src, wl[good], wo_l[good], False)
                contrib = f * wl[good, 2:3] * env.radiance(wc[good])
                acc[good] += contrib / denom[good, None]
            if progress is not None:
                progress.advance()
    return acc


# -- shading ----------------------------------------------------------------------------
def _evaluate(src, wi_l, wo_l, want_error):
    """f (P, 3) at local pairs (and its Monte Carlo error); 0 below either horizon."""
    ok = (wi_l[:, 2] > 0.0) & (wo_l[:, 2] > 0.0)
    f = np.zeros(wi_l.shape)
    se = np.zeros(wi_l.shape) if want_error else None
    if ok.any():
        if want_error:
            fv, sv = src.evaluate_with_error(wi_l[ok], wo_l[ok])
            f[ok], se[ok] = fv, sv
        else:
            f[ok] = src.evaluate(wi_l[ok], wo_l[ok])
    return f, se


def _shade(src, g, light, intensity, env, env_samples, seed, progress=None,
           sample_sets=hammersley_sets):
    """Radiance (direct, environment, direct stderr) per pixel of one panel."""
    mask = g["inside"]
    shape = mask.shape + (3,)
    direct = np.zeros(shape)
    envl = np.zeros(shape)
    err = np.zeros(shape) if isinstance(src, ReferenceSource) else None
    if not mask.any():
        return direct, envl, err
    wo_l = _to_local(g["wo"][mask], g, mask)
    if light is not None and intensity > 0:
        wi_l = _to_local(light, g, mask)
        f, se = _evaluate(src, wi_l, wo_l, err is not None)
        cos_i = np.maximum(wi_l[:, 2], 0.0)[:, None]
        direct[mask] = f * cos_i * intensity
        if err is not None:
            err[mask] = se * cos_i * intensity
    if env is not None and env_samples > 0:
        envl[mask] = _environment_term(src, g, mask, wo_l, env, env_samples, seed, progress,
                                       sample_sets)
    return direct, envl, err


# -- public API -------------------------------------------------------------------------
@dataclass
class PreviewResult:
    """A rendered preview.  radiance (H, W, 3): linear RGB of all panels side by side
    (direct + environment); direct, environment: the two terms; stderr: the Monte Carlo
    standard error of the direct term (reference sources, else None); alpha (H, W): 1 on
    the object; panels: name → (first, last + 1) column; image (H, W, 3) uint8: the
    tone-mapped PNG pixels; settings: what was rendered (JSON-able)."""

    radiance: np.ndarray
    direct: np.ndarray
    environment: np.ndarray
    stderr: np.ndarray | None
    alpha: np.ndarray
    panels: dict
    image: np.ndarray
    settings: dict
    path: str | None = None
    exr_path: str | None = None


def _check_vector(v, name):
    try:
        a = np.asarray(v, np.float64).reshape(3)
    except (TypeError, ValueError):
        raise InputError(name, f"expected a 3-vector (x, y, z), got {v!r}") from None
    n = float(np.linalg.norm(a))
    if not math.isfinite(n) or n == 0.0:
        raise InputError(name, f"must be a finite non-zero 3-vector, got {list(a)}")
    return a / n


def _check_int(v, name, lo, hi):
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
        raise InputError(name, f"must be an integer in [{lo}, {hi}], got {v!r}")
    return int(v)


def _check_real(v, name, lo, hi):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or \
            not math.isfinite(float(v)) or not lo <= float(v) <= hi:
        raise InputError(name, f"must be a number in [{lo}, {hi}], got {v!r}")
    return float(v)


def render_preview(source, *, size: int = 256, light=DEFAULT_LIGHT,
                   intensity: float = DEFAULT_INTENSITY, environment=None,
                   env_samples: int = 64, plane: bool = False, tilt: float = 60.0,
                   plane_light="mirror", tangent: str = "longitude", exposure: float = 0.0,
                   tonemap_curve: str = "clip", background=(0.18, 0.18, 0.18),
                   seed: int = 0, progress: bool = True,
                   sample_sets=hammersley_sets) -> PreviewResult:
    """Render the preview of ``source`` (module docstring) without writing it.

    size: pixels per panel side (16 … 4096).  light: direction toward the light in the
    camera frame (normalised; None: no directional light); intensity: its irradiance E.
    environment: None, a constant radiance (number or RGB), an (H, W, 3) array or an
    equirectangular .exr path; env_samples: directions per pixel (rounded up to a
    multiple of the strategy count).  plane: add the tilted plane panel (tilt degrees in
    [0, 85]); plane_light: its directional light -- "mirror" (default: the mirror image
    of the central view ray, (0, sin 2·tilt, cos 2·tilt), which puts the highlight in the
    middle of the plane, where its shape shows the lobe), "same" (the sphere's light)
    or a vector.  tangent: "longitude" | "latitude".  exposure: stops for the PNG (the
    EXR stays linear); tonemap_curve: "clip" or "reinhard" (highlights compressed, see
    :func:`brdfgen.plot.colormap.tonemap`).  background: linear RGB behind the objects in
    the PNG.
    seed: the per-pixel rotations of the environment sample sets.
    progress: a progress bar of the environment integral on stderr (shown on a terminal,
    after 2 s).  sample_sets: the environment integral's point sets, a callable
    (n_pixels, per, seed, stream) -> draw(k) -> (u1, u2) (default :func:`hammersley_sets`;
    ``brdfgen bench preview`` passes alternatives to compare their noise).
    """
    src = load_source(source)
    size = _check_int(size, "size", 16, 4096)
    light = None if light is None else _check_vector(light, "light")
    intensity = _check_real(intensity, "intensity", 0.0, 1e12)
    env = load_environment(environment)
    env_samples = _check_int(env_samples, "env_samples", 0, 1 << 16)
    tilt = _check_real(tilt, "tilt", 0.0, 85.0)
    exposure = _check_real(exposure, "exposure", -64.0, 64.0)
    seed = _check_int(seed, "seed", 0, (1 << 63) - 1)
    if tangent not in TANGENTS:
        raise InputError("tangent", f"{tangent!r} is not one of {', '.join(TANGENTS)}")
    from .colormap import TONEMAPS
    if tonemap_curve not in TONEMAPS:
        raise InputError("tonemap", f"{tonemap_curve!r} is not one of {', '.join(TONEMAPS)}")
    bg = np.asarray(background, np.float64).reshape(3)
    if isinstance(plane_light, str):
        if plane_light not in ("mirror", "same"):
            raise InputError("plane_light", f"{plane_light!r} is not one of mirror, same or "
                             "a vector")
        tau = math.radians(tilt)
        p_light = np.array([0.0, math.sin(2 * tau), math.cos(2 * tau)]) \
            if plane_light == "mirror" else light
    else:
        p_light = None if plane_light is None else _check_vector(plane_light, "plane_light")

    geoms = [("sphere", sphere_geometry(size, tangent), light)]
    if plane:
        geoms.append(("plane", plane_geometry(size, tilt), p_light))
    from ..progress import Progress
    with Progress(None, "preview: environment", unit="passes",
                  enabled=bool(progress) and env is not None and env_samples > 0) as bar:
        parts = [_shade(src, g, lt, intensity, env, env_samples, seed + 7919 * k, bar,
                        sample_sets) for k, (_, g, lt) in enumerate(geoms)]
    direct = np.concatenate([p[0] for p in parts], axis=1)
    envl = np.concatenate([p[1] for p in parts], axis=1)
    err = None if parts[0][2] is None else np.concatenate([p[2] for p in parts], axis=1)
    alpha = np.concatenate([g["inside"] for _, g, _ in geoms], axis=1).astype(np.float64)
    radiance = direct + envl
    shown = radiance * alpha[..., None] + bg * (2.0 ** -exposure) * (1.0 - alpha[..., None])
    image = tonemap(shown, exposure, tonemap_curve)
    panels = {name: (k * size, (k + 1) * size) for k, (name, _, _) in enumerate(geoms)}
    settings = {"source": src.label, "kind": src.kind, "size": size,
                "light": None if light is None else [float(x) for x in light],
                "intensity": intensity,
                "environment": None if env is None else env.describe(),
                "env_samples": env_samples if env is not None else 0,
                "env_strategies": _strategy_names(src, env) if env is not None else [],
                "plane": bool(plane), "tilt_deg": tilt, "tangent": tangent,
                "plane_light": None if not plane or p_light is None
                else [float(x) for x in p_light],
                "exposure": exposure, "tonemap": tonemap_curve, "seed": seed,
                "frame": "camera: x right, y up, z toward the viewer; sphere orthographic",
                "units": "radiance in the units of intensity (irradiance) and environment"}
    if isinstance(src, ReferenceSource):
        settings["samples"] = src.samples
    return PreviewResult(radiance, direct, envl, err, alpha, panels, image, settings)


def clipped_fraction(result: PreviewResult) -> tuple:
    """(share of object pixels whose PNG value clips at the result's exposure, the
    exposure in stops that would bring the 99th percentile of their luminance to 1)."""
    inside = result.alpha > 0
    if not inside.any():
        return 0.0, result.settings["exposure"]
    scaled = result.radiance[inside] * 2.0 ** result.settings["exposure"]
    share = float(np.mean(np.max(scaled, axis=-1) > 1.0))
    p99 = float(np.percentile(luminance(result.radiance[inside]), 99))
    return share, (-math.log2(p99) if p99 > 0 else result.settings["exposure"])


def plain_json(value):
    """``value`` with NumPy scalars and arrays turned into Python numbers and lists, tuples
    into lists (what the metadata of a file holds: plain JSON values, no reprs); anything
    else that JSON cannot hold raises TypeError."""
    if isinstance(value, dict):
        return {str(k): plain_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain_json(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain_json(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"{type(value).__name__} is not a JSON value: {value!r}")


def write_exr(path, radiance, alpha=None, meta: dict | None = None) -> None:
    """Write linear RGB (H, W, 3) (and alpha) as a float32 OpenEXR file, atomically, with
    ``meta`` (plain JSON values, see :func:`plain_json`) as the JSON string attribute
    ``brdfgen``."""
    import OpenEXR
    from ..io.atomic import atomic_path
    rgb = np.asarray(radiance, np.float32)
    channels = {c: np.ascontiguousarray(rgb[:, :, k]) for k, c in enumerate("RGB")}
    if alpha is not None:
        channels["A"] = np.ascontiguousarray(np.asarray(alpha, np.float32))
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "brdfgen": json.dumps({"preview": plain_json(meta or {})}, sort_keys=True,
                                    allow_nan=False)}
    with atomic_path(path, suffix=".exr") as tmp:
        with OpenEXR.File(header, channels) as f:
            f.write(str(tmp))


def _check_output(path, name):
    if path is None:
        return None
    suffix = Path(path).suffix.lower()
    if suffix not in (".png", ".exr"):
        raise InputError(name, f"{path}: write .png (tone-mapped) or .exr (linear radiance)")
    return suffix


def preview(source, path=None, *, exr_path=None, **kwargs) -> PreviewResult:
    """:func:`render_preview` and write it: ``path`` ending in .png (tone-mapped sRGB) or
    .exr (linear radiance + alpha); ``exr_path`` an extra linear .exr.  Other keyword
    arguments as for :func:`render_preview`."""
    kind = _check_output(path, "output")
    if exr_path is not None and _check_output(exr_path, "exr") != ".exr":
        raise InputError("exr", f"{exr_path}: must end in .exr")
    res = render_preview(source, **kwargs)
    if path is not None:
        if kind == ".png":
            from .png import write_png
            write_png(path, res.image)
        else:
            write_exr(path, res.radiance, res.alpha, res.settings)
        res.path = str(path)
    if exr_path is not None:
        write_exr(exr_path, res.radiance, res.alpha, res.settings)
        res.exr_path = str(exr_path)
    return res
