"""Accuracy of the analytic layered model against the Monte Carlo reference (issue 6).

``brdfgen bench accuracy -o DIR`` (or ``python -m brdfgen.accuracy -o DIR [--quick]``)
runs :func:`run_accuracy`: a material matrix (:mod:`.materials`, Yamaguchi et al. 2019's
experiments and more) × incident angles × every option set (:mod:`.optionsets`), with
errors (:mod:`.metrics`: albedo per lobe and in total, lobe rRMSE over the hemisphere on
mc_lobe's bins via :mod:`.quadrature`, lobe width and orientation via :mod:`.roughness`)
and run times, the Pareto front and the chosen defaults (:mod:`.pareto`), and a Markdown +
PNG report (:mod:`.report`).  docs/accuracy.md describes the results.
"""

from .aggregate import aggregate
from .benchmark import PRESETS, AccuracyConfig, choose_defaults, run_accuracy
from .materials import CLASSES, Case, material_matrix
from .metrics import lobe_energy_errors, lobe_rrmse, orientation_error_deg, relative_l1
from .pareto import pareto_front, pick_tradeoff
from .quadrature import BinQuadrature, lobe_quadrature
from .roughness import DiscVarianceTable, lobe_roughness, single_lobe_moments, \
    tabulate_disc_variance

__all__ = ["run_accuracy", "AccuracyConfig", "PRESETS", "aggregate", "choose_defaults",
           "material_matrix", "Case", "CLASSES", "relative_l1", "lobe_energy_errors",
           "lobe_rrmse", "orientation_error_deg", "pareto_front", "pick_tradeoff",
           "lobe_quadrature", "BinQuadrature", "tabulate_disc_variance", "DiscVarianceTable",
           "lobe_roughness", "single_lobe_moments"]
