/* table_param.h -- the parameterisations of dense BRDF tables: a table cell's index ->
 * its direction pair (wi, wo), and the Rusinkiewicz half/difference angles <-> (wi, wo).
 *
 * Rusinkiewicz 1998 ("A New Change of Variables for Efficient BRDF Representation"):
 * h = normalize(wi + wo) has spherical angles (θh, φh); the difference vector d is wi
 * expressed in the frame of h, d = Ry(-θh) Rz(-φh) wi, with angles (θd, φd).  Hence
 * wi = Rz(φh) Ry(θh) d, and wo, the mirror of wi about h, is the same rotation applied to
 * (-dx, -dy, dz): swapping wi and wo is φd -> φd + π.  Rotations are right-handed
 * (Ry(θ) takes z to (sin θ, 0, cos θ), Rz(φ) takes x to (cos φ, sin φ, 0)), as the MERL
 * reference code's rotate_vector does (docs/formats.md, MERL).
 *
 * Trig is expensive on PoCL (250-450 ns a call, docs/platform.md §1), so the cell -> pair path
 * takes each axis's cos/sin from a table the host computes once (table_trig layout below)
 * and uses only multiplies; the inverse path uses atan2 (4 calls) and no sin/cos.
 *
 * Table layout: 4 logical angle axes in parameterisation order -- Rusinkiewicz
 * (θh, φh, θd, φd), spherical (θi, φi, θo, φo).  A 3D (isotropic) table is the same with
 * a size-1 azimuth axis (φh = 0, resp. φi = 0).  Cell `flat` is the C-order index over the
 * sizes (n0, n1, n2, n3): last axis fastest.  `trig` holds, axis after axis, the n_k
 * cosines then the n_k sines of that axis's sample angles.
 * Twin: brdfgen/reference/table_param.py (same names, same argument order).
 */
#ifndef BRDFGEN_TABLE_PARAM_H
#define BRDFGEN_TABLE_PARAM_H
#include "brdfgen_real.h"
#include "frame.h"

#define TABLE_PARAM_RUSINKIEWICZ 0
#define TABLE_PARAM_SPHERICAL 1
/* Value stored for a cell whose direction pair has wi or wo at or below the horizon:
 * negative = "no value", MERL's convention (docs/formats.md, MERL). */
#define TABLE_INVALID R(-1.0)

/* Rz(φh) Ry(θh) v: a vector of the half-vector frame expressed in the surface frame. */
inline real3 half_frame_to_surface(real3 v, real cos_theta_h, real sin_theta_h,
                                   real cos_phi_h, real sin_phi_h)
{
    real ax = cos_theta_h * v.x + sin_theta_h * v.z;
    real az = -sin_theta_h * v.x + cos_theta_h * v.z;
    return (real3)(cos_phi_h * ax - sin_phi_h * v.y, sin_phi_h * ax + cos_phi_h * v.y, az);
}

/* (wi, wo) of Rusinkiewicz angles given by their cosines and sines. */
inline void half_diff_cs_to_directions(real cos_theta_h, real sin_theta_h, real cos_phi_h,
                                       real sin_phi_h, real cos_theta_d, real sin_theta_d,
                                       real cos_phi_d, real sin_phi_d, real3 *wi, real3 *wo)
{
    real3 d = (real3)(sin_theta_d * cos_phi_d, sin_theta_d * sin_phi_d, cos_theta_d);
    *wi = half_frame_to_surface(d, cos_theta_h, sin_theta_h, cos_phi_h, sin_phi_h);
    *wo = half_frame_to_surface((real3)(-d.x, -d.y, d.z), cos_theta_h, sin_theta_h,
                                cos_phi_h, sin_phi_h);
}

/* (wi, wo) of Rusinkiewicz angles (radians). */
inline void half_diff_to_directions(real theta_h, real phi_h, real theta_d, real phi_d,
                                    real3 *wi, real3 *wo)
{
    half_diff_cs_to_directions(cos(theta_h), sin(theta_h), cos(phi_h), sin(phi_h),
                               cos(theta_d), sin(theta_d), cos(phi_d), sin(phi_d), wi, wo);
}

/* Azimuth atan2(y, x) wrapped to [0, 2π). */
inline real azimuth(real y, real x)
{
    real phi = atan2(y, x);
    return phi < R(0.0) ? phi + R(2.0) * BRDFGEN_PI : phi;
}

