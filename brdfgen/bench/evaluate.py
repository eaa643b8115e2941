"""``brdfgen bench evaluate``: the per-pair paths a user touches, against a renderer and
against the machine's limits (issue 14).

Each variant runs in its own process, the variants interleaved round by round (best of
the rounds is kept), so that a load spike on the shared machine hits all of them:

- brdfgen (this checkout) and, with ``--before DIR``, another brdfgen checkout (e.g. the
  previous release) on the same pairs through the public ``brdfgen.evaluate``;
- Mitsuba 3 (``llvm_ad_rgb``, ``roughconductor`` GGX with the same RGB η, k and α):
  NumPy in → ``bsdf.eval`` → NumPy out, and ``bsdf.eval`` alone on arrays already in
  Dr.Jit.  Optional: ``pip install mitsuba``; its LLVM back-end needs Debian's
  ``libllvm19`` and ``DRJIT_LIBLLVM_PATH`` pointing at the ``libLLVM.so.19.1`` it installs.
  Without it the row says so and the rest runs.

Workloads: one anisotropic conductor (α 0.3 × 0.08), 2²¹ random pairs, float32, end to end
(float64 NumPy (N, 3) in, NumPy (N, 3) out) and the kernel alone (planar float32 inputs
already on the device, as Mitsuba's arrays are in Dr.Jit), with the kernel's square roots
+ divisions against the measured bound (bench_limits.cl); the 3-interface stack
``double_coated_brushed_gold`` end to end against its float64 NumPy twin; peak memory of
the NumPy back-end; cold (empty PoCL kernel cache) and warm first ``evaluate`` in a new
process and a no-op ``brdfgen bake``.  The CPU model is read from the machine.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

WORKLOAD = "evaluate"

CONDUCTOR = {"layers": [{"type": "conductor", "ior": [0.18, 0.42, 1.37],
                         "k": [3.42, 2.35, 1.77], "alpha": [0.3, 0.08]}]}
#: Square roots + divisions per pair of eval_interface_pairs with a conductor
#: (microfacet_interface.h): half vector 1 + 1, D 3 divisions, G2/cos 2 + 1, conductor
#: Fresnel 2 + 2 per channel.
SQRT_DIV_PER_PAIR = 20
MITSUBA_HINT = ("pip install mitsuba; apt-get install libllvm19; "
                "export DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")

# One script per variant, run as `python -c`: it prints one JSON line.
_BRDFGEN = r'''
import json, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
import brdfgen
from brdfgen.material import Material
wi, wo = np.load(sys.argv[2]), np.load(sys.argv[3])
spec = json.loads(sys.argv[4]); repeat = int(sys.argv[5])
def best(fn):
    fn(); t = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter(); fn(); t = min(t, time.perf_counter() - t0)
    return t
m = Material.from_dict(spec["material"])
res = {"e2e": best(lambda: brdfgen.evaluate(m, wi, wo, precision="float32"))}
if spec.get("kernel"):
    import pyopencl as cl
    from brdfgen.cl.runtime import get_runtime
    rt = get_runtime(); q = rt.queue; mf = cl.mem_flags; f32 = np.float32
    n = len(wi)
    ins = [cl.Buffer(rt.context, mf.READ_ONLY | mf.COPY_HOST_PTR,
                     hostbuf=np.ascontiguousarray(a[:, j], f32)) for a in (wi, wo) for j in range(3)]
    p = m.pack()[0]
    try:      # this release: eval_pairs.cl, planar wi, wo, h, material as scalars, rows out
        k = rt.kernel("eval_pairs.cl", "eval_interface_pairs_conductor", "float32")
        h = wi + wo
        h /= np.linalg.norm(h, axis=1)[:, None]
        ins += [cl.Buffer(rt.context, mf.READ_ONLY | mf.COPY_HOST_PTR,
                          hostbuf=np.ascontiguousarray(h[:, j], f32)) for j in range(3)]
        out = cl.Buffer(rt.context, mf.WRITE_ONLY, 3 * n * 4)
        args = [f32(x) for x in (p[7], p[8], p[9], p[10], *p[1:7])] + [out, np.int32(n)]
    except Exception:   # earlier releases: eval_single_interface, packed layer, planar out
        k = rt.kernel("eval_brdf.cl", "eval_single_interface", "float32")
        layer = cl.Buffer(rt.context, mf.READ_ONLY | mf.COPY_HOST_PTR,
                          hostbuf=m.pack().astype(f32).ravel())
        args = [layer] + [cl.Buffer(rt.context, mf.WRITE_ONLY, n * 4) for _ in range(3)] \
            + [np.int32(n)]
    def run():
        k(q, (n,), None, *ins, *args); q.finish()
    res["kernel"] = best(run)
if spec.get("twin"):
    k = spec["twin"]
    res["twin"] = best(lambda: brdfgen.evaluate(m, wi[:k], wo[:k], backend="numpy")) \
        * len(wi) / k
print(json.dumps(res))
'''

_MITSUBA = r'''
import json, os, sys, time
import numpy as np
import mitsuba as mi
mi.set_variant("llvm_ad_rgb")
import drjit as dr
wi, wo = np.load(sys.argv[1]), np.load(sys.argv[2]); repeat = int(sys.argv[3])
eta, k, ax, ay = json.loads(sys.argv[4])
bsdf = mi.load_dict({"type": "roughconductor", "distribution": "ggx", "alpha_u": ax,
                     "alpha_v": ay, "eta": {"type": "rgb", "value": eta},
                     "k": {"type": "rgb", "value": k}, "sample_visible": False})
ctx = mi.BSDFContext()
def best(fn):
    fn(); t = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter(); fn(); t = min(t, time.perf_counter() - t0)
    return t
def e2e():
    si = dr.zeros(mi.SurfaceInteraction3f)
    si.wi = mi.Vector3f(wi[:, 0], wi[:, 1], wi[:, 2])
    v = bsdf.eval(ctx, si, mi.Vector3f(wo[:, 0], wo[:, 1], wo[:, 2]))
    return np.array(v).T.copy()                 # NumPy (N, 3) out, like brdfgen.evaluate
si = dr.zeros(mi.SurfaceInteraction3f)
si.wi = mi.Vector3f(wi[:, 0], wi[:, 1], wi[:, 2])
wo_d = mi.Vector3f(wo[:, 0], wo[:, 1], wo[:, 2])
dr.eval(si.wi, wo_d); dr.sync_thread()
def alone():
    v = bsdf.eval(ctx, si, wo_d); dr.eval(v); dr.sync_thread()
res = {"e2e": best(e2e), "kernel": best(alone)}
v = e2e()
np.save(sys.argv[5], v)
print(json.dumps(res))
'''

_FIRST_CALL = r'''
import time; t0 = time.perf_counter()
import sys; sys.path.insert(0, sys.argv[1])
import numpy as np, brdfgen
m = brdfgen.Material.from_dict({"layers": [{"type": "conductor", "ior": "Au", "alpha": [0.3, 0.08]}]})
w = np.array([[0.0, 0.6, 0.8]]); brdfgen.evaluate(m, w, w)
print(time.perf_counter() - t0)
'''

_NUMPY_MEMORY = r'''
import sys; sys.path.insert(0, sys.argv[1])
import numpy as np, brdfgen
def hwm():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"): return int(line.split()[1]) / 1024
n = int(sys.argv[2]); m = brdfgen.Material.from_toml(sys.argv[4], sys.argv[3])
rng = np.random.default_rng(5)
w = rng.normal(size=(n, 3)); w /= np.linalg.norm(w, axis=1)[:, None]; w[:, 2] = abs(w[:, 2])
brdfgen.evaluate(m, w[:8], w[:8], backend="numpy")
base = hwm(); brdfgen.evaluate(m, w, w[::-1], backend="numpy")
print(hwm() - base)
'''


def cpu_model() -> str:
    """The CPU's model name as the machine reports it."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _run(code: str, *args, env=None) -> str:
    r = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                       text=True, env=env)
    if r.returncode != 0:
        raise RuntimeError(r.stderr.strip().splitlines()[-1] if r.stderr.strip() else
                           f"exit {r.returncode}")
    return r.stdout.strip().splitlines()[-1]


