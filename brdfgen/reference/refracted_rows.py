"""NumPy twin of kernels/refracted_rows.h: the refracted-lobe model over a Rusinkiewicz
table row, the per-cell functions of refracted.h restated on scalars (here: arrays of them,
one element per cell).  Same names and argument order as the header; the private tile
arrays of the kernel are whole rows here, and outputs are returned, not written."""

from __future__ import annotations

import numpy as np

from ..cl.headers import header_defines
from ..options import OPT_TRAPPED
from .covariance import cov_principal, cov_rotated_diag, roughness_to_variance, \
    variance_to_roughness
from .energy_cap import REFR_CAP_SIZE, energy_cap
from .fresnel import fresnel_conductor, fresnel_dielectric
from .layer_layout import LAYER_ALPHA_X, LAYER_ALPHA_Y, LAYER_COS_PHI, LAYER_SIN_PHI, \
    MAX_INTERFACES, layer_eta, layer_k
from .microfacet_interface import FRESNEL_CASE_CONDUCTOR, FRESNEL_CASE_DIELECTRIC, \
    fresnel_case, microfacet_reflection_dg_xyz
from .refracted import REFR_ALPHA_MAX, REFR_ALPHA_MIN, REFR_MS_NODES, REFR_MS_SIZE, \
    interface_row, medium_ior_above, refracted_interfaces

_DEFINES = header_defines("refracted_rows.h")
REFR_ROW_TILE, REFR_ROW_LANES = _DEFINES["REFR_ROW_TILE"], _DEFINES["REFR_ROW_LANES"]
REFR_ROW_BLOCK = _DEFINES["REFR_ROW_BLOCK"]
REFR_TILE_FIELDS, REFR_TILE_T = _DEFINES["REFR_TILE_FIELDS"], _DEFINES["REFR_TILE_T"]
REFR_TILE_P, REFR_TILE_ISO = _DEFINES["REFR_TILE_P"], _DEFINES["REFR_TILE_ISO"]
REFR_TILE_Q, REFR_TILE_KPAR = _DEFINES["REFR_TILE_Q"], _DEFINES["REFR_TILE_KPAR"]
REFR_TILE_KPERP = _DEFINES["REFR_TILE_KPERP"]
#: pairs of the tile records' weight-table part (REFR_TILE_MS_PAIRS: an expression there)
REFR_TILE_MS_PAIRS = (REFR_MS_NODES - 1) * MAX_INTERFACES * REFR_TILE_FIELDS



def tile_min(a, b):
    """min(a, b) as the select a < b ? a : b (b where a is NaN, as fmin)."""
    a, b = np.broadcast_arrays(np.asarray(a, np.float64), np.asarray(b, np.float64))
    return np.where(a < b, a, b)


def tile_max(a, b):
    """max(a, b) as the select a > b ? a : b (b where a is NaN, as fmax)."""
    a, b = np.broadcast_arrays(np.asarray(a, np.float64), np.asarray(b, np.float64))
    return np.where(a > b, a, b)


def tile_clamp01(x):
    """x clamped to [0, 1] by :func:`tile_max` then :func:`tile_min` (0 for NaN)."""
    return tile_min(tile_max(x, 0.0), 1.0)

def row_cell_directions(cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h, cos_theta_d,
                        sin_theta_d, cos_phi_d, sin_phi_d):
    """(xi, yi, zi, xo, yo, zo): wi and wo of the row's cells (cos_phi_d, sin_phi_d per
    cell) in the surface frame, half_diff_cs_to_directions per component."""
    dx, dy = sin_theta_d * cos_phi_d, sin_theta_d * sin_phi_d
    axi = cos_theta_h * dx + sin_theta_h * cos_theta_d
    axo = -cos_theta_h * dx + sin_theta_h * cos_theta_d
    zi = -sin_theta_h * dx + cos_theta_h * cos_theta_d
    zo = sin_theta_h * dx + cos_theta_h * cos_theta_d
    return (cos_phi_h * axi - sin_phi_h * dy, sin_phi_h * axi + cos_phi_h * dy, zi,
            cos_phi_h * axo + sin_phi_h * dy, sin_phi_h * axo - cos_phi_h * dy, zo)


