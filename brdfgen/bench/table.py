"""``brdfgen bench table``: dense 4D table baking — cells per second, total time and peak
memory of the streamed OpenCL float32 bake, the same cells through the NumPy path
(``brdfgen.evaluate(..., backend="numpy")`` on a subset, extrapolated) as a ratio, and the
off-grid lookup error of tables of several resolutions against direct evaluation.

The material is the first stack of examples/scene.toml with 3 interfaces (a coated
layered material), else brushed_gold; the report says which.  ``-n CELLS`` sizes the
table: 90×180×90×180 (262,440,000 cells, 3.1 GB) scaled evenly to about n cells; pass
``-n 262440000`` or more for the full table (minutes on 2 CPU cores).
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from . import random_hemisphere

WORKLOAD = "table"
FULL = (90, 180, 90, 180)
FULL_CELLS = math.prod(FULL)
#: Direction pairs for the off-grid error and cells for the NumPy subset.
ERROR_PAIRS = 1 << 15
NUMPY_CELLS = 1 << 16


def _scene_path() -> Path:
    return Path(__file__).resolve().parents[2] / "examples" / "scene.toml"


def pick_material():
    """(material, why): a 3-interface stack of the example scene, else brushed_gold."""
    import tomllib

    from ..material import Material
    path = _scene_path()
    if path.is_file():
        doc = tomllib.loads(path.read_text())
        mats = {name: Material.from_dict(d, name=name)
                for name, d in doc.get("materials", {}).items()}
        for name, m in mats.items():
            if len(m.interfaces) >= 3:
                return m, f"{name}: {len(m.interfaces)}-interface stack from {path.name}"
        for name, m in mats.items():
            # a coated stack of 3 layers (interface, medium, interface); anisotropic ones
            # first, since the benchmark table is 4D
            if len(m.layers) >= 3 and not m.is_isotropic:
                return m, (f"{name}: {len(m.layers)}-layer coated stack "
                           f"({len(m.interfaces)} interfaces) from {path.name}")
        if "brushed_gold" in mats:
            return mats["brushed_gold"], (f"brushed_gold from {path.name} (no 3-interface "
                                          "stack there yet)")
    m = Material.from_dict({"layers": [{"type": "conductor", "ior": "Au",
                                        "alpha": [0.35, 0.05]}]}, name="brushed_gold")
    return m, "brushed_gold (built in; examples/scene.toml not found)"


def scaled_resolution(n_cells: int, full=FULL) -> tuple:
    """``full`` scaled evenly on every axis to about n_cells cells (at least 4 a side)."""
    if n_cells >= math.prod(full):
        return tuple(full)
    s = (n_cells / math.prod(full)) ** 0.25
    return tuple(max(4, int(round(k * s))) for k in full)


def error_resolutions(res) -> list:
    """The full table's resolution halved 3, 2 and 1 times, plus the benchmark's own
    ``res`` (replacing a standard one within a factor 1.5 in cells), by cell count."""
    out = [tuple(res)]
    for k in (8, 4, 2):
        std = tuple(max(4, n // k) for n in FULL)
        ratio = math.prod(std) / math.prod(res)
        if not 1 / 1.5 < ratio < 1.5:
            out.append(std)
    return sorted(out, key=math.prod)


def _rss_reset() -> bool:
    # Linux >= 4.0: writing 5 resets the peak RSS (VmHWM) to the current RSS
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _status_kib(field: str) -> int | None:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except OSError:
        pass
    return None


def measured_bake(material, spec, path, device, chunk_bytes=None):
    """(BakeResult, peak RSS increase during the bake in bytes or None, peak RSS bytes)."""
    from ..tables.bake import DEFAULT_CHUNK_BYTES, bake_table
    reset = _rss_reset()
    before = _status_kib("VmRSS")
    r = bake_table(material, spec, path, "merl4d", precision="float32", device=device,
                   chunk_bytes=chunk_bytes or DEFAULT_CHUNK_BYTES, progress=True,
                   resume=False)
    peak = _status_kib("VmHWM")
    grow = (peak - before) * 1024 if reset and peak and before else None
    return r, grow, (peak or 0) * 1024


def numpy_rate(material, spec, device, table_data, rng):
    """Seconds per cell of brdfgen.evaluate(backend="numpy") on random cells of the spec,
    and the largest relative difference of the baked table from it there."""
    from ..evaluate import evaluate
    from ..reference.table_param import table_cell_directions, table_value
    m = min(NUMPY_CELLS, spec.n_cells)
    cells = rng.choice(spec.n_cells, m, replace=False)
    wi, wo = table_cell_directions(cells, spec.param_code, *spec.logical_sizes(), spec.trig())
    t0 = time.perf_counter()
    f = evaluate(material, wi, wo, backend="numpy")
    dt = time.perf_counter() - t0
    ref = table_value(f, wi, wo)
    # gather by multi-index: a memory-mapped table is never read whole
    got = np.asarray(table_data[np.unravel_index(cells, spec.shape)], np.float64)
    ok = ref[:, 0] >= 0
    err = float(np.max(np.abs(got[ok] - ref[ok]) / np.maximum(np.abs(ref[ok]), 1e-2)))
    return dt / m, err


def offgrid_pairs(rng, n):
    """Half uniform hemisphere pairs, half near the specular configuration."""
    from ..tables.spec import symmetry_test_pairs
    wi_u, wo_u = random_hemisphere(rng, n // 2), random_hemisphere(rng, n // 2)
    wi_s, wo_s = symmetry_test_pairs(rng, n - n // 2)
    return np.concatenate([wi_u, wi_s]), np.concatenate([wo_u, wo_s])


def _rel_rms(got, ref, weight=1.0):
    w = np.asarray(weight)[..., None] if np.ndim(weight) else weight
    return float(np.sqrt(np.mean((w * (got - ref)) ** 2)) / np.sqrt(np.mean((w * ref) ** 2)))


def offgrid_error(ds, material, wi, wo, ref):
    """Errors of table lookups against direct evaluation: relative RMS of f, relative RMS
    of f cos θi cos θo (what a renderer integrates: grazing pairs, where f itself is
    largest and the θd grid ends 1/2 cell short of 90°, weigh less), and the median and
    95th percentile of the per-pair relative error (pairs with f > 1e-3 of its maximum)."""
    from ..tables import sample_table
    got = sample_table(ds, wi, wo)
    rms = _rel_rms(got, ref)
    cos_rms = _rel_rms(got, ref, wi[:, 2] * wo[:, 2])
    lum = ref.mean(1)
    sel = lum > 1e-3 * lum.max()
    rel = np.abs(got - ref).mean(1)[sel] / lum[sel]
    return rms, cos_rms, float(np.median(rel)), float(np.percentile(rel, 95))


def run(args) -> int:
    from ..evaluate import evaluate
    from ..io import read
    from ..tables import table_spec
    device = getattr(args, "device", None)
    material, why = pick_material()
    res = scaled_resolution(int(args.n))
    spec = table_spec(material, res, device=device)
    rng = np.random.default_rng(2024)
    out_dir = Path(args.output) if getattr(args, "output", None) else None
    if out_dir:
        out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        tmp = Path(tmp)
        print(f"dense table bake, material {why}")
        print(f"table: {spec.describe()}, folds {list(spec.folds)}, {spec.n_cells} cells, "
              f"{spec.nbytes(np.float32) / 1e9:.3f} GB float32 RGB"
              + ("" if res == FULL else f"  (full 90x180x90x180 = {FULL_CELLS} cells: "
                                        f"-n {FULL_CELLS})"))
        r, grow, peak = measured_bake(material, spec, tmp / "bench.brdf4d", device)
        ds = read(tmp / "bench.brdf4d")
        print(f"device: {r.device}")
        print(f"opencl float32 streamed bake: {r.seconds:.2f} s, {r.cells_per_second:.4g} "
              f"cells/s, {r.chunks} chunks of {r.cells_per_chunk} cells; peak RSS "
              f"{peak / 2**20:.0f} MiB" + (f" (+{grow / 2**20:.0f} MiB during the bake)"
                                            if grow is not None else ""))
        per_cell, err = numpy_rate(material, spec, device, ds.data, rng)
        t_np = per_cell * spec.n_cells
        print(f"numpy path (brdfgen.evaluate backend=numpy, {min(NUMPY_CELLS, spec.n_cells)} "
              f"cells, extrapolated): {t_np:.1f} s, {1 / per_cell:.4g} cells/s; opencl bake "
              f"is {t_np / r.seconds:.1f}x faster; table vs numpy max rel err {err:.2e}")
        if err > 1e-2:
            print("  note: the baked cells differ from the NumPy model by more than the "
                  "float32 + lobe-cache budget (1e-2 relative, floored at 1e-2 1/sr)")
        del ds
        wi, wo = offgrid_pairs(rng, ERROR_PAIRS)
        ref = evaluate(material, wi, wo, precision="float64", device=device)
        print(f"off-grid lookup error ({ERROR_PAIRS} pairs: half uniform, half near "
              "specular; linear interpolation in warped coordinates, vs direct evaluation):")
        print(f"  {'resolution':>18s} {'cells':>11s} {'rel RMS f':>10s} "
              f"{'rel RMS f·cos·cos':>18s} {'median rel':>11s} {'p95 rel':>9s}")
        for k in error_resolutions(res):
            s = table_spec(material, k, device=device, verify=False)
            if k == res:
                path = tmp / "bench.brdf4d"
            else:
                path = tmp / f"err_{'x'.join(map(str, k))}.brdf4d"
                from ..tables import bake_table
                bake_table(material, s, path, "merl4d", device=device, progress=False,
                           resume=False)
            ds = read(path)
            rms, cos_rms, med, p95 = offgrid_error(ds, material, wi, wo, ref)
            print(f"  {'x'.join(map(str, k)):>18s} {s.n_cells:11d} {rms:10.3g} "
                  f"{cos_rms:18.3g} {med:11.3g} {p95:9.3g}")
            del ds
            if path.name.startswith("err_"):
                os.unlink(path)
    return 0
