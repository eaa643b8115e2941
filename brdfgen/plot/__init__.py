"""Seeing BRDFs: 3D lobes, 2D table slices, lit-sphere previews and the paper's figure
grids (docs/plots.md).

Every function returns the numbers behind its picture (mesh radii, slice values,
linear radiance) so they can be checked, and writes PNG (previews also linear EXR).
pyvista/VTK are imported only when something is rendered, configured for headless EGL.

- :func:`lobe_mesh`, :func:`plot_lobe` -- r(ωo) = f(wi, ωo) cos θo for a fixed wi;
- :func:`slice_values`, :func:`plot_slice` -- θh × θd image slices and fixed-wi
  hemispheres;
- :func:`render_preview`, :func:`preview` -- a sphere (and a tilted plane) under a
  directional light and an optional environment;
- :func:`plot_figures` -- coat roughness and frame rotation grids, analytic vs Monte Carlo;
- :func:`load_source` -- what to plot: a scene material (analytic or reference) or a table.
"""

from .figures import FIGURES, FigureResult, figure_materials, plot_figures
from .lobe import LobeMesh, LobePlot, lobe_mesh, plot_lobe
from .png import read_png, write_png
from .preview import PreviewResult, load_environment, preview, render_preview, write_exr
from .slices import SliceResult, plot_slice, slice_values
from .source import AnalyticSource, ReferenceSource, Source, TableSource, load_source

__all__ = ["lobe_mesh", "plot_lobe", "LobeMesh", "LobePlot", "plot_slice", "slice_values",
           "SliceResult", "preview", "render_preview", "PreviewResult", "load_environment",
           "write_exr", "plot_figures", "figure_materials", "FigureResult", "FIGURES",
           "load_source", "Source", "AnalyticSource", "ReferenceSource", "TableSource",
           "write_png", "read_png"]
