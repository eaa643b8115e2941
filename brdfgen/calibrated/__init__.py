"""The calibrated model: the analytic layered model corrected by what the Monte Carlo
reference measures for the same material (docs/calibrated.md).

``brdfgen.evaluate(material, wi, wo, model="calibrated", calibration=...)`` and
``brdfgen.lobes(material, w, model="calibrated")`` use it; :func:`calibrate` computes (or
reads from the on-disk cache) the :class:`Calibration` of a material for given
:class:`CalibrationSettings`.
"""

from .build import calibrate, resolve_calibration
from .cache import cache_dir, cache_path, calibration_key
from .model import calibrated_lobes, calibrated_pairs
from .settings import BASE_OPTIONS, DEFAULT_BINS, DEFAULT_NODES, DEFAULT_SAMPLES, \
    CalibrationSettings, base_options, theta_nodes_deg
from .table import Calibration

__all__ = ["calibrate", "resolve_calibration", "Calibration", "CalibrationSettings",
           "calibrated_pairs", "calibrated_lobes", "cache_dir", "cache_path",
           "calibration_key", "theta_nodes_deg", "MODELS", "DEFAULT_SAMPLES",
           "DEFAULT_NODES", "DEFAULT_BINS", "check_model", "resolve_model", "BASE_OPTIONS",
           "base_options"]

#: The models of ``brdfgen.evaluate`` / ``lobes`` / scene outputs.
MODELS = ("analytic", "calibrated")


def check_model(model) -> str:
    """``model`` validated against :data:`MODELS` (InputError naming ``model``)."""
    from ..errors import InputError
    if model not in MODELS:
        raise InputError("model", f"{model!r} is not one of {', '.join(MODELS)}")
    return model


def resolve_model(material, options, model: str, calibration,
                  device=None, progress: bool = True):
    """The Calibration a table of ``model`` needs (None for the analytic model, which
    takes no calibration: InputError naming ``calibration`` if one is given)."""
    from ..errors import InputError
    check_model(model)
    if model == "calibrated":
        return resolve_calibration(material, calibration, options, device, progress)
    if calibration is not None:
        raise InputError("calibration", "only the calibrated model takes a calibration "
                         "(model='calibrated')")
    return None
