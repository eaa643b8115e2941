"""brdfgen: dense 4D anisotropic layered BRDF tables and precomputed LUTs, baked with OpenCL.

Public API: :class:`Material` (stacks of interfaces and media), :func:`evaluate`
(f(wi, wo) for any material).  Conventions: :mod:`brdfgen.conventions`.
"""

from ._version import __version__
from .errors import BrdfgenError, InputError
from .evaluate import evaluate, lobes
from .layered import Lobe
from .options import ModelOptions
from .material import Interface, Material, Medium

__all__ = ["__version__", "Material", "Interface", "Medium", "evaluate", "lobes", "Lobe",
           "ModelOptions", "BrdfgenError", "InputError"]
