"""Evaluate an RGL ``.bsdf`` file as Mitsuba 3's ``measured`` plugin does
(``src/bsdfs/measured.cpp``, ``eval`` and ``pdf``), in float64 NumPy.

Used to check a written file without a renderer and to read any ``.bsdf`` file back as
BRDF values.  Directions follow the renderer: ``w_c`` the conditioning direction (toward
the viewer), ``w_s`` the other one; the result is f(w_s, w_c) cos θ_s, which is what
``BSDF::eval`` returns.
"""

from __future__ import annotations

import numpy as np

from .warp import Marginal2D, ParamGrid, phi_to_u, theta_to_u

__all__ = ["MeasuredLookup"]


def _elevation(d):
    """2 asin(|d − z|/2): θ without acos's loss of precision near the pole."""
    dist = np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2 + (d[..., 2] - 1.0) ** 2)
    return 2.0 * np.arcsin(np.clip(0.5 * dist, -1.0, 1.0))


def _mulsign_neg(a, b):
    """dr::mulsign_neg: a · (−sign b), with sign(+0) = +1."""
    return np.where(np.signbit(b), a, -a)


class MeasuredLookup:
    """The interpolants of a file's fields (name → array, as read)."""

    def __init__(self, fields: dict):
        theta_i = np.asarray(fields["theta_i"], np.float64)
        phi_i = np.asarray(fields["phi_i"], np.float64)
        self.isotropic = phi_i.size <= 2
        self.reduction = 1 if self.isotropic else \
            int(np.rint(2.0 * np.pi / (phi_i[-1] - phi_i[0])))
        self.jacobian = bool(np.asarray(fields["jacobian"]).ravel()[0])
        params = ParamGrid([phi_i, theta_i])
        self.ndf = Marginal2D(fields["ndf"], normalize=False, sampling=False)
        self.sigma = Marginal2D(fields["sigma"], normalize=False, sampling=False)
        self.vndf = Marginal2D(fields["vndf"], params)
        self.luminance = Marginal2D(fields["luminance"], params)
        if "wavelengths" in fields:
            self.wavelengths = np.asarray(fields["wavelengths"], np.float64)
            colour = fields["spectra"]
        else:
            self.wavelengths = None
            colour = fields["rgb"]
        self.n_channels = colour.shape[2]
        chan = self.wavelengths if self.wavelengths is not None else \
            np.arange(self.n_channels, dtype=np.float64)
        self.channel_params = chan
        self.colour = Marginal2D(colour, ParamGrid([phi_i, theta_i, chan]), normalize=False,
                                 sampling=False)

    def _coordinates(self, w_c, w_s):
        w_c = np.array(w_c, np.float64, copy=True).reshape(-1, 3)
        w_s = np.array(w_s, np.float64, copy=True).reshape(-1, 3)
        active = (w_c[:, 2] > 0.0) & (w_s[:, 2] > 0.0)
        if self.reduction >= 2:
            sy = w_c[:, 1].copy()
            sx = w_c[:, 0].copy() if self.reduction == 4 else sy
            for w in (w_c, w_s):
                w[:, 0] = _mulsign_neg(w[:, 0], sx)
                w[:, 1] = _mulsign_neg(w[:, 1], sy)
        m = w_c + w_s
        norm = np.linalg.norm(m, axis=1)
        m = m / np.where(norm > 0.0, norm, 1.0)[:, None]
        theta_c, phi_c = _elevation(w_c), np.arctan2(w_c[:, 1], w_c[:, 0])
        theta_m, phi_m = _elevation(m), np.arctan2(m[:, 1], m[:, 0])
        u_c = np.stack([theta_to_u(theta_c), phi_to_u(phi_c)], -1)
        u_m = np.stack([theta_to_u(theta_m),
                        phi_to_u(phi_m - phi_c if self.isotropic else phi_m)], -1)
        u_m[:, 1] -= np.floor(u_m[:, 1])
        return active, w_c, m, theta_c, phi_c, u_c, u_m

    def eval(self, w_c, w_s) -> np.ndarray:
        """f(w_s, w_c) cos θ_s (N, n_channels): Mitsuba's ``eval`` (RGB files: the three
        channels; spectral files: every stored wavelength)."""
        active, _, _, theta_c, phi_c, u_c, u_m = self._coordinates(w_c, w_s)
        params = [phi_c, theta_c]
        s, _ = self.vndf.invert(u_m, params)
        out = np.empty((s.shape[0], self.n_channels))
        for c, lam in enumerate(self.channel_params):
            out[:, c] = self.colour.eval(s, params + [np.full(s.shape[0], lam)])
        if self.jacobian:
            out *= (self.ndf.eval(u_m) / (4.0 * self.sigma.eval(u_c)))[:, None]
        return np.where(active[:, None], out, 0.0)

    def pdf(self, w_c, w_s) -> np.ndarray:
        """The solid-angle density (1/sr) of the renderer's sampling of w_s: Mitsuba's
        ``pdf`` (luminance warp, then the VNDF warp, then reflection)."""
        active, w, m, theta_c, phi_c, _, u_m = self._coordinates(w_c, w_s)
        params = [phi_c, theta_c]
        s, vndf_pdf = self.vndf.invert(u_m, params)
        lum = self.luminance.eval(s, params)
        sin_m = np.sqrt(np.maximum(0.0, 1.0 - m[:, 2] ** 2))
        jac = np.maximum(2.0 * np.pi ** 2 * u_m[:, 0] * sin_m, 1e-6) * 4.0 * np.sum(w * m, 1)
        return np.where(active, vndf_pdf * lum / jac, 0.0)
