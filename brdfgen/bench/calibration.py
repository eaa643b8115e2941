"""``brdfgen bench calibration``: what the calibrated model (docs/calibrated.md) costs on
this machine -- one isotropic and one anisotropic, rotated material calibrated at the
default settings, and a 32×64×32×64 anisotropic layered table with calibration end to end
beside the same table with the analytic model; the machine's load average before and
after, since other work on a shared machine changes every time."""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

WORKLOAD = "calibration"

#: An isotropic three-layer stack (coat | absorber | gold) and an anisotropic one with
#: rotated frames (the Monte Carlo benchmark's stack, brdfgen bench mc).
ISOTROPIC = {"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": 0.05},
    {"type": "medium", "thickness": 0.5, "sigma_a": [0.2, 0.5, 1.0]},
    {"type": "conductor", "ior": "Au", "alpha": 0.3}]}
ANISOTROPIC = {"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.1, 0.05], "rotation_deg": 20},
    {"type": "medium", "thickness": 0.5, "sigma_a": [0.2, 0.5, 1.0]},
    {"type": "conductor", "ior": "Au", "alpha": [0.3, 0.1], "rotation_deg": 45}]}
TABLE = (32, 64, 32, 64)


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def bench_calibration(samples: int | None = None, device=None, log=print) -> dict:
    """Wall seconds of the two calibrations (computed, no cache) and of the table bakes;
    samples: walks per node (None: the default settings')."""
    from ..calibrated import CalibrationSettings
    from ..calibrated.build import compute_calibration
    from ..material import Material
    from ..tables import bake_table, table_spec
    settings = CalibrationSettings() if samples is None else \
        CalibrationSettings(samples=samples)
    out = {"settings": settings.to_dict(), "load_before": _load()}
    cal = {}
    for name, d in (("isotropic", ISOTROPIC), ("anisotropic", ANISOTROPIC)):
        m = Material.from_dict(d, name=name)
        t0 = time.perf_counter()
        cal[name] = compute_calibration(m, settings, None, device, progress=False)
        out[f"{name}_seconds"] = time.perf_counter() - t0
        out[f"{name}_walks"] = cal[name].meta["walks"]
        out[f"{name}_parts"] = cal[name].meta["seconds"]
        log(f"{name}: {out[f'{name}_seconds']:.1f} s ({cal[name].meta['walks']:.3g} walks; "
            f"load {_load()})")
    m = Material.from_dict(ANISOTROPIC, name="anisotropic")
    with tempfile.TemporaryDirectory(prefix="brdfgen_bench_calibration_") as tmp:
        t0 = time.perf_counter()
        spec = table_spec(m, TABLE)
        bake_table(m, spec, Path(tmp) / "analytic.brdf4d", "merl4d", progress=False,
                   device=device)
        out["table_analytic_seconds"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        c = compute_calibration(m, settings, None, device, progress=False)
        spec = table_spec(m, TABLE, calibration=c)
        bake_table(m, spec, Path(tmp) / "calibrated.brdf4d", "merl4d", progress=False,
                   device=device, model="calibrated", calibration=c)
        out["table_calibrated_seconds"] = time.perf_counter() - t0
        out["table_cells"] = spec.n_cells
    out["load_after"] = _load()
    return out


def run(args) -> int:
    n = getattr(args, "n", None)
    from ..commands.bench import DEFAULT_N
    r = bench_calibration(None if n == DEFAULT_N else n, getattr(args, "device", None))
    print(f"calibration settings {r['settings']}")
    print(f"isotropic material:   {r['isotropic_seconds']:8.1f} s  (target ≤ 120 s)")
    print(f"anisotropic, rotated: {r['anisotropic_seconds']:8.1f} s  (target ≤ 600 s)")
    for name in ("isotropic", "anisotropic"):
        parts = ", ".join(f"{k} {v:.1f} s" for k, v in r[f"{name}_parts"].items())
        print(f"  {name} by stage: {parts}")
    print(f"{'×'.join(map(str, TABLE))} anisotropic table ({r['table_cells']} cells): analytic "
          f"{r['table_analytic_seconds']:.1f} s, calibrated end to end "
          f"{r['table_calibrated_seconds']:.1f} s (target ≤ 720 s)")
    print(f"load average (1, 5, 15 min) before: {r['load_before']}; after: {r['load_after']} "
          f"on {os.cpu_count()} CPUs")
    return 0
