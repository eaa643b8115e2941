"""Scene files moved to :mod:`brdfgen.scene` (validation, dependency graph, selective
baking, manifest); these names are kept for code that imported them from here."""

from ..scene import LUT_KEYS, TABLE_KEYS, LutOutput, SceneError, TableOutput, load_scene, \
    plan_outputs, read_scene

__all__ = ["TableOutput", "LutOutput", "SceneError", "read_scene", "load_scene",
           "plan_outputs", "TABLE_KEYS", "LUT_KEYS"]
