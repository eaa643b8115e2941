"""Benchmarks that print ratios measured side by side in one run (never timed tests).

Each module of this package that defines ``WORKLOAD`` (a name) and ``run(args)`` is a
``brdfgen bench NAME`` workload; they are discovered automatically.
"""

from __future__ import annotations

import importlib
import pkgutil
import time

import numpy as np

__all__ = ["WORKLOADS", "random_hemisphere", "best_of"]


def random_hemisphere(rng, n):
    """n unit vectors uniformly distributed on the upper hemisphere."""
    w = rng.normal(size=(n, 3))
    w /= np.linalg.norm(w, axis=1)[:, None]
    w[:, 2] = np.abs(w[:, 2])
    return w


def best_of(fn, repeat):
    """Smallest wall time of ``repeat`` calls of fn(), seconds."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _discover():
    out = {}
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{__name__}.{info.name}")
        if hasattr(module, "WORKLOAD"):
            out[module.WORKLOAD] = module.run
    return out


class _Workloads(dict):
    """Lazily discovered name -> run(args) mapping (importing the modules is deferred)."""

    def _load(self):
        if not self:
            self.update(_discover())

    def __getitem__(self, k):
        self._load()
        return super().__getitem__(k)

    def __iter__(self):
        self._load()
        return super().__iter__()


WORKLOADS = _Workloads()
