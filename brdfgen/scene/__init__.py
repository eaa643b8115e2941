"""Scene files (docs/design.md §5-7): the whole scene validated before any work, a
dependency graph of what to bake, selective and resumable baking, and the CI manifest.

A scene is a TOML file of ``[materials.NAME]`` tables and ``[[outputs]]`` entries::

    [[outputs]]
    material = "brushed_gold"        # a [materials.NAME] of the same file
    kind = "table"
    format = "merl4d"                # merl (isotropic, MERL's fixed layout) | merl4d | exr | npy
    resolution = [90, 180, 90, 180]  # optional; axes in the parameterisation's order
    path = "out/gold.brdf4d"         # relative to the scene file (or --out-dir)
    parameterization = "rusinkiewicz"  # optional: rusinkiewicz | spherical
    precision = "float32"            # optional: float32 | float64
    options = { cosine = "half" }    # optional ModelOptions
    model = "calibrated"             # optional: analytic (default) | calibrated
    calibration = { samples = 1048576, nodes = [10, 8] }   # optional: the calibrated
                                     # model's settings (docs/calibrated.md)
    allow_inexact_fold = false       # optional: write MERL for a non-reciprocal material
    tolerance = { rtol = 1e-3, atol = 1e-6 }   # optional: verify's tolerance across devices

LUT entries::

    [[outputs]]
    kind = "lut"
    lut = "dfg"                      # a brdfgen.lut.LUTS name (docs/luts.md)
    format = "exr"                   # optional: exr (default) | npy | merl4d
    resolution = [128, 128]          # optional; one size per axis
    samples = 16                     # optional: the quadrature order
    nov = "sqrt"                     # optional: that LUT's switches (LUTS[name].switches)
    path = "out/dfg.exr"

are resolved by ``brdfgen.lut.resolve`` at validation, baked by ``brdfgen.lut.bake_lut``
and written with ``brdfgen.io.write``.

A material's way from scene file to table file, one module per stage:

1. :mod:`~brdfgen.scene.load` — :func:`load_scene`: TOML → a validated :class:`Scene` of
   :class:`TableOutput` / :class:`LutOutput` (:mod:`~brdfgen.scene.outputs`), each table
   request checked and sized once; :class:`SceneError` (:mod:`~brdfgen.scene.errors`)
   names the file and the key.  No OpenCL work.
2. :mod:`~brdfgen.scene.plan` — :func:`plan_bake`: content hashes, bake / copy / skip and
   why, the model LUTs the tables share, the disk space.  No kernel work.
3. :mod:`~brdfgen.scene.jobs` — the device identity, the model LUTs computed once per run,
   a table's spec checked on the device and its :class:`brdfgen.tables.TableBake`, a
   LUT's bake: what the bake, verify and cluster stages share.
4. :mod:`~brdfgen.scene.bake` — :func:`bake_scene`: runs the plan here or over a Dask
   cluster (:mod:`~brdfgen.scene.distributed`), copies identical outputs, rewrites the
   manifest atomically after every completed output.
5. :mod:`~brdfgen.scene.verify` — :func:`verify_manifest` (``brdfgen verify``): re-reads
   or re-bakes what a manifest lists and compares it: exact where device and precision
   promise bit-identical output, within the entry's tolerance otherwise.

Each stage imports only the ones above it (tests/test_architecture.py keeps it so).
"""

from ..tables.fingerprint import fingerprint_file
from .bake import BakeReport, bake_scene, copy_output
from .errors import SceneError
from .jobs import ModelLuts, bake_lut_dataset, device_identity, verified_spec
from .load import LUT_FORMATS, LUT_KEYS, SCENE_KEYS, TABLE_KEYS, TOLERANCE_KEYS, Scene, \
    default_manifest_path, load_scene, plan_outputs, read_scene
from .outputs import KINDS, PRECISIONS, LutOutput, TableOutput, code_identity, \
    content_hash, content_parts
from .plan import Plan, Step, format_plan, plan_bake
from .verify import VerifyResult, output_from_recipe, verify_manifest

__all__ = ["SceneError", "Scene", "TableOutput", "LutOutput", "Step", "Plan", "read_scene",
           "bake_lut_dataset", "copy_output", "fingerprint_file", "verified_spec",
           "load_scene", "plan_outputs", "plan_bake", "format_plan", "bake_scene",
           "content_parts", "verify_manifest", "VerifyResult", "default_manifest_path",
           "SCENE_KEYS", "TABLE_KEYS", "LUT_KEYS", "LUT_FORMATS", "BakeReport",
           "ModelLuts", "device_identity", "code_identity", "content_hash",
           "output_from_recipe", "KINDS", "PRECISIONS", "TOLERANCE_KEYS"]