/* Rusinkiewicz angles of a direction pair: θh, θd in [0, π], φh, φd in [0, 2π).
 * Polar angles use atan2(sin, cos), accurate near 0 where acos is not.  Where h is the
 * normal (sin θh = 0) φh is 0; where wi = -wo (no half vector) every angle is 0. */
inline void directions_to_half_diff(real3 wi, real3 wo, real *theta_h, real *phi_h,
                                    real *theta_d, real *phi_d)
{
    real3 h = half_vector(wi, wo);
    if (!(dot(h, h) > R(0.0))) {
        *theta_h = *phi_h = *theta_d = *phi_d = R(0.0);
        return;
    }
    real cos_th = h.z;
    real sin_th = sqrt(h.x * h.x + h.y * h.y);
    real cos_ph = R(1.0), sin_ph = R(0.0);
    if (sin_th > R(0.0)) {
        cos_ph = h.x / sin_th;
        sin_ph = h.y / sin_th;
    }
    /* d = Ry(-θh) Rz(-φh) wi */
    real bx = cos_ph * wi.x + sin_ph * wi.y;
    real by = -sin_ph * wi.x + cos_ph * wi.y;
    real dx = cos_th * bx - sin_th * wi.z;
    real dz = sin_th * bx + cos_th * wi.z;
    *theta_h = atan2(sin_th, cos_th);
    *phi_h = sin_th > R(0.0) ? azimuth(h.y, h.x) : R(0.0);
    *theta_d = atan2(sqrt(dx * dx + by * by), dz);
    *phi_d = azimuth(by, dx);
}

/* Unit vector of a spherical direction given by cos/sin of θ (from z) and φ (from x). */
inline real3 spherical_cs_to_direction(real cos_theta, real sin_theta, real cos_phi,
                                       real sin_phi)
{
    return (real3)(sin_theta * cos_phi, sin_theta * sin_phi, cos_theta);
}

/* The four sample indices (data order) of C-order cell `flat` over sizes n0..n3. */
inline void table_cell_indices(uint flat, uint n0, uint n1, uint n2, uint n3,
                               uint *i0, uint *i1, uint *i2, uint *i3)
{
    *i3 = flat % n3;
    flat /= n3;
    *i2 = flat % n2;
    flat /= n2;
    *i1 = flat % n1;
    *i0 = flat / n1;
}

/* Direction pair of table cell `flat` (layout in the header comment). */
inline void table_cell_directions(uint flat, int param, uint n0, uint n1, uint n2, uint n3,
                                  __global const real *trig, real3 *wi, real3 *wo)
{
    uint i0, i1, i2, i3;
    table_cell_indices(flat, n0, n1, n2, n3, &i0, &i1, &i2, &i3);
    __global const real *t0 = trig;
    __global const real *t1 = t0 + 2 * n0;
    __global const real *t2 = t1 + 2 * n1;
    __global const real *t3 = t2 + 2 * n2;
    real c0 = t0[i0], s0 = t0[n0 + i0], c1 = t1[i1], s1 = t1[n1 + i1];
    real c2 = t2[i2], s2 = t2[n2 + i2], c3 = t3[i3], s3 = t3[n3 + i3];
    if (param == TABLE_PARAM_RUSINKIEWICZ) {
        half_diff_cs_to_directions(c0, s0, c1, s1, c2, s2, c3, s3, wi, wo);
    } else {
        *wi = spherical_cs_to_direction(c0, s0, c1, s1);
        *wo = spherical_cs_to_direction(c2, s2, c3, s3);
    }
}

/* The value a table stores for f at (wi, wo): TABLE_INVALID below the horizon, 0 for
 * anything not finite (no table holds NaN or Inf, docs/design.md §7), else f. */
inline real3 table_value(real3 f, real3 wi, real3 wo)
{
    if (!(wi.z > R(0.0)) || !(wo.z > R(0.0)))
        return (real3)(TABLE_INVALID, TABLE_INVALID, TABLE_INVALID);
    return (real3)(isfinite(f.x) ? f.x : R(0.0), isfinite(f.y) ? f.y : R(0.0),
                   isfinite(f.z) ? f.z : R(0.0));
}

#endif
