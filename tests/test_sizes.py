"""Sizes checked before memory or disk is committed (issue 15): table resolutions and LUT
resolutions × samples in exact integer arithmetic against stated limits, with InputError
naming the parameter; the spec objects expose exact cell and byte counts and an
estimated bake time (brdfgen/estimate.py)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from brdfgen import Material
from brdfgen.cli import main
from brdfgen.errors import InputError
from brdfgen.io import Axis
from brdfgen.lut.bake import resolve
from brdfgen.lut.catalog import AVG_MU_NODES
from brdfgen.options import ModelOptions
from brdfgen.tables import bake as tbake
from brdfgen.tables import table_spec
from brdfgen.tables.spec import TableSpec

from damaged_files import traced_peak

ANISO = Material.from_dict({"layers": [{"type": "conductor", "ior": "Au",
                                        "alpha": [0.4, 0.2]}]}, name="aniso")
COATED = Material.from_dict({"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": 0.1},
    {"type": "medium", "thickness": 0.3, "sigma_a": [0.2, 0.5, 1.0]},
    {"type": "conductor", "ior": "Au", "alpha": [0.35, 0.1], "rotation_deg": 30}]},
    name="coated")


def test01_table_resolutions_overflow_and_huge_axes_are_refused_before_allocation():
    cases = [([65536] * 4, "resolution", "18446744073709551616 cells"),
             ([65536, 65536, 1, 1], "resolution", "4294967296 cells"),
             ([400000000, 1, 1, 1], "resolution[0]", "400000000 samples"),
             ([2, 2, 2, 65537], "resolution[3]", "at most 65536")]
    for res, parameter, text in cases:
        exc, peak = traced_peak(lambda: table_spec(ANISO, res, verify=False))
        assert isinstance(exc, InputError), repr(exc)
        assert exc.parameter == parameter and text in str(exc), str(exc)
        assert peak < 1 << 20, peak          # nothing of the table's size was built
    spec = table_spec(ANISO, [65536, 2, 2, 2], verify=False)
    assert spec.n_cells == 65536 * 8 and type(spec.n_cells) is int


def test02_dry_run_refuses_an_overflowing_resolution(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text('[materials.a]\nlayers = [{ type = "conductor", ior = "Au", '
                     'alpha = [0.4, 0.2] }]\n[[outputs]]\nmaterial = "a"\nkind = "table"\n'
                     'format = "merl4d"\npath = "a.brdf4d"\n'
                     'resolution = [65536, 65536, 65536, 65536]\n')
    assert main(["bake", str(scene), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "outputs[0].resolution" in err and "18446744073709551616 cells" in err
    assert main(["bake", str(scene), "--no-progress"]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test03_check_bake_refuses_a_hand_built_spec_over_the_limits(tmp_path):
    axes = tuple(Axis.regular(n, 0.0, 1.0, 65536) for n in
                 ("theta_h", "phi_h", "theta_d", "phi_d"))
    spec = TableSpec("rusinkiewicz", axes)
    assert spec.n_cells == 1 << 64 and spec.nbytes("float32") == 12 << 64
    with pytest.raises(InputError, match=r"^resolution: .* 18446744073709551616 cells"):
        tbake.check_bake(ANISO, spec, "merl4d", ModelOptions(), "float32")
    with pytest.raises(InputError, match="18446744073709551616 cells"):
        tbake.bake_table(ANISO, spec, tmp_path / "x.brdf4d", "merl4d", progress=False)
    assert not any(tmp_path.iterdir())


def test04_table_estimates_are_exact_counts_and_a_rate_based_time():
    from brdfgen.estimate import BakeEstimate
    from brdfgen.tables.bake import estimate_table_bake
    spec = table_spec(ANISO, (90, 180, 90, 180), verify=False)
    est = spec.estimate("float32", "rows", 1)
    assert isinstance(est, BakeEstimate)
    assert est.cells == 90 * 180 * 90 * 180 and est.bytes == est.cells * 3 * 4
    assert spec.estimate("float64", "rows", 1).bytes == 2 * est.bytes
    slow = spec.estimate("float32", "recursion", 3)
    assert slow.seconds > spec.estimate("float32", "cells", 3).seconds > est.seconds > 0
    # estimate_table_bake picks the evaluation path bake_table takes
    assert "rows" in estimate_table_bake(ANISO, spec).basis
    assert "recursion" in estimate_table_bake(COATED, table_spec(COATED, (4, 8, 4, 8),
                                                                 verify=False),
                                              {"cosine": "view"}, lobe_cache_nodes=0).basis
    with pytest.raises(InputError, match="evaluation"):
        spec.estimate("float32", "magic")
    assert est.describe().startswith("262,440,000 cells, 2.9 GiB, about ")


def test05_lut_resolution_times_samples_is_limited_with_an_estimate():
    from brdfgen.lut.spec import LUT_RATES, MAX_NODES, RULE_PIECES
    with pytest.raises(InputError) as exc:
        resolve("dfg", [4096, 8192], 64)
    msg = str(exc.value)
    assert exc.value.parameter == "samples"
    nodes = 4096 * 8192 * RULE_PIECES * 64 ** 2
    assert f"needs {nodes} quadrature nodes" in msg and "(2^40)" in msg
    assert re.search(r"about [\d.]+ (h|days)", msg), msg
    big = resolve("dfg", [1024, 1024], 64)                 # just under the limit
    assert big.quadrature_nodes() == 1024 * 1024 * RULE_PIECES * 64 ** 2 <= MAX_NODES
    est = big.estimate()
    assert est.cells == 1 << 20 and est.bytes == (1 << 20) * 2 * 4 and est.work <= MAX_NODES
    seconds = LUT_RATES["fixed_seconds"] + est.work * LUT_RATES["seconds_per_node"]["dfg"]
    assert est.seconds == pytest.approx(seconds)
    avg = resolve("kulla_conty_avg")
    assert avg.quadrature_nodes() == avg.cells * AVG_MU_NODES * RULE_PIECES * avg.samples ** 2
    fgd = resolve("fgd")
    assert fgd.quadrature_nodes() > math.prod(fgd.resolution[:2]) * RULE_PIECES * 144


def test06_formatting():
    from brdfgen.estimate import format_bytes, format_seconds
    from brdfgen.tables.spec import MAX_CELLS
    assert format_bytes(512) == "512 B" and format_bytes(3 << 30) == "3.0 GiB"
    assert [format_seconds(s) for s in (0.25, 42, 600, 3 * 3600, 5 * 86400)] == \
        ["0.2 s", "42 s", "10.0 min", "3.0 h", "5.0 days"]
    assert np.isfinite(MAX_CELLS)

