/* frame.h -- the local shading frame of docs/design.md §1 and the direction helpers on it.
 *
 * z is the macro-surface normal, x the tangent, y = z × x.  Directions point away from the
 * surface.  A layer's own tangent frame is the surface frame turned about z by its rotation
 * φ (tangent (cos φ, sin φ, 0)); layers carry (cos φ, sin φ) so no trig runs per evaluation.
 * Twin: brdfgen/reference/frame.py (same names, same argument order).
 */
#ifndef BRDFGEN_FRAME_H
#define BRDFGEN_FRAME_H
#include "brdfgen_real.h"

inline real cos_theta(real3 w) { return w.z; }
inline real abs_cos_theta(real3 w) { return fabs(w.z); }
inline real cos2_theta(real3 w) { return w.z * w.z; }
inline real sin2_theta(real3 w) { return fmax(R(0.0), R(1.0) - w.z * w.z); }

/* Express a surface-frame direction in the frame of a layer rotated by φ about z. */
BRDFGEN_INLINE real3 to_layer_frame(real3 w, real cos_phi, real sin_phi)
{
    return (real3)(cos_phi * w.x + sin_phi * w.y, -sin_phi * w.x + cos_phi * w.y, w.z);
}

/* The inverse of to_layer_frame. */
inline real3 from_layer_frame(real3 w, real cos_phi, real sin_phi)
{
    return (real3)(cos_phi * w.x - sin_phi * w.y, sin_phi * w.x + cos_phi * w.y, w.z);
}

/* Mirror direction of w about the normal n (both unit, pointing away from the surface). */
inline real3 reflect(real3 w, real3 n)
{
    return R(2.0) * dot(w, n) * n - w;
}

/* Unit half vector of a reflection pair, on the side of +z; (0,0,0) when wi = -wo.
 * Branch-free (selects, vsqrt); the per-pair kernels form theirs from the caller's
 * float64 directions instead (eval_pairs.cl load_pairs). */
BRDFGEN_INLINE real3 half_vector(real3 wi, real3 wo)
{
    real3 h = wi + wo;
    real len2 = h.x * h.x + h.y * h.y + h.z * h.z;
    int ok = len2 > R(0.0);
    real inv = R(1.0) / vsqrt(ok ? len2 : R(1.0));
    inv = h.z < R(0.0) ? -inv : inv;
    inv = ok ? inv : R(0.0);
    return (real3)(h.x * inv, h.y * inv, h.z * inv);
}

/* Refract w (pointing away from the surface on the side of n) through a surface whose
 * relative IOR is eta = η_transmitted / η_incident.  Returns 0 on total internal
 * reflection, else 1 with *wt the unit refracted direction (on the other side of n). */
inline int refract(real3 w, real3 n, real eta, real3 *wt)
{
    real cos_i = dot(n, w);
    real sin2_i = fmax(R(0.0), R(1.0) - cos_i * cos_i);
    real sin2_t = sin2_i / (eta * eta);
    if (sin2_t >= R(1.0)) return 0;
    real cos_t = sqrt(R(1.0) - sin2_t);
    *wt = -w / eta + (cos_i / eta - cos_t) * n;
    return 1;
}

#endif
