/* energy_cap.h -- an energy cap table: upper bounds of an exact top lobe's directional
 * albedo A_top(w) and of the albedo A_lobes(w) of the lobes below it, and the cap
 * c(w) = min(1, max(0, 1 − A_top(w)) / A_lobes(w)) they give.  A model that scales those
 * lobes by min(c(wi), c(wo)) reflects at most A_top + c(wi) A_lobes(wi) ≤ 1 of the light
 * from wi and stays reciprocal (docs/accuracy.md "Energy and limits").  Read by the
 * refracted lobes' cap (refracted.h refracted_cap: the table after their weight table)
 * and the statistical lobes' (statistical_cap.h).
 *
 * Layout (REFR_CAP_SIZE reals): first REFR_CAP_FRAME reals of the top interface's frame
 * (cos φ, sin φ, α_x², α_y², ln α_y, 1 / (ln α_x − ln α_y) or 0 if isotropic), then A_top
 * (3 reals) on nodes u_i = i / (REFR_CAP_MU − 1) of u = sqrt(cos θ) (grazing light
 * resolved) and t_j = j / (REFR_CAP_T − 1) of t = (ln α(φ') − ln α_y) / (ln α_x − ln α_y),
 * α(φ') the top roughness projected on the plane of incidence (φ' in the top interface's
 * frame: the top lobe's albedo is smooth in ln α, not in φ', whose features narrow as
 * α_y / α_x and cos θ → 0), then A_lobes (3 reals) on the u nodes and azimuths
 * φ_j = π j / REFR_CAP_PHI (the models are invariant under a turn by π about the normal);
 * both bilinear, A_lobes periodic in φ.  Twin: brdfgen/reference/energy_cap.py.
 */
#ifndef BRDFGEN_ENERGY_CAP_H
#define BRDFGEN_ENERGY_CAP_H
#include "brdfgen_real.h"
#include "frame.h"

#define REFR_CAP_MU 25
#define REFR_CAP_T 17
#define REFR_CAP_PHI 8
#define REFR_CAP_FRAME 6
#define REFR_CAP_TOP (REFR_CAP_FRAME)
#define REFR_CAP_DEEP (REFR_CAP_FRAME + REFR_CAP_MU * REFR_CAP_T * 3)
#define REFR_CAP_SIZE (REFR_CAP_DEEP + REFR_CAP_MU * REFR_CAP_PHI * 3)

/* The bound on the top lobe's directional albedo A_top(w) (RGB) from the cap table cap:
 * bilinear in (sqrt(cos θ), t), t the log-roughness coordinate of w's azimuth in the top
 * interface's frame (REFR_CAP_FRAME). */
inline real3 energy_cap_top(__global const real *cap, real3 w)
{
    real u = sqrt(clamp01(w.z)) * (real)(REFR_CAP_MU - 1);
    int i = min((int)u, REFR_CAP_MU - 2);
    real wu = u - (real)i;
    real3 wl = to_layer_frame(w, cap[0], cap[1]);
    real r2 = wl.x * wl.x + wl.y * wl.y;
    real c2 = r2 > R(0.0) ? wl.x * wl.x / r2 : R(1.0);
    real a2 = cap[2] * c2 + cap[3] * (R(1.0) - c2);
    real t = clamp01((R(0.5) * log(a2) - cap[4]) * cap[5]) * (real)(REFR_CAP_T - 1);
    int j = min((int)t, REFR_CAP_T - 2);
    real wt = t - (real)j;
    __global const real *top = cap + REFR_CAP_TOP;
    real3 c00 = vload3(i * REFR_CAP_T + j, top), c01 = vload3(i * REFR_CAP_T + j + 1, top);
    real3 c10 = vload3((i + 1) * REFR_CAP_T + j, top);
    real3 c11 = vload3((i + 1) * REFR_CAP_T + j + 1, top);
    return mix(mix(c00, c01, wt), mix(c10, c11, wt), wu);
}

/* The bound on the lower lobes' directional albedo A_lobes(w) (RGB) from the cap table:
 * bilinear in (sqrt(cos θ), φ), periodic in φ with period π. */
inline real3 energy_cap_lobes(__global const real *cap, real3 w)
{
    __global const real *deep = cap + REFR_CAP_DEEP;
    real u = sqrt(clamp01(w.z)) * (real)(REFR_CAP_MU - 1);
    int i = min((int)u, REFR_CAP_MU - 2);
    real wu = u - (real)i;
    real phi = atan2(w.y, w.x);
    real t = (phi < R(0.0) ? phi + R(3.14159265358979323846) : phi)
        * (R(1.0) / R(3.14159265358979323846)) * (real)REFR_CAP_PHI;
    int j = min((int)t, REFR_CAP_PHI - 1);
    real wp = t - (real)j;
    int j1 = (j + 1) % REFR_CAP_PHI;
    real3 c00 = vload3(i * REFR_CAP_PHI + j, deep), c01 = vload3(i * REFR_CAP_PHI + j1, deep);
    real3 c10 = vload3((i + 1) * REFR_CAP_PHI + j, deep);
    real3 c11 = vload3((i + 1) * REFR_CAP_PHI + j1, deep);
    return mix(mix(c00, c01, wp), mix(c10, c11, wp), wu);
}

/* The energy cap c(w) (RGB) at direction w: min(1, max(0, 1 − A_top(w)) / A_lobes(w))
 * from the two bounds; 1 where the lower lobes fit in the room the top one leaves. */
inline real3 energy_cap(__global const real *cap, real3 w)
{
    real3 room = fmax(R(1.0) - energy_cap_top(cap, w), R(0.0));
    real3 deep = energy_cap_lobes(cap, w);
    return (real3)(deep.x > room.x ? room.x / deep.x : R(1.0),
                   deep.y > room.y ? room.y / deep.y : R(1.0),
                   deep.z > room.z ? room.z / deep.z : R(1.0));
}

#endif