def refracted_tile_node(n_nodes, mu):
    """(o, w): the interval of a table on n_nodes nodes j / (n_nodes − 1) holding cosines μ
    (clamped to [0, 1]) as the offset in pairs of its tile record within a slot's records,
    and μ's weight toward its upper node."""
    t = np.clip(np.asarray(mu, np.float64), 0.0, 1.0) * (n_nodes - 1)
    j = np.minimum(t.astype(np.int64), n_nodes - 2)
    return j * REFR_TILE_FIELDS, t - j


def refracted_tile_pair(tile, o, w):
    """value + difference · w of the tile records' pairs at offsets o (in pairs)."""
    pairs = np.asarray(tile, np.float64).reshape(-1, 2)
    return pairs[o, 0] + pairs[o, 1] * w


def refracted_tile_record_entry(tile, n_nodes, mu, k, field):
    """Entry field (REFR_TILE_T ..) of slot k's direction-cache tile record at cosines μ
    (refracted_record's entry: linear between the n_nodes nodes)."""
    o, w = refracted_tile_node(n_nodes, mu)
    slot = REFR_TILE_MS_PAIRS + k * ((n_nodes - 1) * REFR_TILE_FIELDS)
    return refracted_tile_pair(tile, slot + o + field, w)


def refracted_tile_ms_entry(tile, mu, k, field):
    """Entry field (0..5: b RGB, a RGB) of slot k's weights at cosines μ from the tile
    records (refracted_ms_weight's entry: linear between the REFR_MS_NODES nodes)."""
    o, w = refracted_tile_node(REFR_MS_NODES, mu)
    return refracted_tile_pair(tile, k * ((REFR_MS_NODES - 1) * REFR_TILE_FIELDS) + o + field,
                               w)


def direction_azimuth_cs(x, y):
    """(cos φ, sin φ) of the directions' azimuths, (1, 0) on the normal."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    r2 = x * x + y * y
    off = r2 > 0.0
    inv = np.where(off, 1.0 / np.sqrt(np.where(off, r2, 1.0)), 0.0)
    return np.where(off, x * inv, 1.0), y * inv


def crossing_spread_term(kpar, kperp, cos_phi, sin_phi, s_a, s_b, s_c):
    """(m11, m12, m22): one crossing's J Σ J (spread_covariance's loop body before the
    factor p_k q_j)."""
    cp, sp = cos_phi, sin_phi
    j11 = kpar * cp * cp + kperp * sp * sp
    j12 = (kpar - kperp) * cp * sp
    j22 = kpar * sp * sp + kperp * cp * cp
    m11 = j11 * (j11 * s_a + j12 * s_b) + j12 * (j11 * s_b + j12 * s_c)
    m12 = j11 * (j12 * s_a + j22 * s_b) + j12 * (j12 * s_b + j22 * s_c)
    m22 = j12 * (j12 * s_a + j22 * s_b) + j22 * (j12 * s_b + j22 * s_c)
    return m11, m12, m22


def spread_add_term(f, m11, m12, m22, a, b, c):
    """(a, b, c) plus one crossing's spread term f J Σ J."""
    return a + f * m11, b + f * m12, c + f * m22


def cov_principal_axis_abc(a, b, c):
    """(λmax, λmin, vx, vy): the eigenvalues of covariances (a, b, c) and their λmax
    eigenvector unnormalised (covariance.cov_principal before its normalisation)."""
    a, b, c = (np.asarray(v, np.float64) for v in np.broadcast_arrays(a, b, c))
    m = 0.5 * (a + c)
    det = np.maximum(a * c - b * b, 0.0)
    lmax = m + np.hypot(0.5 * (a - c), b)
    with np.errstate(divide="ignore", invalid="ignore"):
        lmin = np.where(lmax > 0.0, np.minimum(det / lmax, m), 0.0)
    return lmax, np.maximum(lmin, 0.0), np.where(a < c, b, lmax - c), \
        np.where(a < c, lmax - a, b)


def cov_principal_abc(a, b, c):
    """(λmax, λmin, cos ψ, sin ψ) of covariances (a, b, c): covariance.cov_principal."""
    return cov_principal(np.stack(np.broadcast_arrays(a, b, c), -1))


def roughness_ratio_root(y):
    """y^(1/1.1) for y in [1, 2] (the kernel's float32 polynomial approximates it to
    1.1e-7 relative)."""
    return np.asarray(y, np.float64) ** (1.0 / 1.1)


