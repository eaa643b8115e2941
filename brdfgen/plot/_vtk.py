"""Lazy, headless access to pyvista/VTK (docs/platform.md §2).

Nothing here is imported until a plot is rendered, so ``import brdfgen.plot`` stays cheap
and works where no OpenGL is needed (the 2D plots are drawn with matplotlib, not VTK).
"""

from __future__ import annotations

import functools
import os

__all__ = ["pyvista", "WINDOW_VARIABLE"]

WINDOW_VARIABLE = "VTK_DEFAULT_OPENGL_WINDOW"


@functools.lru_cache(maxsize=None)
def pyvista():
    """The pyvista module, configured for off-screen rendering.

    VTK reads the window class from the environment: EGL renders with no X server and no
    extra packages, and is set unless the user chose another back-end.  A set-but-empty
    value makes VTK 9.7 segfault, so it counts as unset.
    """
    if not os.environ.get(WINDOW_VARIABLE):
        os.environ[WINDOW_VARIABLE] = "vtkEGLRenderWindow"
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    import pyvista as pv
    pv.OFF_SCREEN = True
    return pv
