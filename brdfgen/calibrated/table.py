"""A computed calibration: the residual table, the energy scale and the measured lobe
energies of one material, with its identity (docs/calibrated.md).

:meth:`Calibration.pack` gives the flat array the kernels read (kernels/calibration.h);
:meth:`Calibration.save` / :meth:`Calibration.load` the on-disk form of the cache (one
``.npz``, written atomically).
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..io.atomic import atomic_write_bytes
from ..reference.calibration import CALIB_AZ_RELATIVE, CALIB_AZ_TURNED, CALIB_HEADER, \
    CALIB_N_PHI, CALIB_N_PHI_H, CALIB_N_SCALE_PHI, CALIB_N_SCALE_THETA, CALIB_N_THETA, \
    CALIB_N_THETA_H, CALIB_RELATIVE
from .settings import CalibrationSettings

__all__ = ["Calibration", "FORMAT_VERSION", "azimuth_mode"]

#: 2: anisotropic stacks bin φh from the incident azimuth (CALIB_AZ_TURNED); format 1 binned
#: it from x.  A file of another version is computed again (brdfgen.calibrated.build).
FORMAT_VERSION = 2


def azimuth_mode(n_phi: int) -> int:
    """The half-vector bins' azimuth mode (kernels/calibration.h CALIB_AZ_*) of a table with
    ``n_phi`` incident φ nodes: relative to the incident azimuth in both cases, with φ nodes
    (turned) for anisotropic stacks, without (relative) for isotropic ones."""
    return CALIB_AZ_RELATIVE if n_phi == 1 else CALIB_AZ_TURNED


@dataclass(eq=False)
class Calibration:
    """The calibration of one material under one set of analytic-model options.

    theta_nodes_deg (Ni,): incident θ nodes; n_phi: φ nodes over [0, π) (1: isotropic);
    the residual's half-vector azimuths are measured from the incident one (:attr:`relative`);
    residual (Ni, Nj, Nh, Np, 3): the
    residual of f (1/sr) per node and half-vector bin, residual_se its standard error,
    certainty (Ni, Nj, Nh, Np) the bin's ∫ cos θo dωo (sr; 0 where unreachable);
    scale (Ns, Nsp, 3): energy scale (RGB) at x = sqrt(cos θ) = i/(Ns − 1) and φ = kπ/Nsp;
    lobe_energy (Ni, Nj, n_interfaces, 3) with lobe_energy_se: the Monte Carlo albedo of
    each depth class at the nodes; albedo (Ni, Nj, 3): their sum; key: the cache key
    (content hash); meta: material, options, settings, device and timings (JSON)."""

    settings: CalibrationSettings
    theta_nodes_deg: np.ndarray
    n_phi: int
    residual: np.ndarray
    residual_se: np.ndarray
    certainty: np.ndarray
    scale: np.ndarray
    lobe_energy: np.ndarray
    lobe_energy_se: np.ndarray
    key: str
    meta: dict = field(default_factory=dict)

    @property
    def relative(self) -> int:
        """The half-vector bins' azimuth mode (:func:`azimuth_mode`): CALIB_AZ_RELATIVE for
        isotropic stacks, CALIB_AZ_TURNED for anisotropic ones."""
        return azimuth_mode(self.n_phi)

    @property
    def albedo(self) -> np.ndarray:
        """Monte Carlo directional albedo (Ni, Nj, 3) at the nodes."""
        return self.lobe_energy.sum(axis=2)

    def node_directions(self) -> np.ndarray:
        """Incident directions (Ni, Nj, 3) of the nodes."""
        t = np.radians(self.theta_nodes_deg)[:, None]
        p = (np.arange(self.n_phi) * np.pi / self.n_phi)[None, :]
        return np.stack(np.broadcast_arrays(np.sin(t) * np.cos(p), np.sin(t) * np.sin(p),
                                            np.cos(t)), -1)

    def pack(self, with_scale: bool = True) -> np.ndarray:
        """The flat float64 table of kernels/calibration.h (cast to the kernel precision by
        the caller); without the scale table the energy scale is 1."""
        ni, nj, nh, np_, _ = self.residual.shape
        ns, nsp = self.scale.shape[:2] if with_scale else (0, 0)
        head = np.zeros(CALIB_HEADER)
        head[CALIB_N_THETA], head[CALIB_N_PHI] = ni, nj
        head[CALIB_N_THETA_H], head[CALIB_N_PHI_H] = nh, np_
        head[CALIB_RELATIVE] = float(self.relative)
        head[CALIB_N_SCALE_THETA], head[CALIB_N_SCALE_PHI] = ns, nsp
        mu = np.cos(np.radians(self.theta_nodes_deg))
        bins = np.concatenate([self.residual * self.certainty[..., None],
                               self.certainty[..., None]], -1)
        parts = [head, mu, bins.ravel()]
        if with_scale:
            parts.append(self.scale.ravel())
        return np.ascontiguousarray(np.concatenate(parts), np.float64)

    # -- on-disk form -----------------------------------------------------------------
    _ARRAYS = ("theta_nodes_deg", "residual", "residual_se", "certainty", "scale", "lobe_energy",
               "lobe_energy_se")

    def to_bytes(self) -> bytes:
        head = {"format_version": FORMAT_VERSION, "key": self.key, "n_phi": self.n_phi,
                "settings": self.settings.to_dict(), "meta": self.meta}
        buf = io.BytesIO()
        np.savez(buf, header=np.array(json.dumps(head, sort_keys=True)),
                 **{k: getattr(self, k) for k in self._ARRAYS})
        return buf.getvalue()

    def save(self, path, shared: bool = False) -> None:
        """Write atomically (temporary file, then rename); ``shared``: ``path`` is an entry
        of the calibration cache, which other processes write and prune too."""
        atomic_write_bytes(path, self.to_bytes(), shared=shared)

    @classmethod
    def load(cls, path) -> "Calibration":
        """Read a file written by :meth:`save`; InputError if it is not one."""
        try:
            with np.load(path, allow_pickle=False) as z:
                head = json.loads(str(z["header"]))
                arrays = {k: np.array(z[k], np.float64) for k in cls._ARRAYS}
        except (OSError, ValueError, KeyError) as exc:
            raise InputError("calibration", f"{path}: not a calibration file ({exc})") \
                from None
        if head.get("format_version") != FORMAT_VERSION:
            raise InputError("calibration", f"{path}: format version "
                             f"{head.get('format_version')!r}, expected {FORMAT_VERSION}")
        return cls(CalibrationSettings.from_dict(head["settings"]), n_phi=int(head["n_phi"]),
                   key=head["key"], meta=head.get("meta", {}), **arrays)