def pow2_exponent_v(x, p_hi, p_lo):
    """(2^(p e), y): positive x = 2^e y with y in [1, 2), p = p_hi + p_lo."""
    m, e = np.frexp(np.asarray(x, np.float64))
    return 2.0 ** ((p_hi + p_lo) * (e - 1.0)), 2.0 * m


def pow055_v(x):
    """x^0.55 (the kernel's float32 polynomials approximate it to ~2e-7 relative)."""
    return np.asarray(x, np.float64) ** 0.55


def pow_inv11_v(x):
    """x^(1/1.1) (the kernel's float32 polynomials approximate it to ~2e-7 relative)."""
    return np.asarray(x, np.float64) ** (1.0 / 1.1)


def roughness2_to_variance_v(lam):
    """h(√λ) = λ^0.55 / (1 − λ^0.55), λ = α² clamped to [0, H_ALPHA_MAX²]:
    covariance.roughness_to_variance of √λ."""
    return roughness_to_variance(np.sqrt(np.maximum(np.asarray(lam, np.float64), 0.0)))


def variance_to_roughness_v(v):
    """h⁻¹(v) = (v / (1 + v))^(1/1.1): covariance.variance_to_roughness."""
    return variance_to_roughness(v)


def variance_to_roughness_twice_v(v):
    """(α(v), α(2v)): variance_to_roughness_v of v and of 2v."""
    v = np.asarray(v, np.float64)
    return variance_to_roughness_v(v), variance_to_roughness_v(2.0 * v)


def spread_to_h_abc(a, b, c):
    """(ha, hb, hc): roughness² covariances (a, b, c) as h-space covariances, h(√λ) along
    each principal axis (refracted.spread_to_h)."""
    l1, l2, cs, sn = cov_principal_abc(a, b, c)
    d1 = roughness2_to_variance_v(l1)
    d2 = roughness2_to_variance_v(l2)
    return cs * cs * d1 + sn * sn * d2, cs * sn * (d1 - d2), sn * sn * d1 + cs * cs * d2


def refract_into_xyz(x, y, z, n):
    """(ok, xn, yn, zn): directions refracted into a medium of IOR n (refracted.refract_into
    per component)."""
    z2 = ((n - 1.0) * (n + 1.0) + z * z) / (n * n)
    return (z2 > 0.0) & (z > 0.0), x / n, y / n, np.sqrt(np.maximum(z2, 0.0))


def interface_fresnel_rgb_abc(c, eta_r, eta_g, eta_b, k_r, k_g, k_b, fresnel_case):
    """(F_r, F_g, F_b) at cosines c of relative IOR (eta, k) per channel, case given."""
    if fresnel_case == FRESNEL_CASE_CONDUCTOR:
        return (fresnel_conductor(c, eta_r, k_r), fresnel_conductor(c, eta_g, k_g),
                fresnel_conductor(c, eta_b, k_b))
    if fresnel_case == FRESNEL_CASE_DIELECTRIC:
        f = fresnel_dielectric(c, eta_r)
        return f, f, f
    return fresnel_dielectric(c, eta_r), fresnel_dielectric(c, eta_g), \
        fresnel_dielectric(c, eta_b)


def row_atan2(y, x):
    """atan2(y, x) in (−π, π] (the kernel's float32 polynomial approximates it to 1.2e-7
    relative)."""
    return np.arctan2(y, x)


def energy_cap_rgb(cap, x, y, z):
    """(c_r, c_g, c_b): energy_cap.energy_cap of the cap table cap (REFR_CAP_SIZE reals) at
    directions (x, y, z) (arrays of one shape; in the frame of the table's azimuths): per
    channel min(1, max(0, 1 − A_top) / A_lobes)."""
    w = np.stack(np.broadcast_arrays(*(np.asarray(v, np.float64) for v in (x, y, z))), -1)
    c = energy_cap(np.asarray(cap, np.float64).ravel()[:REFR_CAP_SIZE], w)
    return c[..., 0], c[..., 1], c[..., 2]


def refracted_cap_rgb(ms, x, y, z):
    """(c_r, c_g, c_b): the energy cap at directions (x, y, z) (refracted.refracted_cap:
    energy_cap_rgb of the cap table after the weight table); 1 where ms holds no cap
    table."""
    ms = np.asarray(ms, np.float64).ravel()
    if ms.size == REFR_MS_SIZE:
        return tuple(np.ones(np.broadcast(x, y, z).shape) for _ in range(3))
    return energy_cap_rgb(ms[REFR_MS_SIZE:], x, y, z)