def _mitsuba_env():
    env = dict(os.environ)
    if "DRJIT_LIBLLVM_PATH" not in env:
        for p in ("/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1", "/usr/lib/llvm-19/lib/libLLVM.so.1"):
            if Path(p).exists():
                env["DRJIT_LIBLLVM_PATH"] = p
                break
    return env


def _best(rows: list[dict]) -> dict:
    out = {}
    for r in rows:
        for k, v in r.items():
            out[k] = min(out.get(k, float("inf")), v)
    return out


def _first_call(root: Path, cold: bool) -> float:
    """Seconds of a new process's first ``evaluate``, best of 2 (cold: each in an empty
    PoCL kernel cache, so the kernels are compiled) or 3 (warm: the cache filled first)."""
    env = dict(os.environ)
    if not cold:
        _run(_FIRST_CALL, root, env=env)          # fill the cache
    best = float("inf")
    for _ in range(2 if cold else 3):
        with tempfile.TemporaryDirectory() as cache:
            if cold:
                env["POCL_CACHE_DIR"] = cache
            best = min(best, float(_run(_FIRST_CALL, root, env=env)))
    return best


def _noop_bake(root: Path, tmp: Path) -> float:
    import time
    folder = tmp / f"noop-{abs(hash(str(root)))}"     # its own outputs and manifest
    folder.mkdir(exist_ok=True)
    scene = folder / "scene.toml"
    scene.write_text('[materials.g]\nlayers = [{ type = "conductor", ior = "Au", alpha = 0.3 }]\n'
                     '[[outputs]]\nmaterial = "g"\nkind = "table"\nformat = "npy"\n'
                     'path = "out/g.npy"\nresolution = [4, 8, 4, 8]\n')
    cmd = [sys.executable, "-c", f"import sys; sys.path.insert(0, {str(root)!r}); "
           "from brdfgen.cli import main; sys.exit(main(sys.argv[1:]))", "bake", str(scene)]
    subprocess.run(cmd, capture_output=True, check=True)
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=True)
        best = min(best, time.perf_counter() - t0)
    return best


