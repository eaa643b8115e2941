"""Computing a calibration (docs/calibrated.md "How a calibration is computed").

Per incident node wi (θ nodes × φ nodes over [0, π); one φ node for isotropic stacks, and
θ = 0 is one direction for all φ):

1. the Monte Carlo reference's forward walks from wi (kernels/calibrated.cl), their exits
   binned by the pair's half vector: H_b = ∫_b f_MC cos θo dωo per bin b, leaving out the
   paths that only met the top interface (their mean is the top interface's exact
   microfacet lobe, which the analytic model has too);
2. the analytic model's A_b = ∫_b (f − f_top) cos θo dωo and the bin's C_b = ∫_b cos θo dωo
   on the same bins (:func:`.quadrature.half_bin_quadrature`);
3. the residual R_b = (H_b − A_b) / C_b in 1/sr -- the cosine-weighted mean of f_MC − f
   over the bin, from which the exact top lobe cancels; isotropic stacks average each bin
   with its mirror image (φh → −φh), a symmetry they have; then each bin is shrunk toward
   0 by its noise (:func:`shrink`) and the node's energy matched (:func:`node_residual`);
4. the energy scale s(w) (RGB) on a grid of incident directions (:mod:`.energy`) of
   everything below the exact top lobe: fitted so that the directional albedo equals the
   walks' albedo at the nodes (interpolated between them), and capped so that it stays
   below 1.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from .._version import __version__
from ..caches import entry_used, entry_written
from ..errors import InputError
from ..material import Material, Medium
from ..options import ModelOptions
from ..reference.calibration import CALIB_AZ_RELATIVE, CALIB_AZ_TURNED
from .cache import cache_path, calibration_key
from .quadrature import half_bin_quadrature, top_lobe_quadrature
from .settings import CalibrationSettings, base_options, theta_nodes_deg
from .table import Calibration, azimuth_mode
from .walks import tally_nodes

__all__ = ["calibrate", "compute_calibration", "resolve_calibration", "energy_scale",
           "node_residual", "shrink"]

_MEMO: dict = {}
_LOCK = threading.Lock()


def _top_only(material: Material) -> Material:
    return Material([material.layers[0]], name=f"{material.name}_top")


def _lobe0_is_top(material: Material) -> bool:
    """Whether Monte Carlo depth class 0 is the top interface's reflection alone: not when
    a scattering medium lies under it (paths it turns back count for class 0,
    docs/montecarlo.md)."""
    below = material.layers[1] if len(material.layers) > 1 else None
    return not (isinstance(below, Medium) and below.sigma_s > 0)


class _Evaluator:
    """The analytic model of a material, its top interface alone and the calibrated model
    on the device (the paths brdfgen.evaluate takes), in one precision."""

    def __init__(self, material, options, device, precision):
        self.material, self.options = material, options
        self.top_material = _top_only(material)
        self.device, self.precision = device, precision

    # brdfgen.evaluate's own device paths (not evaluate itself, which dispatches to this
    # package): the layered recursion or lobe cache, or a single interface's exact BRDF
    def analytic(self, wi, wo):
        return self._device(self.material, self.options, wi, wo)

    def top(self, wi, wo):
        return self._device(self.top_material, ModelOptions(), wi, wo)

    def _device(self, material, options, wi, wo):
        from ..layered import evaluate_layered_pairs
        from ..model import device_interface_brdf
        wi, wo = np.broadcast_arrays(np.asarray(wi, np.float64), np.asarray(wo, np.float64))
        wi = np.ascontiguousarray(wi.reshape(-1, 3))
        wo = np.ascontiguousarray(wo.reshape(-1, 3))
        if options.runs_recursion(material):
            f = evaluate_layered_pairs(material, wi, wo, self.precision, self.device, options)
        else:
            f = device_interface_brdf(material, wi, wo, self.precision, self.device)
        return np.asarray(f, np.float64)

    def calibrated(self, packed, wi, wo):
        from .model import run_calibrated
        wi = np.broadcast_to(wi, np.shape(wo))
        return np.asarray(run_calibrated(self.material, self.options, packed, wi, wo,
                                         self.precision, self.device), np.float64)


def _walk_directions(theta_deg, n_phi):
    """Walked incident directions (n, 3) and the map (Ni, Nj) -> walked index: θ = 0 is
    walked once for every φ node."""
    dirs, index = [], np.zeros((theta_deg.size, n_phi), np.int64)
    for i, t in enumerate(np.radians(theta_deg)):
        for j in range(n_phi):
            if i == 0 and t == 0.0 and j > 0:
                index[i, j] = index[i, 0]
                continue
            p = j * np.pi / n_phi
            index[i, j] = len(dirs)
            dirs.append([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])
    return np.array(dirs), index


def _analytic_bins(ev, wi, bins, relative, subtract_top):
    """(A (n_bins, 3), C (n_bins,), points): the model's ∫_b (f − f_top) cos θo dωo and
    ∫_b cos θo dωo over the half-vector bins of wi, and the quadrature points."""
    n_bins = bins[0] * bins[1]
    q = half_bin_quadrature(wi, bins[0], bins[1], relative)
    f = ev.analytic(wi, q.wo)
    if subtract_top:
        f = f - ev.top(wi, q.wo)
    cos = q.wo[:, 2:3]
    return q.integral(f * cos, n_bins), q.integral(cos, n_bins)[:, 0], q


def node_interpolation(wi, wo, values, certainty, relative):
    """The table's interpolation (kernels/calibration.h calibration_node_value) of one
    node's bin values (Nh, Np, C) with their certainties (Nh, Np) at pairs (wi, wo)."""
    from ..reference.calibration import calibration_cell, calibration_cell_periodic, \
        calibration_coords, calibration_node_value
    nh, np_ = certainty.shape
    wi = np.broadcast_to(wi, np.shape(wo))
    _, u, phi_h = calibration_coords(wi, wo, relative)
    a0, a1, ta = calibration_cell(u, nh)
    b0, b1, tb = calibration_cell_periodic(phi_h / (2.0 * np.pi), np_)
    out = []
    for c in range(values.shape[-1]):
        res = np.concatenate([values[..., c:c + 1] * certainty[..., None],
                              np.zeros((nh, np_, 2)), certainty[..., None]], -1)
        z = np.zeros(u.shape, np.int64)
        out.append(calibration_node_value(res[None, None], z, z, 1, nh, np_, a0, a1, ta,
                                          b0, b1, tb)[..., 0])
    return np.stack(out, -1)