def refracted_ggx_dg_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, alpha_u, alpha_v, cos_psi,
                         sin_psi):
    """GGX D G2 / (4 cos θi cos θo) with the axes turned by ψ:
    microfacet_interface.microfacet_reflection_dg_xyz (the kernel merges its divisions)."""
    return microfacet_reflection_dg_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, alpha_u, alpha_v,
                                        cos_psi, sin_psi)


def refracted_lobe_dg_abc(xi, yi, zi, xo, yo, zo, hx, hy, hz, l1, l2, cos_psi, sin_psi):
    """(dg1, dg2): D G2 / (4 cos cos) of the GGX lobe of principal h-space variances l1, l2
    along (cos ψ, sin ψ) at refracted directions with unit half vector h
    (refracted_lobe_dg), and of the lobe with 2 l1, 2 l2 (the trapped light's)."""
    au, au2 = (np.clip(a, REFR_ALPHA_MIN, REFR_ALPHA_MAX)
               for a in variance_to_roughness_twice_v(l1))
    av, av2 = (np.clip(a, REFR_ALPHA_MIN, REFR_ALPHA_MAX)
               for a in variance_to_roughness_twice_v(l2))
    return (refracted_ggx_dg_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, au, av, cos_psi, sin_psi),
            refracted_ggx_dg_xyz(xi, yi, zi, xo, yo, zo, hx, hy, hz, au2, av2, cos_psi,
                                 sin_psi))


def refracted_row_interface_fixed(tile, n_nodes, k, n, eta_r, eta_g, eta_b, k_r, k_g, k_b,
                                  fresnel_case, m, xi, yi, zi, xo, yo, zo):
    """(zik, zok, hinv, hz, ok, a_r, a_g, a_b, b_r, b_g, b_b): the φh-independent part of
    interface k's lobes at the first m cells of directions (xi.., xo..) at φh = 0 -- the
    refracted z components, 1 / |wi_k + wo_k|, the half vector's z, both refract, and the
    weights a = w1 T F, b = w2 T F per channel (refracted_deeper_brdf's term k)."""
    sl = slice(0, m)
    xi, yi, zi, xo, yo, zo = (np.asarray(v, np.float64)[sl] for v in (xi, yi, zi, xo, yo, zo))
    ok_i, xik, yik, zik = refract_into_xyz(xi, yi, zi, n)
    ok_o, xok, yok, zok = refract_into_xyz(xo, yo, zo, n)
    hx, hy, hz = xik + xok, yik + yok, zik + zok
    hn2 = hx * hx + hy * hy + hz * hz
    hinv = np.where(hn2 > 0.0, 1.0 / np.sqrt(np.where(hn2 > 0.0, hn2, 1.0)), 0.0)
    hx, hy, hz = hx * hinv, hy * hinv, hz * hinv
    fr = interface_fresnel_rgb_abc(xik * hx + yik * hy + zik * hz, eta_r, eta_g, eta_b, k_r,
                                   k_g, k_b, fresnel_case)
    a, b = [], []
    for ch in range(3):
        t = refracted_tile_record_entry(tile, n_nodes, zi, k, REFR_TILE_T + ch) \
            * refracted_tile_record_entry(tile, n_nodes, zo, k, REFR_TILE_T + ch) / (n * n)
        w1 = refracted_tile_ms_entry(tile, zi, k, ch) * refracted_tile_ms_entry(tile, zo, k, ch)
        w2 = refracted_tile_ms_entry(tile, zi, k, 3 + ch) \
            * refracted_tile_ms_entry(tile, zo, k, 3 + ch)
        a.append(w1 * t * fr[ch])
        b.append(w2 * t * fr[ch])
    return (zik, zok, hinv, hz, ok_i & ok_o, *a, *b)


def row_turn_phi_h(cos_phi_h, sin_phi_h, x0, y0):
    """(x, y): (x0, y0) turned about z by φh (row_cell_directions' last step)."""
    return cos_phi_h * x0 - sin_phi_h * y0, sin_phi_h * x0 + cos_phi_h * y0