def run(args) -> int:
    from ..cl.runtime import get_runtime
    from . import random_hemisphere
    from .perf import device_limits
    here = Path(__file__).resolve().parents[2]
    before = Path(args.before).resolve() if getattr(args, "before", None) else None
    repeat = max(1, args.repeat)
    rounds = 3
    n = 1 << 21 if args.n == 1 << 20 else args.n
    rng = np.random.default_rng(14)
    wi, wo = random_hemisphere(rng, n), random_hemisphere(rng, n)
    rt = get_runtime(args.device)
    lines = [f"# brdfgen bench evaluate — {cpu_model()}, {os.cpu_count()} cores, "
             f"device {rt.name}; load average {os.getloadavg()[0]:.1f} at the start", ""]
    limits = device_limits(rt)
    bound = limits["sqrt_div_gops"] * 1e9 / SQRT_DIV_PER_PAIR
    m3spec = None
    from ..material import Material
    m3 = Material.from_toml(here / "examples" / "scene.toml", "double_coated_brushed_gold")
    m3spec = m3.to_dict() if hasattr(m3, "to_dict") else None
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        np.save(tmp / "wi.npy", wi)
        np.save(tmp / "wo.npy", wo)
        single = json.dumps({"material": CONDUCTOR, "kernel": True})
        layered = json.dumps({"material": m3spec, "twin": 1 << 13})
        trees = {"after": here} | ({"before": before} if before else {})
        res = {k: {"single": [], "layered": []} for k in trees}
        mi_rows, mi_err = [], None
        p = CONDUCTOR["layers"][0]
        for _ in range(rounds):
            for name, root in trees.items():
                for wl, spec in (("single", single), ("layered", layered)):
                    try:
                        res[name][wl].append(json.loads(_run(
                            _BRDFGEN, root, tmp / "wi.npy", tmp / "wo.npy", spec, repeat)))
                    except RuntimeError as exc:
                        res[name][wl].append({"error": str(exc)})
            if mi_err is None:
                try:
                    mi_rows.append(json.loads(_run(
                        _MITSUBA, tmp / "wi.npy", tmp / "wo.npy", repeat,
                        json.dumps([p["ior"], p["k"], *p["alpha"]]), tmp / "mi.npy",
                        env=_mitsuba_env())))
                except RuntimeError as exc:
                    mi_err = str(exc)
        best = {k: {wl: _best([r for r in v[wl] if "error" not in r]) for wl in v}
                for k, v in res.items()}
        mit = _best(mi_rows) if mi_rows else None
        lines += _single_lines(n, best, mit, mi_err, bound, limits, wi, wo, tmp)
        lines += _layered_lines(n, best)
        lines += _memory_lines(trees, here)
        lines += _startup_lines(trees, tmp)
    text = "\n".join(lines)
    print(text)
    if args.output:
        out = Path(args.output)
        out.mkdir(parents=True, exist_ok=True)
        (out / "evaluate.md").write_text(text + "\n")
    return 0


def _rate(n, t):
    return f"{n / t / 1e6:.1f} M/s" if t and np.isfinite(t) else "—"