def node_residual(wi, flux, flux_se, albedo, samples, bins, a, c, q, relative):
    """(R (Nh, Np, 3), se, certainty (Nh, Np)): the residual table of one node.

    flux, flux_se (n_bins, 3): the walks' ∫_b f_MC cos θo dωo and its error; albedo (3,):
    the node's Monte Carlo albedo; a, c, q: :func:`_analytic_bins`.  Steps: R = (H − A)/C;
    (isotropic stacks) the mirror average; :func:`shrink`; then the energy match: the
    table's interpolation does not conserve a bin's integral where the residual is sharp
    (a narrow lobe's core against its ring), so the node gets δ times the analytic model's
    own bin means Ā = A/C added, δ chosen so that the interpolated residual integrates to
    Σ_b (H_b − A_b), the energy the walks measured (per channel)."""
    shape = (bins[0], bins[1])
    ok = c > 0.0
    inv = np.where(ok, 1.0 / np.where(ok, c, 1.0), 0.0)[:, None]
    r = ((flux - a) * inv).reshape(shape + (3,))
    # one walk's share of the node's albedo is the finest flux the histogram resolves: a
    # bin no walk reached (se = 0) is not known to better than that
    se = (np.maximum(flux_se, np.asarray(albedo)[None, :] / samples) * inv).reshape(r.shape)
    mean = (a * inv).reshape(r.shape)
    cert = c.reshape(shape)
    if relative == CALIB_AZ_RELATIVE:
        # isotropic: the lobe is symmetric about the plane of incidence, so a bin and its
        # mirror image measure the same value (c is mirror symmetric too)
        r, mean = _mirror(r), _mirror(mean)
        se = np.sqrt(_mirror(se ** 2) / 2.0)
    elif relative == CALIB_AZ_TURNED and wi[0] == 0.0 and wi[1] == 0.0 and shape[1] % 2 == 0:
        # normal incidence, whose table is read for every incident azimuth unfolded
        # (kernels/calibration.h): the half turn maps the stack onto itself, so a bin and
        # its half-turned image measure the same value
        r, mean = _half_turn(r), _half_turn(mean)
        se = np.sqrt(_half_turn(se ** 2) / 2.0)
    r = shrink(r, se)
    target = np.sum(flux - a, axis=0)
    cos_w = q.wo[:, 2:3] * q.weight[:, None]
    got = np.sum(node_interpolation(wi, q.wo, r, cert, relative) * cos_w, axis=0)
    shape_energy = np.sum(node_interpolation(wi, q.wo, mean, cert, relative) * cos_w, axis=0)
    delta = np.where(shape_energy > 0, (target - got) / np.where(shape_energy > 0,
                                                                 shape_energy, 1.0), 0.0)
    return r + delta * mean, se, cert


