"""OpenCL plumbing: kernel location, builds, caches, device choice, capability errors."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from brdfgen.cl import get_runtime, kernels_dir
from brdfgen.cl.runtime import Runtime
from brdfgen.errors import BuildError, DeviceError, InputError


def test01_kernels_dir_has_headers():
    d = kernels_dir()
    for name in ("brdfgen_real.h", "frame.h", "fresnel.h", "microfacet_ggx.h",
                 "microfacet_interface.h", "eval_brdf.cl"):
        assert (d / name).is_file(), name


def test02_build_failure_shows_options_and_log(runtime):
    with pytest.raises(BuildError) as exc:
        runtime.build_source('#include "brdfgen_real.h"\n__kernel void k() { undeclared_x = 1; }',
                             "float32", label="broken.cl")
    msg = str(exc.value)
    assert "broken.cl" in msg and "-DBRDFGEN_DOUBLE=0" in msg and "-I" in msg
    assert "undeclared" in msg


def test03_kernels_are_retrieved_once(runtime):
    a = runtime.kernel("eval_pairs.cl", "eval_interface_pairs_conductor", "float32")
    assert runtime.kernel("eval_pairs.cl", "eval_interface_pairs_conductor", "float32") is a
    assert runtime.kernel("eval_pairs.cl", "eval_interface_pairs_conductor", "float64") is not a


def test04_float64_needs_cl_khr_fp64(runtime, monkeypatch):
    monkeypatch.setattr(Runtime, "has_fp64", property(lambda self: False))
    with pytest.raises(DeviceError, match="cl_khr_fp64"):
        runtime.check_precision("float64")
    runtime.check_precision("float32")


def test05_device_choice():
    assert get_runtime("0:0").device is not None
    assert get_runtime("portable").device is not None
    with pytest.raises(InputError, match="device: 'no-such-gpu' matches no OpenCL device"):
        get_runtime("no-such-gpu")


SNIPPET = """
import numpy as np, brdfgen
m = brdfgen.Material.from_dict({"layers": [{"type": "dielectric", "ior": 1.5, "alpha": 0.3}]})
print(brdfgen.evaluate(m, [0, 0, 1.0], [0, 0, 1.0], precision="float32")[0])
"""


def _run(env):
    return subprocess.run([sys.executable, "-c", SNIPPET], env=env, capture_output=True,
                          text=True, timeout=300)


def _compiled(cache: Path):
    return sorted(p.relative_to(cache) for p in cache.rglob("*") if p.is_file()
                  and (p.name == "program.bc" or p.suffix == ".so"))


def test06_warm_start_does_not_recompile(tmp_path):
    """PoCL's cache: a second process finds every program and kernel binary already built."""
    env = dict(os.environ, POCL_CACHE_DIR=str(tmp_path), POCL_KERNEL_CACHE="1")
    env.pop("PYOPENCL_CTX", None)
    first = _run(env)
    assert first.returncode == 0, first.stderr
    built = _compiled(tmp_path)
    assert any(p.name == "program.bc" for p in built)
    second = _run(env)
    assert second.returncode == 0, second.stderr
    assert _compiled(tmp_path) == built
    assert first.stdout == second.stdout


def test07_pyopencl_ctx_is_respected():
    env = dict(os.environ, PYOPENCL_CTX="0:0")
    env.pop("BRDFGEN_DEVICE", None)
    r = subprocess.run([sys.executable, "-c",
                        "from brdfgen.cl import get_runtime; print(get_runtime().name)"],
                       env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "Portable Computing Language" in r.stdout
