"""kernels/energy_cap.h (an energy cap table's two bounds and the cap) against its twin
brdfgen/reference/energy_cap.py, on the refracted lobes' table (after their weight table)
and the statistical lobes' (brdfgen/statistical_cap.py), and the refracted lookups that
read it through the weight table (refracted.h refracted_cap_*)."""

import numpy as np
import pytest

from brdfgen.cl.device_call import call_device
from brdfgen.options import PAPER_DEFAULTS, ModelOptions
from brdfgen.reference import energy_cap as E
from brdfgen.reference import refracted as R
from brdfgen.reference.refracted import REFR_MS_SIZE
from brdfgen.reference.statistical_cap import STAT_CAP_THRESHOLD
from brdfgen.refracted import refracted_tables
from brdfgen.statistical_cap import material_statistical_cap
from conftest import random_directions
#: issue 13's stack (the statistical cap binds at grazing light) and an anisotropic,
#: rotated one (both bounds depend on the azimuth)
from test_statistical_cap import BRUSHED, ISSUE


def _table(which, material):
    """The energy_cap.h table of the refracted lobes (after their weight table) or of the
    statistical lobes (before their threshold) of ``material``."""
    if which == "refracted":
        return np.asarray(refracted_tables(material, ModelOptions())[1])[REFR_MS_SIZE:]
    return np.asarray(material_statistical_cap(material, PAPER_DEFAULTS))[:STAT_CAP_THRESHOLD]


@pytest.mark.parametrize("which", ["refracted", "statistical"])
@pytest.mark.parametrize("material", [ISSUE, BRUSHED], ids=lambda m: m.name)
def test01_lookups_match_twin(runtime, precision, which, material, rng):
    """energy_cap_top, energy_cap_lobes, energy_cap on the device against the twin, grazing
    directions and the normal included; the cap in [0, 1] and min(1, (1 − A_top) /
    A_lobes); invariant under a turn by π about the normal."""
    cap = _table(which, material)
    n = 400
    w = random_directions(rng, n)
    z = rng.uniform(0.0, 0.05, n // 4)
    w[: n // 4, 2] = z
    w[: n // 4, :2] *= (np.sqrt(1 - z * z) / np.linalg.norm(w[: n // 4, :2], axis=1))[:, None]
    w[0] = [0.0, 0.0, 1.0]
    out = call_device(runtime, ["energy_cap.h"],
                      "c = energy_cap(cap, w); t = energy_cap_top(cap, w);"
                      " d = energy_cap_lobes(cap, w);", {"w": w},
                      {"c": "real3", "t": "real3", "d": "real3"}, precision,
                      rows={"cap": np.broadcast_to(cap, (n, cap.size))})
    top, lobes, want = E.energy_cap_top(cap, w), E.energy_cap_lobes(cap, w), E.energy_cap(cap, w)
    tol = 2e-5 if precision == "float32" else 1e-13
    np.testing.assert_allclose(out["t"], top, rtol=tol, atol=tol)
    np.testing.assert_allclose(out["d"], lobes, rtol=tol, atol=tol)
    np.testing.assert_allclose(out["c"], want, rtol=tol, atol=tol)
    assert np.all(want >= 0) and np.all(want <= 1)
    np.testing.assert_allclose(want, np.where(lobes > np.maximum(1 - top, 0),
                                              np.maximum(1 - top, 0) / np.where(
                                                  lobes > 0, lobes, 1.0), 1.0), rtol=1e-13)
    np.testing.assert_allclose(E.energy_cap(cap, w * np.array([-1.0, -1.0, 1.0])), want,
                               rtol=1e-12)
    if which == "statistical" and material is ISSUE:
        assert want[: n // 4].min() < 0.6          # it binds at grazing light


def test02_refracted_lookups_read_the_table_after_the_weights(rng):
    """refracted.h's lookups are energy_cap.h's on the table after the weight table."""
    _, ms = refracted_tables(BRUSHED, ModelOptions())
    w = random_directions(rng, 500)
    cap = np.asarray(ms)[REFR_MS_SIZE:]
    np.testing.assert_array_equal(R.refracted_cap(ms, w), E.energy_cap(cap, w))
    np.testing.assert_array_equal(R.refracted_cap_top(ms, w), E.energy_cap_top(cap, w))
    np.testing.assert_array_equal(R.refracted_cap_deep(ms, w), E.energy_cap_lobes(cap, w))