def refracted_row_interface(n, own_a, own_b, own_c, trapped, m, xi, yi, xo, yo, sai, sbi,
                            sci, sao, sbo, sco, zik, zok, hinv, hz, ok, a_r, a_g, a_b, b_r,
                            b_g, b_b, f_r, f_g, f_b):
    """(f_r, f_g, f_b) plus interface k's lobes at the first m cells of one row: its
    directions' x, y, the spreads along them (roughness² covariances), the interface's own
    h-space covariance, and the φh-independent part (refracted_row_interface_fixed)."""
    sl = slice(0, m)
    xi, yi, xo, yo = (np.asarray(v, np.float64)[sl] for v in (xi, yi, xo, yo))
    hi = spread_to_h_abc(sai[sl], sbi[sl], sci[sl])
    ho = spread_to_h_abc(sao[sl], sbo[sl], sco[sl])
    ca, cb, cc = own_a + hi[0] + ho[0], own_b + hi[1] + ho[1], own_c + hi[2] + ho[2]
    xik, yik, xok, yok = xi / n, yi / n, xo / n, yo / n
    zik, zok, hinv, hz = zik[sl], zok[sl], hinv[sl], hz[sl]
    hx, hy = (xik + xok) * hinv, (yik + yok) * hinv
    l1, l2, cs, sn = cov_principal_abc(ca, cb, cc)
    dg1, dg2 = refracted_lobe_dg_abc(xik, yik, zik, xok, yok, zok, hx, hy, hz, l1, l2, cs, sn)
    dg2 = dg2 if trapped else 0.0
    out = [np.array(f, np.float64, copy=True) for f in (f_r, f_g, f_b)]
    for o, wa, wb in zip(out, (a_r, a_g, a_b), (b_r, b_g, b_b)):
        o[sl] += np.where(ok[sl], wa[sl] * dg1 + wb[sl] * dg2, 0.0)
    return tuple(out)


def refracted_tile_deeper(layers, n_layers, tile, n_nodes, ms, options, cap_binds, n_if, mp,
                          xi0, yi0, zi, xo0, yo0, zo, n_rows, cos_phi_h, sin_phi_h, dr=None,
                          dg=None, db=None):
    """[(dr, dg, db) (mp,) per turn r < n_rows]: the deeper lobes, cap applied, of the mp
    cells of a tile of directions (xi0.., xo0..) turned about z by (cos_phi_h[r],
    sin_phi_h[r]) (refracted.refracted_deeper_brdf at the turned pairs; 0 before the cap
    where a direction does not refract) from the tile records ``tile``
    (brdfgen.refracted.refracted_tile_records) of a direction cache on n_nodes nodes and
    the cap table in ms; n_if ≥ 2 interfaces; cap_binds false: the cap is
    1 everywhere (brdfgen.refracted.refracted_cap_binds) and not applied.  dr, dg, db: the
    kernel's output arrays (ignored: the values are returned)."""
    layers = np.asarray(layers, np.float64)[:n_layers]
    xi0, yi0, zi, xo0, yo0, zo = (np.asarray(v, np.float64)[:mp]
                                  for v in (xi0, yi0, zi, xo0, yo0, zo))
    m = mp
    trapped = (options & OPT_TRAPPED) != 0
    turned = [(row_turn_phi_h(cos_phi_h[r], sin_phi_h[r], xi0, yi0),
               row_turn_phi_h(cos_phi_h[r], sin_phi_h[r], xo0, yo0)) for r in range(n_rows)]
    d = [(np.zeros(m), np.zeros(m), np.zeros(m)) for _ in range(n_rows)]
    for k in range(1, n_if):
        layer = layers[interface_row(layers, n_layers, k)]
        n_k = medium_ior_above(layers, n_layers, k)
        own = cov_rotated_diag(roughness_to_variance(layer[LAYER_ALPHA_X]),
                               roughness_to_variance(layer[LAYER_ALPHA_Y]),
                               layer[LAYER_COS_PHI], layer[LAYER_SIN_PHI])
        eta, kk = layer_eta(layer) / n_k, layer_k(layer) / n_k
        fixed = refracted_row_interface_fixed(tile, n_nodes, k, n_k, eta[0], eta[1],
                                              eta[2], kk[0], kk[1], kk[2],
                                              fresnel_case(eta, kk), m, xi0, yi0, zi, xo0,
                                              yo0, zo)
        for r, ((xi, yi), (xo, yo)) in enumerate(turned):
            ci, si = direction_azimuth_cs(xi, yi)
            co, so = direction_azimuth_cs(xo, yo)
            sai = refracted_tile_record_entry(tile, n_nodes, zi, k, REFR_TILE_ISO)
            sao = refracted_tile_record_entry(tile, n_nodes, zo, k, REFR_TILE_ISO)
            sbi, sci, sbo, sco = np.zeros(m), sai.copy(), np.zeros(m), sao.copy()
            for c in range(k):
                lc = layers[interface_row(layers, n_layers, c)]
                ax, ay = lc[LAYER_ALPHA_X], lc[LAYER_ALPHA_Y]
                s_a, s_b, s_c = cov_rotated_diag(ax * ax, ay * ay, lc[LAYER_COS_PHI],
                                                 lc[LAYER_SIN_PHI])
                # crossing c's entries: in slot c + 1's record
                fi = refracted_tile_record_entry(tile, n_nodes, zi, k, REFR_TILE_P) \
                    * refracted_tile_record_entry(tile, n_nodes, zi, c + 1, REFR_TILE_Q)
                fo = refracted_tile_record_entry(tile, n_nodes, zo, k, REFR_TILE_P) \
                    * refracted_tile_record_entry(tile, n_nodes, zo, c + 1, REFR_TILE_Q)
                mi = crossing_spread_term(
                    refracted_tile_record_entry(tile, n_nodes, zi, c + 1, REFR_TILE_KPAR),
                    refracted_tile_record_entry(tile, n_nodes, zi, c + 1, REFR_TILE_KPERP),
                    ci, si, s_a, s_b, s_c)
                mo = crossing_spread_term(
                    refracted_tile_record_entry(tile, n_nodes, zo, c + 1, REFR_TILE_KPAR),
                    refracted_tile_record_entry(tile, n_nodes, zo, c + 1, REFR_TILE_KPERP),
                    co, so, s_a, s_b, s_c)
                sai, sbi, sci = spread_add_term(fi, *mi, sai, sbi, sci)
                sao, sbo, sco = spread_add_term(fo, *mo, sao, sbo, sco)
            d[r] = refracted_row_interface(n_k, own[0], own[1], own[2], trapped, m, xi, yi,
                                           xo, yo, sai, sbi, sci, sao, sbo, sco, *fixed,
                                           *d[r])
    if not cap_binds:
        return d
    out = []
    for r, ((xi, yi), (xo, yo)) in enumerate(turned):
        ci, co = refracted_cap_rgb(ms, xi, yi, zi), refracted_cap_rgb(ms, xo, yo, zo)
        out.append(tuple(d[r][ch] * np.minimum(ci[ch], co[ch]) for ch in range(3)))
    return out