def _single_lines(n, best, mit, mi_err, bound, limits, wi, wo, tmp):
    a = best["after"]["single"]
    lines = [f"## One anisotropic conductor (α 0.3 × 0.08), {n} random pairs, float32", "",
             "| variant | end to end (float64 NumPy in, NumPy out) | kernel alone |",
             "|---|---|---|",
             f"| brdfgen | {_rate(n, a.get('e2e'))} | {_rate(n, a.get('kernel'))} |"]
    if "before" in best:
        b = best["before"]["single"]
        lines.append(f"| brdfgen --before | {_rate(n, b.get('e2e'))} | "
                     f"{_rate(n, b.get('kernel'))} |")
    if mit:
        lines.append(f"| Mitsuba 3 llvm_ad_rgb roughconductor | {_rate(n, mit['e2e'])} | "
                     f"{_rate(n, mit['kernel'])} (bsdf.eval on Dr.Jit arrays) |")
    lines.append("")
    if mit:
        lines.append(f"- brdfgen / Mitsuba: end to end {mit['e2e'] / a['e2e']:.2f}× "
                     f"(target ≥ 1.0), kernel alone {mit['kernel'] / a['kernel']:.2f}× "
                     "(target ≥ 0.5)")
        from ..evaluate import evaluate
        from ..material import Material
        ours = evaluate(Material.from_dict(CONDUCTOR), wi[:65536], wo[:65536])
        theirs = np.load(tmp / "mi.npy")[:65536] / np.maximum(wo[:65536, 2:3], 1e-30)
        ok = ours > 1e-2
        lines.append(f"- same pairs, values: Mitsuba's f·cos θo / cos θo against brdfgen's "
                     f"median ratio {np.median(theirs[ok] / ours[ok]):.3f} (Mitsuba's G2 is "
                     "the separable G1·G1, brdfgen's the height-correlated one)")
    else:
        lines.append(f"- Mitsuba 3 row skipped ({mi_err}); to get it: {MITSUBA_HINT}")
    if "before" in best:
        b = best["before"]["single"]
        lines.append(f"- this checkout / --before: end to end {b['e2e'] / a['e2e']:.1f}×, "
                     f"kernel alone {b['kernel'] / a['kernel']:.1f}×")
    lines.append(f"- kernel alone at {100 * n / a['kernel'] / bound:.0f} % of the sqrt/div "
                 f"bound: {SQRT_DIV_PER_PAIR} square roots + divisions a pair at the measured "
                 f"{limits['sqrt_div_gops']:.1f} G/s (bench_limits.cl) = {bound / 1e6:.0f} M "
                 "pairs/s (target ≥ 50 %)")
    lines.append("")
    return lines


def _layered_lines(n, best):
    a = best["after"]["layered"]
    lines = [f"## double_coated_brushed_gold (3 interfaces + 2 media), {n} pairs, float32", "",
             "| variant | end to end | NumPy float64 twin (2^13 pairs, extrapolated) | ratio |",
             "|---|---|---|---|"]
    for name, label in (("after", "brdfgen"), ("before", "brdfgen --before")):
        if name in best:
            r = best[name]["layered"]
            lines.append(f"| {label} | {_rate(n, r['e2e'])} | {_rate(n, r['twin'])} | "
                         f"{r['twin'] / r['e2e']:.0f}× |")
    lines.append("")
    lines.append(f"- targets: ≥ 100× the twin (now {a['twin'] / a['e2e']:.0f}×), ≥ 30 M pairs/s "
                 f"(now {n / a['e2e'] / 1e6:.1f})")
    lines.append("")
    return lines


def _memory_lines(trees, here):
    scene = here / "examples" / "scene.toml"
    lines = ["## NumPy back-end: peak memory above the inputs", "",
             "| variant | brushed_gold, 10^7 pairs | double_coated_brushed_gold, 10^6 pairs |",
             "|---|---|---|"]
    for name, root in trees.items():
        cells = []
        for mat, n in (("brushed_gold", 10 ** 7), ("double_coated_brushed_gold", 10 ** 6)):
            try:
                cells.append(f"+{float(_run(_NUMPY_MEMORY, root, n, mat, scene)):.0f} MiB")
            except RuntimeError as exc:
                cells.append(f"failed ({exc})")
        lines.append(f"| {'brdfgen' if name == 'after' else 'brdfgen --before'} | "
                     + " | ".join(cells) + " |")
    lines.append("")
    return lines


def _startup_lines(trees, tmp):
    lines = ["## Start-up (a new process: interpreter, imports, device, build)", "",
             "| variant | first evaluate, cold PoCL cache | first evaluate, warm cache | "
             "no-op brdfgen bake |", "|---|---|---|---|"]
    for name, root in trees.items():
        cold, warm = _first_call(root, True), _first_call(root, False)
        bake = _noop_bake(root, tmp)
        lines.append(f"| {'brdfgen' if name == 'after' else 'brdfgen --before'} | "
                     f"{cold:.2f} s | {warm:.2f} s | {bake:.2f} s |")
    lines.append("")
    return lines
