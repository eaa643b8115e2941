"""brdfgen bench perf compares like with like: the evaluations it times give the same
table, and its limit kernels measure something.  No timing is asserted."""

import numpy as np
import pytest

from brdfgen import Material
from brdfgen.bench import perf
from brdfgen.errors import InputError
from brdfgen.model import TABLE_LOBE_CACHE_NODES
from brdfgen.options import PAPER_DEFAULTS
from brdfgen.tables import table_spec
from brdfgen.tables.kernel import TableKernel


@pytest.fixture(scope="module")
def stack():
    return Material.from_toml("examples/scene.toml", "double_coated_brushed_gold")


def test01_timed_evaluations_hold_the_same_cells(runtime, stack):
    """Row kernel, per-cell lobe cache and per-cell recursion on the benchmark's stack
    under the old defaults (PAPER_DEFAULTS, the row kernel's model): the same cells to
    float32 rounding (the cache within its interpolation bound)."""
    spec = table_spec(stack, (6, 8, 6, 10), options=PAPER_DEFAULTS, verify=False)
    n = spec.n_cells
    kw = dict(cells=n, options=PAPER_DEFAULTS)
    _, rows = perf.kernel_only_rate(stack, spec, runtime, TABLE_LOBE_CACHE_NODES,
                                    evaluation="rows", **kw)
    _, cached = perf.kernel_only_rate(stack, spec, runtime, TABLE_LOBE_CACHE_NODES,
                                      evaluation="cells", **kw)
    _, exact = perf.kernel_only_rate(stack, spec, runtime, 0, evaluation="cells", **kw)
    np.testing.assert_array_equal(rows < 0, exact < 0)
    ok = exact >= 0
    scale = np.maximum(np.abs(exact[ok]), 1e-2)
    assert np.max(np.abs(rows[ok] - exact[ok]) / scale) < 1e-3
    assert np.max(np.abs(cached[ok] - exact[ok]) / scale) < 1e-2


def test02_limits_and_flop_model(runtime):
    lim = perf.device_limits(runtime)
    assert lim["simd_gflops"] > 0 and lim["scalar_gflops"] > 0 and lim["write_gbs"] > 0
    assert perf.flop_per_cell(3, "rows") < perf.flop_per_cell(3, "cells")


def test03_row_evaluation_refused_where_it_does_not_apply(runtime, stack):
    view = __import__("brdfgen").ModelOptions(lobes="statistical", s_mode="angular",
                                               cosine="view")
    spec = table_spec(stack, (4, 6, 4, 6), options=view, verify=False)
    with pytest.raises(InputError, match="^evaluation: rows needs"):
        TableKernel(runtime, stack, spec, view, "float32", lobe_cache_nodes=4096,
                    evaluation="rows")
    with pytest.raises(InputError, match="^evaluation: 'fast' is not one of"):
        TableKernel(runtime, stack, spec, view, "float32", evaluation="fast")
