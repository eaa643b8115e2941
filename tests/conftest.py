"""Shared fixtures: the OpenCL runtime (PoCL by default), seeded RNG, direction samplers."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")


def pytest_addoption(parser):
    parser.addoption("--no-opencl", action="store_true",
                     help="skip every test that needs an OpenCL device")


@pytest.fixture(scope="session")
def runtime(request):
    if request.config.getoption("--no-opencl"):
        pytest.skip("--no-opencl given")
    from brdfgen.cl import get_runtime
    return get_runtime()


@pytest.fixture(params=["float32", "float64"])
def precision(request, runtime):
    if request.param == "float64" and not runtime.has_fp64:
        pytest.skip("device has no cl_khr_fp64")
    return request.param


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def random_directions(rng, n, grazing_fraction=0.2, lower=False):
    """Unit vectors on the upper hemisphere (or whole sphere with ``lower``), with a share
    of them within 1e-4..1e-7 of the horizon and a few exactly at θ = 90°."""
    w = rng.normal(size=(n, 3))
    w /= np.linalg.norm(w, axis=1)[:, None]
    if not lower:
        w[:, 2] = np.abs(w[:, 2])
    m = int(n * grazing_fraction)
    if m:
        phi = rng.uniform(0, 2 * np.pi, m)
        z = 10.0 ** rng.uniform(-7, -1, m)
        z[: max(1, m // 20)] = 0.0
        s = np.sqrt(1 - z * z)
        sign = np.where(rng.random(m) < 0.5, -1.0, 1.0) if lower else 1.0
        w[:m] = np.stack([s * np.cos(phi), s * np.sin(phi), sign * z], -1)
    return w


def random_alphas(rng, n):
    """GGX α log-uniform in [1e-4, 1], with exact 1e-4 and 1 included."""
    a = 10.0 ** rng.uniform(-4, 0, n)
    a[:3] = [1e-4, 1.0, 1e-4]
    return a


def hemisphere_quadrature(alpha, n_u=400, n_phi=400):
    """Nodes (n_u, n_phi, 3) and weights dω on the upper hemisphere, θ warped by
    tan θ = α tan(πu/2) (Gauss-Legendre in u, midpoint in φ) so the nodes crowd where a
    GGX lobe of width α around the pole has its mass."""
    u, wu = np.polynomial.legendre.leggauss(n_u)
    u, wu = 0.5 * (u + 1), 0.5 * wu
    t = np.tan(0.5 * np.pi * u)
    theta = np.arctan(alpha * t)
    dtheta_du = alpha * 0.5 * np.pi * (1 + t * t) / (1 + (alpha * t) ** 2)
    phi = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    w = (wu * dtheta_du * np.sin(theta))[:, None] * np.full(n_phi, 2 * np.pi / n_phi)[None, :]
    dirs = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1)
    return dirs, w
