"""Lobe width and orientation from Monte Carlo disc covariances (docs/accuracy.md, "What is
compared"): the inversion lives in :mod:`brdfgen.lobe_roughness`, where ``brdfgen.lobes``
reports the refracted model's deeper lobes with the same estimator; this module is the
benchmark's name for it."""

from ..lobe_roughness import ALPHA_GRID, GRID, DiscVarianceTable, LobeRoughness, \
    _table_guess, fold_line_deg, incident_direction, lobe_roughness, single_lobe_moments, \
    tabulate_disc_variance

__all__ = ["ALPHA_GRID", "DiscVarianceTable", "tabulate_disc_variance", "single_lobe_moments",
           "lobe_roughness", "LobeRoughness", "incident_direction", "GRID", "fold_line_deg",
           "_table_guess"]
