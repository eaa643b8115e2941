"""kernels/table_rows.h (the row evaluation of Rusinkiewicz tables) against its twin
brdfgen/reference/table_rows.py, and the twin against the per-cell model it restructures."""

import math

import numpy as np
import pytest

import brdfgen
from brdfgen import Material
from brdfgen.cl.device_call import call_device
from brdfgen.lut import model_luts
from brdfgen.options import PAPER_DEFAULTS, ModelOptions
from brdfgen.reference import table_rows as tr
from brdfgen.reference.layer_layout import layer_eta, layer_k
from brdfgen.reference.layered import layered_brdf, layered_lobe_records
from brdfgen.reference.microfacet_interface import interface_fresnel_rgb, \
    interface_reflection_rgb
from brdfgen.reference.statistical_cap import row_statistical_cap
from brdfgen.reference.table_param import half_diff_cs_to_directions, table_value
from brdfgen.statistical_cap import material_statistical_cap
from brdfgen.tables import table_spec
from brdfgen.tables.kernel import TableKernel, table_evaluation

SINGLE = Material.from_dict({"layers": [
    {"type": "conductor", "ior": "Au", "alpha": [0.3, 0.07], "rotation_deg": 35}]}, "gold")
COATED = Material.from_dict({"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.08, 0.03], "rotation_deg": -20},
    {"type": "medium", "thickness": 0.4, "sigma_a": [0.3, 0.6, 1.2]},
    {"type": "dielectric", "ior": 1.8, "alpha": 0.15},
    {"type": "conductor", "ior": "Cu", "alpha": [0.4, 0.1], "rotation_deg": 50}]}, "coated")
ISO_COATED = Material.from_dict({"layers": [
    {"type": "dielectric", "ior": 1.45, "alpha": 0.05},
    {"type": "conductor", "ior": "Au", "alpha": 0.3}]}, "iso_coated")


def _row_angles(rng, n):
    th = rng.uniform(0, math.pi / 2, n)
    td = rng.uniform(0, math.pi / 2, n)
    ph = rng.uniform(0, 2 * math.pi, n)
    return np.cos(th), np.sin(th), np.cos(ph), np.sin(ph), np.cos(td), np.sin(td)


def twin_row(material, options, ct, st, cp, sp, cd, sd, cos_pd, sin_pd):
    """One row through the twin, as the kernel bake_table_rows assembles it: the lobe
    records at μ0 = cos θd and the top Fresnel (its side tables), row_sum_lobes times
    row_statistical_cap (the statistical lobes' energy cap table), row_add_top_lobe."""
    p = material.pack()
    f = tr.row_clear(len(cos_pd))
    angles = (ct, st, cp, sp, cd, sd, cos_pd, sin_pd)
    if options.runs_recursion(material):
        luts = model_luts(options, material)
        node = layered_lobe_records(p, np.array([cd]), options.bits(), luts.get("fgd"),
                                    luts.get("tir"))[0]
        f = tr.row_sum_lobes(options.bits(), node, *angles, f)
        f = row_statistical_cap(material_statistical_cap(material, options), *angles, f)
    if options.exact_top:
        top_fresnel = interface_fresnel_rgb(cd, layer_eta(p[0]), layer_k(p[0]))
        f = tr.row_add_top_lobe(p, top_fresnel, *angles, f)
    return tr.row_finish(ct, st, cd, sd, cos_pd, f)


def test01_row_half_vector_kernel_matches_twin(runtime, precision, rng):
    ct, st, cp, sp, _, _ = _row_angles(rng, 5000)
    out = call_device(runtime, ["table_rows.h"], "h = row_half_vector(ct, st, cp, sp);",
                      dict(ct=ct, st=st, cp=cp, sp=sp), {"h": "real3"}, precision)
    np.testing.assert_allclose(out["h"], tr.row_half_vector(ct, st, cp, sp),
                               atol=1e-6 if precision == "float32" else 1e-15)


@pytest.mark.parametrize("material", [SINGLE, COATED, ISO_COATED], ids=lambda m: m.name)
def test02_twin_row_is_the_per_cell_model(material, rng):
    """The row decomposition (D and Fresnel per row, lobes at μ0 = cos θd, G2 per cell)
    gives what the per-cell twin gives at the row's direction pairs, half-vector options."""
    options = PAPER_DEFAULTS
    n = 64
    pd = (np.arange(n) + 0.5) / n * 2 * math.pi
    cos_pd, sin_pd = np.cos(pd), np.sin(pd)
    luts = model_luts(options, material)
    for ct, st, cp, sp, cd, sd in zip(*_row_angles(rng, 12)):
        wi, wo = half_diff_cs_to_directions(ct, st, cp, sp, cd, sd, cos_pd, sin_pd)
        if len(material.layers) == 1:
            p = material.pack()[0]
            want = interface_reflection_rgb(wi, wo, p[7], p[8], p[9], p[10], p[1:4], p[4:7])
        else:
            want = layered_brdf(wi, wo, material.pack(), len(material.layers),
                                luts.get("fgd"), luts.get("tir"), options.bits(),
                                material_statistical_cap(material, options))
        want = table_value(want, wi, wo).T
        got = twin_row(material, options, ct, st, cp, sp, cd, sd, cos_pd, sin_pd)
        np.testing.assert_array_equal(got < 0, want < 0)
        np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-13)


@pytest.mark.parametrize("options", [PAPER_DEFAULTS, ModelOptions(lobes="statistical",
                                                                  s_mode="angular",
                                                                  exact_top=False)],
                         ids=["exact-top", "statistical-top"])
