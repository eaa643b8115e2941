"""The adaptive parameterisation of Dupuy & Jakob 2018 ("An adaptive parameterization
for efficient material acquisition and rendering"), the content of an RGL ``.bsdf``
file: :mod:`.ndf` (the material's microfacet statistics), :mod:`.warp` (the renderer's
2D warps, replicated), :mod:`.build` (the fields made from a material) and
:mod:`.lookup` (a file evaluated as Mitsuba 3's ``measured`` plugin does).  The file
itself is written and read by :mod:`brdfgen.io.rgl`.
"""

from .build import DEFAULT_RESOLUTION, RGLResolution, build_fields, check_resolution
from .lookup import MeasuredLookup

__all__ = ["build_fields", "check_resolution", "RGLResolution", "DEFAULT_RESOLUTION",
           "MeasuredLookup"]
