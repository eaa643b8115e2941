"""brdfgen.evaluate: back-ends agree, broadcasting, input validation, limits."""

import numpy as np
import pytest

import brdfgen
from brdfgen.conventions import direction_to_spherical, spherical_to_direction
from brdfgen.errors import InputError
from conftest import random_directions

GOLD = {"layers": [{"type": "conductor", "ior": "Au", "alpha": [0.3, 0.1], "rotation_deg": 30}]}
GLASS = {"layers": [{"type": "dielectric", "ior": 1.5, "alpha": 0.2}]}


@pytest.mark.parametrize("d", [GOLD, GLASS])
def test01_opencl_matches_numpy(d, precision, rng):
    m = brdfgen.Material.from_dict(d)
    wi, wo = random_directions(rng, 30000), random_directions(rng, 30000)
    a = brdfgen.evaluate(m, wi, wo, backend="numpy")
    b = brdfgen.evaluate(m, wi, wo, precision=precision)
    assert b.dtype == np.dtype(precision) and a.shape == (30000, 3)
    scale = np.maximum(np.abs(a), 1e-2)
    assert np.max(np.abs(a - b) / scale) < (2e-3 if precision == "float32" else 1e-9)


def test02_broadcasting(runtime):
    m = brdfgen.Material.from_dict(GOLD)
    wi = spherical_to_direction(np.radians([10.0, 40.0]), 0.0)[:, None, :]   # (2, 1, 3)
    wo = spherical_to_direction(np.radians(np.linspace(0, 80, 5)), np.pi)   # (5, 3)
    f = brdfgen.evaluate(m, wi, wo)
    assert f.shape == (2, 5, 3)
    assert np.allclose(f[1, 2], brdfgen.evaluate(m, wi[1, 0], wo[2]))
    assert brdfgen.evaluate(m, wi[0, 0], wo[0]).shape == (3,)


def test03_below_horizon_is_zero():
    m = brdfgen.Material.from_dict(GOLD)
    f = brdfgen.evaluate(m, [0.0, 0.6, -0.8], [0.0, 0.0, 1.0], backend="numpy")
    assert np.all(f == 0)


@pytest.mark.parametrize("kwargs,param", [
    (dict(wi=[0.0, 0.0, 2.0]), "wi"),
    (dict(wi=[0.0, 1.0]), "wi"),
    (dict(wo=[np.nan, 0.0, 1.0]), "wo"),
    (dict(wo=np.zeros((4, 3)) + [0, 0, 1], wi=np.zeros((3, 3)) + [0, 0, 1]), "wo"),
    (dict(backend="cuda"), "backend"),
    (dict(precision="float16"), "precision"),
    (dict(material=42), "material"),
])
def test04_bad_input(kwargs, param):
    args = dict(material=brdfgen.Material.from_dict(GOLD), wi=[0.0, 0.0, 1.0],
                wo=[0.0, 0.0, 1.0])
    args.update(kwargs)
    with pytest.raises(InputError) as exc:
        brdfgen.evaluate(**args)
    assert exc.value.parameter == param


def test05_spherical_round_trip(rng):
    w = random_directions(rng, 1000)
    t, p = direction_to_spherical(w)
    assert np.allclose(spherical_to_direction(t, p), w, atol=1e-12)
    assert np.all((p >= 0) & (p < 2 * np.pi))


def test06_rotation_symmetry():
    """Rotating the layer by φ equals rotating both directions by −φ about z."""
    rng = np.random.default_rng(3)
    wi, wo = random_directions(rng, 2000, 0), random_directions(rng, 2000, 0)
    phi = np.radians(37.0)
    rot = lambda w, a: np.stack([np.cos(a) * w[:, 0] - np.sin(a) * w[:, 1],  # noqa: E731
                                 np.sin(a) * w[:, 0] + np.cos(a) * w[:, 1], w[:, 2]], -1)
    d0 = {"layers": [dict(GOLD["layers"][0], rotation_deg=0.0)]}
    d1 = {"layers": [dict(GOLD["layers"][0], rotation_deg=37.0)]}
    a = brdfgen.evaluate(d1, wi, wo, backend="numpy")
    b = brdfgen.evaluate(d0, rot(wi, -phi), rot(wo, -phi), backend="numpy")
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
