"""Scene files (docs/design.md §5-7): the whole scene validated before any work, a
dependency graph of what to bake, selective and resumable baking, and the CI manifest.

A scene is a TOML file of ``[materials.NAME]`` tables and ``[[outputs]]`` entries::

    [[outputs]]
    material = "brushed_gold"        # a [materials.NAME] of the same file
    kind = "table"
    format = "merl4d"                # merl (isotropic, MERL's fixed layout) | merl4d | exr | npy | rgl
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

A renderer's tabulated BSDF (Mitsuba 3 / pbrt-v4 ``measured``) is a table entry with
``format = "rgl"`` and its own keys (brdfgen.io.rgl, docs/formats.md)::

    [[outputs]]
    material = "brushed_gold"
    kind = "table"
    format = "rgl"
    path = "out/gold.bsdf"
    resolution = [24, 24, 80]        # optional: theta_i, phi_i slices, grid (isotropic: [theta_i, grid])
    spectral = false                 # optional: spectra + wavelengths (spectral renderers)
    wavelength_step = 5              # optional: 5 | 10 | 20 nm (spectral form)
    ndf = "auto"                     # optional: auto | model | retro | lobes
    reduction = 2                    # optional: 1 (full φ range, pbrt-v4) | 2
    precision = "float64"            # optional: of the evaluation (the file is float32)
    options = { energy = "fgd" }     # optional ModelOptions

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
   :class:`TableOutput` / :class:`RGLOutput` / :class:`LutOutput`
   (:mod:`~brdfgen.scene.outputs`), each table request checked and sized once;
   :class:`SceneError` (:mod:`~brdfgen.scene.errors`) names the file and the key.  No
   OpenCL work.
2. :mod:`~brdfgen.scene.plan` — :func:`plan_bake`: content hashes, bake / copy / skip and
   why, the model LUTs the tables share, the disk space.  No kernel work.
3. :mod:`~brdfgen.scene.jobs` — the device identity, the model LUTs computed once per run,
   a table's spec checked on the device and its :class:`brdfgen.tables.TableBake`, a
   LUT's bake: what the bake, verify and cluster stages share.
4. :mod:`~brdfgen.scene.bake` — :func:`bake_scene`: runs the plan here or over a Dask
   cluster (:mod:`~brdfgen.scene.distributed`), copies identical outputs, journals each
   completed output's manifest entry before its file is renamed into place
   (:mod:`~brdfgen.scene.record`) and writes the manifest once at the end.
5. :mod:`~brdfgen.scene.verify` — :func:`verify_manifest` (``brdfgen verify``): re-reads
   or re-bakes what a manifest lists and compares it: exact where device and precision
   promise bit-identical output, within the entry's tolerance otherwise.

Each stage imports only the ones above it (tests/test_architecture.py keeps it so).
"""

from ..tables.fingerprint import fingerprint_file
from .bake import BakeReport, bake_scene, copy_output, orphans, remove_orphans
from .errors import SceneError, WriteError
from .jobs import ModelLuts, bake_lut_dataset, device_identity, verified_spec
from .load import LUT_FORMATS, LUT_KEYS, RGL_KEYS, SCENE_KEYS, TABLE_KEYS, TOLERANCE_KEYS, \
    Scene, default_manifest_path, load_scene, lock_path, plan_outputs, read_scene
from .outputs import KINDS, PRECISIONS, LutOutput, RGLOutput, TableOutput, code_identity, \
    content_hash, content_parts
from .plan import Plan, Step, calibration_seconds, estimated_seconds, format_plan, plan_bake
from .record import read_manifest
from .verify import VerifyResult, output_from_recipe, verify_manifest

__all__ = ["SceneError", "Scene", "TableOutput", "RGLOutput", "LutOutput", "RGL_KEYS",
           "Step", "Plan", "read_scene",
           "bake_lut_dataset", "copy_output", "fingerprint_file", "verified_spec",
           "load_scene", "plan_outputs", "plan_bake", "format_plan", "bake_scene",
           "content_parts", "verify_manifest", "VerifyResult", "default_manifest_path",
           "SCENE_KEYS", "TABLE_KEYS", "LUT_KEYS", "LUT_FORMATS", "BakeReport",
           "ModelLuts", "device_identity", "code_identity", "content_hash",
           "output_from_recipe", "KINDS", "PRECISIONS", "TOLERANCE_KEYS", "WriteError",
           "orphans", "remove_orphans", "lock_path", "read_manifest", "estimated_seconds",
           "calibration_seconds"]