@pytest.mark.parametrize("material", [SINGLE, COATED, ISO_COATED], ids=lambda m: m.name)
def test03_kernel_rows_match_the_twin(runtime, precision, material, options):
    """bake_table_rows over a whole table (every row, chunks not on row boundaries)
    against the twin's rows."""
    import pyopencl as cl
    from brdfgen.tables.bake import enqueue_chunk
    res = (6, 5, 7) if material.is_isotropic else (6, 5, 4, 9)
    spec = table_spec(material, res, verify=False)
    assert table_evaluation(material, spec, options, 4096) == "rows"
    tk = TableKernel(runtime, material, spec, options, precision, lobe_cache_nodes=4096)
    n0, n1, n2, n3 = (int(x) for x in spec.logical_sizes())
    dtype = np.dtype(precision)
    got = np.empty((spec.n_cells, 3))
    step = 2 * n3 + 5                      # chunks that start and end mid-row
    for start in range(0, spec.n_cells, step):
        n = min(step, spec.n_cells - start)
        dev = [cl.Buffer(runtime.context, cl.mem_flags.WRITE_ONLY,
                         tk.capacity(n) * dtype.itemsize) for _ in range(3)]
        host = [np.empty(n, dtype) for _ in range(3)]
        cl.wait_for_events(enqueue_chunk(tk, start, n, dev, host, dtype))
        got[start:start + n] = np.stack(host, -1)
    got = got.reshape(n0, n1, n2, n3, 3)
    t = spec.trig()
    o1, o2, o3 = 2 * n0, 2 * (n0 + n1), 2 * (n0 + n1 + n2)
    cos_pd, sin_pd = t[o3:o3 + n3], t[o3 + n3:o3 + 2 * n3]
    rtol = 2e-5 if precision == "float32" else 1e-12
    for i0 in range(n0):
        for i1 in range(n1):
            for i2 in range(n2):
                want = twin_row(material, options, t[i0], t[n0 + i0], t[o1 + i1],
                                t[o1 + n1 + i1], t[o2 + i2], t[o2 + n2 + i2], cos_pd, sin_pd)
                np.testing.assert_allclose(got[i0, i1, i2].T, want, rtol=rtol, atol=1e-10)


def test04_row_finish_marks_and_cleans(rng):
    """The twin's row_finish is table_value: −1 below the horizon, non-finite → 0."""
    n = 50
    pd = rng.uniform(0, 2 * math.pi, n)
    ct, st, cd, sd = math.cos(1.2), math.sin(1.2), math.cos(1.0), math.sin(1.0)
    cp, sp = math.cos(0.4), math.sin(0.4)
    f = rng.uniform(0, 2, (3, n))
    f[0, 3], f[1, 5], f[2, 7] = np.inf, np.nan, -np.inf
    wi, wo = half_diff_cs_to_directions(ct, st, cp, sp, cd, sd, np.cos(pd), np.sin(pd))
    got = tr.row_finish(ct, st, cd, sd, np.cos(pd), f)
    np.testing.assert_array_equal(got, table_value(f.T, wi, wo).T)
    assert 0 < (got[0] < 0).mean() < 1          # θh + θd > 90°: some cells below


def test05_row_tables_equal_direct_evaluation(tmp_path):
    """End to end: a baked row-evaluated table holds brdfgen.evaluate's values."""
    from brdfgen.io import read
    from brdfgen.reference.table_param import table_cell_directions
    from brdfgen.tables import bake_table
    spec = table_spec(COATED, (5, 6, 5, 8), options=PAPER_DEFAULTS)
    bake_table(COATED, spec, tmp_path / "t.brdf4d", "merl4d", precision="float64",
               progress=False, options=PAPER_DEFAULTS)
    ds = read(tmp_path / "t.brdf4d")
    assert ds.meta["evaluation"] == "rows"
    cells = np.arange(spec.n_cells)
    wi, wo = table_cell_directions(cells, spec.param_code, *spec.logical_sizes(), spec.trig())
    above = (wi[:, 2] > 0) & (wo[:, 2] > 0)
    f = np.zeros((spec.n_cells, 3))
    f[above] = brdfgen.evaluate(COATED, wi[above], wo[above], backend="numpy",
                                options=PAPER_DEFAULTS)
    want = table_value(f, wi, wo).reshape(ds.data.shape)
    np.testing.assert_allclose(ds.data, want, rtol=1e-11, atol=1e-13)


def test06_per_theta_d_side_tables_match_the_twins(runtime):
    """The records (layered_lobe_records_at) and top Fresnel (interface_fresnel_at) the
    row kernel reads, at the table's cos θd samples, against their twins."""
    import pyopencl as cl
    from brdfgen.material import MAX_INTERFACES
    from brdfgen.reference.lobe_cache import LOBE_RECORD
    options = PAPER_DEFAULTS
    spec = table_spec(COATED, (4, 5, 9, 6), verify=False)
    tk = TableKernel(runtime, COATED, spec, options, "float64", lobe_cache_nodes=4096)
    n0, n1, n2, _ = (int(x) for x in spec.logical_sizes())
    cos_td = np.abs(spec.trig()[2 * (n0 + n1):2 * (n0 + n1) + n2])
    fresnel, records = tk.top_fresnel, tk.row_lobes
    got_f = np.empty((n2, 3))
    got_r = np.empty((n2, MAX_INTERFACES, LOBE_RECORD))
    cl.enqueue_copy(runtime.queue, got_f, fresnel)
    cl.enqueue_copy(runtime.queue, got_r, records)
    p = COATED.pack()
    np.testing.assert_allclose(got_f, interface_fresnel_rgb(cos_td, p[0, 1:4], p[0, 4:7]),
                               rtol=1e-12)
    luts = model_luts(options, COATED)
    want = layered_lobe_records(p, cos_td, options.bits(), luts.get("fgd"), luts.get("tir"))
    np.testing.assert_allclose(got_r, want, rtol=1e-10, atol=1e-13)
