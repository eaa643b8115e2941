"""LUT baking (issue 3): declared specs, deterministic OpenCL quadrature, engine and model
LUTs.  Documentation: docs/luts.md.

- :data:`LUTS` -- name -> :class:`LUTSpec` (the catalogue, brdfgen/lut/catalog.py);
- :func:`bake_lut(name, resolution=None, samples=None, **switches) <bake_lut>` -> Dataset;
- :func:`model_lut(name) <model_lut>` -- "fgd"/"tir" at default resolution, cached on disk;
- :func:`model_luts(options, material) <model_luts>` -- the packed ones an evaluation needs;
- :func:`pack_for_device(ds) <pack_for_device>` -- the flat array kernels/lut_lookup.h reads.
"""

from .bake import bake_lut, bake_spec, evaluate_spec, resolve
from .catalog import LUTS, MODEL_LUTS
from .device import pack_for_device
from .model import cache_dir, model_lut, model_luts
from .spec import AxisSpec, LUTSpec, Switch

__all__ = ["LUTS", "MODEL_LUTS", "LUTSpec", "AxisSpec", "Switch", "bake_lut", "bake_spec",
           "evaluate_spec", "resolve", "model_lut", "model_luts", "cache_dir", "pack_for_device"]