def refracted_rows_add_deeper(layers, n_layers, tile, n_nodes, ms, options, cos_theta_h,
                              sin_theta_h, cos_phi_h, sin_phi_h, n_rows, cos_theta_d,
                              sin_theta_d, cos_pd, sin_pd, n, row_stride, f_r, f_g, f_b):
    """(f_r, f_g, f_b), flat arrays holding row r's n cells at r·row_stride, plus the deeper
    lobes (refracted.refracted_deeper_brdf before row_finish) of the n_rows rows of one
    (θh, θd) at the φh samples (cos_phi_h[r], sin_phi_h[r]): the cells with both
    directions above the surface at φh = 0, then refracted_tile_deeper with the rows' φh
    as its turns.  Cells with a direction at or below the surface get none (the kernel
    leaves them out of its tiles)."""
    layers = np.asarray(layers, np.float64)[:n_layers]
    out = [np.array(f, np.float64, copy=True) for f in (f_r, f_g, f_b)]
    n_if = len(refracted_interfaces(layers))
    if n_if < 2:
        return tuple(out)
    xi0, yi0, zi, xo0, yo0, zo = row_cell_directions(
        cos_theta_h, sin_theta_h, 1.0, 0.0, cos_theta_d, sin_theta_d,
        np.asarray(cos_pd, np.float64)[:n], np.asarray(sin_pd, np.float64)[:n])
    cell = np.flatnonzero((zi > 0.0) & (zo > 0.0))
    if len(cell) == 0:
        return tuple(out)
    d = refracted_tile_deeper(layers, n_layers, tile, n_nodes, ms, options, True, n_if,
                              len(cell), *(v[cell] for v in (xi0, yi0, zi, xo0, yo0, zo)),
                              n_rows, cos_phi_h, sin_phi_h)
    for r in range(n_rows):
        for ch in range(3):
            out[ch][r * row_stride + cell] += d[r][ch]
    return tuple(out)