def shrink(residual, se):
    """Each bin's residual shrunk by its own signal-to-noise ratio (positive-part
    James-Stein): R · max(0, 1 − se²/R²).  A bin the walks barely reach (a sliver cut by
    the horizon, grazing exits) has |R| ≈ se and goes to 0 instead of keeping its noise; a
    well-measured bin (|R| ≫ se) keeps its value, however small or large it is -- a prior
    common to all bins of a node would shrink the peak's large, well-measured residuals
    toward the tails' scale and bias the energy."""
    r2 = residual * residual
    keep = np.where(r2 > 0, np.maximum(1.0 - se * se / np.where(r2 > 0, r2, 1.0), 0.0), 0.0)
    return residual * keep


def _half_turn(a):
    """Average of a table (…, Np, 3) with its image under the half turn φh → φh + π (bin j
    ↔ j + Np/2; Np even)."""
    return 0.5 * (a + np.roll(a, a.shape[-2] // 2, axis=-2))


def _mirror(a):
    """Average of a table (…, Np, 3) with its mirror image φh → 2π − φh (bin j ↔ Np−1−j)."""
    return 0.5 * (a + a[..., ::-1, :])


def energy_scale(material, ev, cal: Calibration, isotropic: bool, subtract_top: bool):
    """The energy scale grid of :mod:`.energy` for the calibration ``cal`` (packed without
    a scale): fitted to the walks' albedos, capped below 1.  The target of a direction is
    the top lobe's exact albedo there plus the walks' albedo below the top lobe
    interpolated between the nodes (the top lobe's share follows Fresnel steeply toward
    grazing light and would not interpolate linearly).  Returns the grid and the largest
    albedo before the cap."""
    from .energy import SCALE_PHI, SCALE_THETA, TOP_NODES, albedo_operator, \
        fit_energy_scale, scale_directions
    from .model import node_weights
    ns, nsp = SCALE_THETA, 1 if isotropic else SCALE_PHI
    dirs, grid = scale_directions(ns, nsp)
    op, a_top = albedo_operator(material, ev, cal.pack(with_scale=False), dirs, ns, nsp)
    if subtract_top:
        # depth classes ≥ 1: the paths that went below the top interface
        deep = cal.lobe_energy[:, :, 1:].sum(axis=2)
    else:
        top = material.interfaces[0]
        phi = np.radians(top.rotation_deg)
        nodes = cal.node_directions().reshape(-1, 3)
        a = np.zeros((len(nodes), 3))
        for n, w in enumerate(nodes):
            q = top_lobe_quadrature(w, top.alpha_x, top.alpha_y, np.cos(phi), np.sin(phi),
                                    TOP_NODES)
            a[n] = q.integral(ev.top(w, q.wo) * q.wo[:, 2:3])
        deep = cal.albedo - a.reshape(cal.albedo.shape)
    mu_last = np.cos(np.radians(cal.theta_nodes_deg[-1]))
    target = np.full((len(dirs), 3), np.nan)
    for r, w in enumerate(dirs):
        if w[2] >= mu_last - 1e-12:
            target[r] = a_top[r] + sum(wt * deep[i, j] for i, j, wt in node_weights(cal, w))
    return fit_energy_scale(op, a_top, dirs, grid, target, ns, nsp)


def _compute(material, settings, options, device, key, progress) -> Calibration:
    from ..cl.runtime import get_runtime
    from ..progress import Progress
    rt = get_runtime(device)
    # float32 kernels: their values agree with float64 to ~1e-5, far below the walks' noise
    precision = "float32"
    iso = material.is_isotropic
    ni, nj = settings.nodes[0], settings.phi_nodes(iso)
    mode = azimuth_mode(nj)
    bins = settings.bins
    theta = theta_nodes_deg(ni)
    dirs, index = _walk_directions(theta, nj)
    subtract_top = _lobe0_is_top(material)
    t0 = time.perf_counter()
    bar = Progress(settings.samples * len(dirs), f"calibrating {material.name}",
                   unit="walks", enabled=progress)
    done = {"n": 0}

    def on_walks(n):
        done["n"] += n
        bar.update(done["n"])
    try:
        tally = tally_nodes(material, dirs, settings.samples, settings.seed, bins, mode,
                            1 if subtract_top else 0, device, on_walks=on_walks)
    finally:
        bar.close()
    t_walks = time.perf_counter() - t0
    t0 = time.perf_counter()
    h, h_se = tally.flux_mean()
    e, e_se = tally.depth_mean()
    res = np.zeros((len(dirs), bins[0], bins[1], 3))
    res_se = np.zeros_like(res)
    cert = np.zeros((len(dirs), bins[0], bins[1]))
    ev = _Evaluator(material, options, device, precision)
    for n, wi in enumerate(dirs):
        a, c, q = _analytic_bins(ev, wi, bins, mode, subtract_top)
        res[n], res_se[n], cert[n] = node_residual(wi, h[n], h_se[n], np.sum(e[n], axis=0),
                                                   settings.samples, bins, a, c, q, mode)
    residual, residual_se, certainty = res[index], res_se[index], cert[index]
    t_residual = time.perf_counter() - t0
    t0 = time.perf_counter()
    cal = Calibration(settings, theta, nj, residual, residual_se, certainty, np.ones((1, 1, 3)),
                      e[index], e_se[index], key)
    if subtract_top and len(material.interfaces) == 1:
        # a lone interface: the walks measure its exact lobe, there is nothing to correct
        # (and its single-scattering albedo is below 1)
        from .energy import SCALE_PHI, SCALE_THETA
        scale, worst = np.ones((SCALE_THETA, 1 if iso else SCALE_PHI, 3)), float("nan")
    else:
        scale, worst = energy_scale(material, ev, cal, iso, subtract_top)
    cal.scale = scale
    t_energy = time.perf_counter() - t0
    cal.meta = {"material": {"name": material.name, **material.to_dict()},
                "options": options.to_dict(), "device": rt.name,
                "brdfgen_version": __version__, "walks": int(settings.samples * len(dirs)),
                "subtract_top": subtract_top, "max_albedo_before_cap": worst,
                "seconds": {"walks": t_walks, "residual": t_residual, "energy": t_energy}}
    return cal


def calibrate(material, settings=None, options=None, device=None, progress: bool = True,
              cache: bool = True) -> Calibration:
    """The calibration of ``material`` (a Material or its dict) for the analytic model
    with ``options`` (ModelOptions or dict; default the calibrated model's base,
    settings.BASE_OPTIONS): from memory, else from
    the on-disk cache, else computed (and cached unless ``cache`` is False).
    settings: CalibrationSettings or a dict of its fields.  progress: a progress bar on
    stderr while the walks run (after 2 s)."""
    from ..cl.runtime import get_runtime
    material = Material.coerce(material)
    settings = CalibrationSettings.coerce(settings)
    options = base_options(options)
    rt = get_runtime(device)
    key = calibration_key(material, settings, options, rt.name)
    path = cache_path(key)
    with _LOCK:
        cal = _MEMO.get(key)
        if cal is not None:
            return cal
        if cache and path.is_file():
            try:
                cal = Calibration.load(path)
            except InputError:
                cal = None          # a damaged cache file is computed again
            if cal is not None and cal.key != key:
                cal = None
            if cal is not None:
                entry_used(path)            # least recently used goes first (brdfgen/caches.py)
        if cal is None:
            cal = _compute(material, settings, options, device, key, progress)
            if cache:
                cal.save(path, shared=True)
                entry_written(path)         # keeps the folder within its size limit
        _MEMO[key] = cal
        return cal


def compute_calibration(material, settings=None, options=None, device=None,
                        progress: bool = True) -> Calibration:
    """The calibration of ``material`` computed now, reading and writing no cache (what a
    benchmark times); arguments as :func:`calibrate`."""
    from ..cl.runtime import get_runtime
    material = Material.coerce(material)
    settings = CalibrationSettings.coerce(settings)
    options = base_options(options)
    key = calibration_key(material, settings, options, get_runtime(device).name)
    return _compute(material, settings, options, device, key, progress)


def resolve_calibration(material: Material, calibration, options: ModelOptions, device=None,
                        progress: bool = True) -> Calibration:
    """A Calibration for ``material`` from the ``calibration`` argument of the public API:
    a Calibration (checked to be of this material and options), settings (a dict or
    CalibrationSettings) or None (the default settings)."""
    if isinstance(calibration, Calibration):
        meta = calibration.meta
        if meta.get("material", {}).get("layers") != material.to_dict()["layers"]:
            raise InputError("calibration", f"was computed for material "
                             f"{meta.get('material', {}).get('name')!r}, not for "
                             f"{material.name!r}")
        if meta.get("options") != options.to_dict():
            raise InputError("calibration", f"was computed with options {meta.get('options')}"
                             f", not {options.to_dict()}")
        return calibration
    return calibrate(material, calibration, options, device, progress)
