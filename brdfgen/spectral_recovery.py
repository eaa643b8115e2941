"""RGB → reflectance spectrum for renderers' spectral modes (the spectral RGL ``.bsdf``).

brdfgen's model is RGB (linear Rec.709, docs/design.md §1); a spectral renderer needs a
spectrum per value.  The recovery used is **Mallett & Yuksel 2019** ("Spectral Primary
Decomposition for Rendering with sRGB Reflectance"): three non-negative basis spectra
B_r, B_g, B_b (colour-science's ``MSDS_BASIS_FUNCTIONS_sRGB_MALLETT2019``, 380-780 nm in
5 nm steps) with ρ(λ) = r B_r(λ) + g B_g(λ) + b B_b(λ).  Chosen over the other published
recoveries in colour-science by the round trip spectrum → RGB through the observer of
Mitsuba 3's spectral variants (:func:`spectrum_to_rgb`), measured by
``scripts/rgl_spectral_recovery.py`` on the 24 ColorChecker colours, gold/copper F0 and
the primaries (max / median relative error of the largest channel):

======================================  ==============  ==============
Mallett 2019, 5 nm (its own sampling)    1.2·10⁻³        5.9·10⁻⁴
Jakob & Hanika 2019 via XYZ              1.7·10⁻³        5.0·10⁻⁴
Smits 1999 (sRGB in)                     9.7·10⁻²        3.9·10⁻²
======================================  ==============  ==============

Jakob 2019 is as accurate but needs a non-linear optimisation per colour (≈0.5 s each
here, for ~10⁶ table values) or a 3D coefficient table; Smits' basis is built for an
equal-energy white and is off by several per cent under D65.  Mallett's recovery is
also **linear**, which matters for a table: Mitsuba interpolates the stored spectra
bilinearly between samples and slices, and with a linear recovery that interpolation is
exactly the spectrum of the interpolated RGB, so the spectral file renders what the RGB
file renders.  Coarser sampling costs accuracy (Mitsuba interpolates linearly between
the stored wavelengths): 10 nm gives 9.0·10⁻³, 20 nm 2.0·10⁻² (same script).

Values above 1 (a BRDF weight may exceed 1) scale linearly; the basis stays
non-negative, so spectra of non-negative RGB are non-negative.
"""

from __future__ import annotations

import functools

import numpy as np

from .errors import InputError

__all__ = ["RECOVERY_WAVELENGTH_STEPS", "recovery_wavelengths", "mallett2019_basis",
           "rgb_to_spectra", "spectrum_to_rgb", "mitsuba_observer"]

#: The basis is tabulated at 5 nm from 380 to 780 nm; coarser files take every k-th sample.
RECOVERY_WAVELENGTH_STEPS = (5, 10, 20)
OBSERVER = "CIE 1931 2 Degree Standard Observer"


def recovery_wavelengths(step: int = 5) -> np.ndarray:
    """The wavelengths (nm) of a spectral file: 380-780 nm every ``step`` nm."""
    if step not in RECOVERY_WAVELENGTH_STEPS:
        raise InputError("wavelength_step", f"{step!r} is not one of "
                         f"{', '.join(map(str, RECOVERY_WAVELENGTH_STEPS))} (nm)")
    return np.arange(380.0, 780.0 + 0.5, float(step))


@functools.lru_cache(maxsize=4)
def mallett2019_basis(step: int = 5) -> np.ndarray:
    """(n_λ, 3) basis spectra (B_r, B_g, B_b) of Mallett & Yuksel 2019 at
    :func:`recovery_wavelengths` (``step``)."""
    import colour   # deferred: >1 s import
    wl = recovery_wavelengths(step)
    basis = colour.recovery.MSDS_BASIS_FUNCTIONS_sRGB_MALLETT2019
    if not np.allclose(basis.wavelengths, recovery_wavelengths(5)):
        raise RuntimeError("colour-science's Mallett 2019 basis is not tabulated at "
                           "380-780 nm in 5 nm steps")
    out = np.asarray(basis.values, np.float64)[:: step // 5]
    assert out.shape == (wl.size, 3)
    out.setflags(write=False)
    return out


def rgb_to_spectra(rgb, step: int = 5) -> np.ndarray:
    """Reflectance spectra (..., n_λ) of linear-Rec.709 RGB (..., 3) by Mallett 2019
    (linear: ρ = rgb @ Bᵀ) at :func:`recovery_wavelengths` (``step``)."""
    return np.asarray(rgb, np.float64) @ mallett2019_basis(step).T


@functools.lru_cache(maxsize=1)
def mitsuba_observer() -> tuple:
    """(λ (nm), W (n, 3), M (3, 3)): the colour pipeline of Mitsuba 3's spectral variants
    as colour-science tables — the CIE 1931 2° observer on 360-830 nm at 1 nm, a
    D65-spectrum emitter (Mitsuba's RGB emitters in spectral mode are D65 times the
    upsampled colour) normalised so D65 has Y = 1, and XYZ → linear sRGB without
    chromatic adaptation (D65 white)."""
    import colour
    cmfs = colour.MSDS_CMFS[OBSERVER]
    shape = colour.SpectralShape(360, 830, 1)
    cmfs = cmfs.copy().align(shape)
    d65 = colour.SDS_ILLUMINANTS["D65"].copy().align(shape)
    w = np.asarray(cmfs.values, np.float64) * np.asarray(d65.values, np.float64)[:, None]
    w /= w[:, 1].sum()
    xy = colour.CCS_ILLUMINANTS[OBSERVER]["D65"]
    m = np.asarray(colour.XYZ_to_RGB(np.eye(3), "sRGB", illuminant=xy,
                                     chromatic_adaptation_transform=None), np.float64)
    return np.asarray(cmfs.wavelengths, np.float64), w, m


def spectrum_to_rgb(spectra, wavelengths) -> np.ndarray:
    """Linear sRGB (..., 3) of reflectance spectra (..., n_λ) sampled at ``wavelengths``
    (nm) as Mitsuba's spectral variant sees them under a white (D65) light: interpolated
    linearly between the samples and clamped at the ends (its parameter interpolation),
    then :func:`mitsuba_observer`."""
    lam, w, m = mitsuba_observer()
    s = np.asarray(spectra, np.float64)
    wl = np.asarray(wavelengths, np.float64)
    flat = s.reshape(-1, wl.size)
    dense = np.stack([np.interp(lam, wl, row) for row in flat]) if flat.size else \
        np.zeros((0, lam.size))
    return ((dense @ w) @ m).reshape(s.shape[:-1] + (3,))
