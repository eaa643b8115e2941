"""The conventions every part of brdfgen shares (docs/design.md §1).  Decided here, once.

Frame
    Local frame: z is the macro-surface normal, x the surface tangent, y = z × x.
Directions
    ``wi`` points toward the light, ``wo`` toward the viewer, both away from the surface.
    Spherical angles: θ from z, φ from x toward y, φ ∈ [0, 2π).
BRDF values
    f(wi, wo) in 1/sr **without** the cosine factor.  Tables/LUTs storing cosine-weighted
    or integrated values say so in their metadata.
Roughness
    The GGX α itself.  Perceptual roughness √α only as an optional LUT axis warp.
Microfacet model
    Anisotropic GGX D; height-correlated Smith G2 = 1/(1 + Λ(wi) + Λ(wo)); visible-normal
    sampling (Heitz 2018).
Fresnel
    Exact unpolarised dielectric and conductor (complex IOR n + ik) Fresnel.
Layers
    A layer's tangent is the surface tangent turned about z by ``rotation_deg`` (positive:
    from x toward y), i.e. (cos φ, sin φ, 0).  IORs are absolute; the outside is air.
Colour
    RGB triples are linear Rec.709/sRGB primaries (CIE 1931 2°, D65) unless metadata says
    otherwise.
"""

from __future__ import annotations

import numpy as np

#: Smallest GGX α the model accepts; smaller values are clamped with a warning (pbrt-v4 and
#: Mitsuba 3 use the same floor: below it D's peak overflows float32 at grazing angles).
ALPHA_MIN = 1e-4
#: Largest α accepted (the GGX lobe is then nearly uniform over the hemisphere).
ALPHA_MAX = 1.0
#: IOR of the outside medium.
IOR_OUTSIDE = 1.0
#: Tolerance on |w| − 1 for directions handed to the public API.
UNIT_TOLERANCE = 1e-4

CHANNELS_RGB = ("R", "G", "B")


def spherical_to_direction(theta, phi):
    """Unit vectors (..., 3) from polar angle θ (from z) and azimuth φ (from x toward y),
    radians."""
    theta = np.asarray(theta, np.float64)
    phi = np.asarray(phi, np.float64)
    s = np.sin(theta)
    return np.stack(np.broadcast_arrays(s * np.cos(phi), s * np.sin(phi), np.cos(theta)), -1)


def direction_to_spherical(w):
    """(θ, φ) in radians of unit vectors (..., 3); φ wrapped to [0, 2π)."""
    w = np.asarray(w, np.float64)
    theta = np.arccos(np.clip(w[..., 2], -1.0, 1.0))
    phi = np.mod(np.arctan2(w[..., 1], w[..., 0]), 2.0 * np.pi)
    return theta, phi
