"""Dense BRDF tables (docs/design.md §3): specs and symmetries (:mod:`.spec`), the streamed
OpenCL baker (:mod:`.bake`: :func:`bake_table` and the :class:`TableBake` it runs, with
the per-format sinks of :mod:`.sinks` and the manifest fingerprint of :mod:`.fingerprint`)
and lookups at arbitrary direction pairs (:mod:`.sample`).  Scene files are
:mod:`brdfgen.scene`.

Typical use::

    from brdfgen import Material
    from brdfgen.tables import table_spec, bake_table, sample_table
    m = Material.from_toml("examples/scene.toml", "brushed_gold")
    spec = table_spec(m, (90, 180, 90, 180))            # Rusinkiewicz, folded by symmetry
    bake_table(m, spec, "out/gold.brdf4d", "merl4d")
    f = sample_table(brdfgen.io.read("out/gold.brdf4d"), wi, wo)
"""

from .bake import DEFAULT_CHUNK_BYTES, FORMATS, BakeResult, TableBake, bake_table, check_bake
from .sample import sample_table
from .spec import PARAMETERIZATIONS, SYMMETRIES, TableSpec, is_reciprocal, table_spec, \
    table_symmetries, verify_symmetries

__all__ = ["table_spec", "table_symmetries", "is_reciprocal", "verify_symmetries",
           "TableSpec", "bake_table", "check_bake", "BakeResult", "TableBake", "sample_table",
           "FORMATS", "PARAMETERIZATIONS", "SYMMETRIES", "DEFAULT_CHUNK_BYTES"]
