"""Twin of ``kernels/layer_layout.h``: the packed layout of a material stack and the
accessors of a layer's RGB fields.

The ``LAYER_*`` offsets and ``MAX_INTERFACES`` are read from the header (one definition,
:func:`brdfgen.cl.headers.header_defines`); :meth:`brdfgen.Material.pack` writes rows of
``LAYER_STRIDE`` reals in this layout.  ``layer`` arguments are rows (..., LAYER_STRIDE).
"""

from __future__ import annotations

import numpy as np

from ..cl.headers import header_defines

__all__ = ["LAYER_KIND_DIELECTRIC", "LAYER_KIND_CONDUCTOR", "LAYER_KIND_MEDIUM", "LAYER_KIND",
           "LAYER_ETA", "LAYER_K", "LAYER_ALPHA_X", "LAYER_ALPHA_Y", "LAYER_COS_PHI",
           "LAYER_SIN_PHI", "LAYER_THICKNESS", "LAYER_SIGMA_A", "LAYER_SIGMA_S", "LAYER_HG_G",
           "LAYER_STRIDE", "MAX_INTERFACES", "layer_eta", "layer_k", "layer_sigma_a"]

_H = header_defines("layer_layout.h")
LAYER_KIND_DIELECTRIC = _H["LAYER_KIND_DIELECTRIC"]
LAYER_KIND_CONDUCTOR = _H["LAYER_KIND_CONDUCTOR"]
LAYER_KIND_MEDIUM = _H["LAYER_KIND_MEDIUM"]
LAYER_KIND = _H["LAYER_KIND"]
LAYER_ETA = _H["LAYER_ETA"]
LAYER_K = _H["LAYER_K"]
LAYER_ALPHA_X = _H["LAYER_ALPHA_X"]
LAYER_ALPHA_Y = _H["LAYER_ALPHA_Y"]
LAYER_COS_PHI = _H["LAYER_COS_PHI"]
LAYER_SIN_PHI = _H["LAYER_SIN_PHI"]
LAYER_THICKNESS = _H["LAYER_THICKNESS"]
LAYER_SIGMA_A = _H["LAYER_SIGMA_A"]
LAYER_SIGMA_S = _H["LAYER_SIGMA_S"]
LAYER_HG_G = _H["LAYER_HG_G"]
LAYER_STRIDE = _H["LAYER_STRIDE"]
#: Interfaces per stack the kernels accept.
MAX_INTERFACES = _H["MAX_INTERFACES"]


def layer_eta(layer):
    """Absolute IOR n (..., 3) of layer rows, per channel."""
    return np.asarray(layer, np.float64)[..., LAYER_ETA:LAYER_ETA + 3]


def layer_k(layer):
    """Absolute extinction coefficient k (..., 3) of layer rows (dielectric: 0)."""
    return np.asarray(layer, np.float64)[..., LAYER_K:LAYER_K + 3]


def layer_sigma_a(layer):
    """Absorption coefficient σa (..., 3) of medium rows, per unit thickness."""
    return np.asarray(layer, np.float64)[..., LAYER_SIGMA_A:LAYER_SIGMA_A + 3]
