"""The scene pipeline's rows of ``brdfgen bench perf`` (issue 14, "bakes whose wall time is
the table's"): each measured side by side in one run, in fresh processes, so the wall
times include the Python start and the peak RSS is the kernel's ``ru_maxrss`` of the
process — what ``/usr/bin/time -v`` reports as "Maximum resident set size", file-backed
pages (a memory-mapped read-back) included.

- ``brdfgen bake`` of the standard table (one merl4d output of the benchmark stack)
  against :func:`brdfgen.tables.bake_table` of the same table alone: wall and peak RSS;
- a scene of N small table outputs against one of 4 N (the manifest's cost per output);
- a no-op ``brdfgen bake`` (everything up to date) of the example scene;
- the fingerprint's own cost (:class:`brdfgen.manifest.FingerprintStream`, hash and
  summary apart): CPU seconds per GB, what the bake must hide behind its disk writes.

Runs alternate between the variants and each is repeated; the report gives the best and
the spread (max / min) of every variant.  The two standard-table variants run under equal
conditions: each replaces its own previous output (an unmeasured first run makes it), and
the page cache is synced before each run, so no run inherits the other's write-back.  ``brdfgen bench bake`` runs these rows alone
(``-n 262440000``: the full 90×180×90×180 table and 250 / 1000 outputs; less: 45×90×45×90
and 50 / 200; ``--repeat`` runs, at most 3).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["pipeline_rows", "run_measured", "standard_scene", "many_outputs_scene", "run",
           "fingerprint_cost"]

WORKLOAD = "bake"
FULL = (90, 180, 90, 180)
QUICK = (45, 90, 45, 90)

_EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "scene.toml"
#: The benchmark stack of examples/scene.toml.
STANDARD_MATERIAL = "double_coated_brushed_gold"

#: The model options the standard table is baked with (``--options``): "paper" is
#: options.PAPER_DEFAULTS, whose Rusinkiewicz tables go through the row kernel -- the
#: fastest table, so the one where the pipeline's own work shows most; "defaults" is
#: ModelOptions() (the refracted lobes).
STANDARD_OPTIONS = ("paper", "defaults")

_TABLE_ALONE = r"""
import json, sys
from brdfgen import Material
from brdfgen.options import ModelOptions
from brdfgen.tables import bake_table, table_spec
m = Material.from_toml(sys.argv[1], sys.argv[2])
res = tuple(int(n) for n in sys.argv[3].split(","))
o = ModelOptions.from_dict(json.loads(sys.argv[5]))
bake_table(m, table_spec(m, res, options=o, format="merl4d"), sys.argv[4], "merl4d", o,
           progress=False, resume=False)
"""


def standard_options(name: str) -> dict:
    """The option fields (a dict for ModelOptions.from_dict) of STANDARD_OPTIONS ``name``."""
    from ..errors import InputError
    from ..options import PAPER_DEFAULTS
    if name not in STANDARD_OPTIONS:
        raise InputError("--options", f"{name!r}; one of {', '.join(STANDARD_OPTIONS)}")
    return PAPER_DEFAULTS.to_dict() if name == "paper" else {}


def _toml_inline(d: dict) -> str:
    """A dict of str/bool option fields as a TOML inline table."""
    def val(v):
        return ("true" if v else "false") if isinstance(v, bool) else f'"{v}"'
    return "{ " + ", ".join(f"{k} = {val(v)}" for k, v in d.items()) + " }"


def run_measured(argv, cwd=None) -> tuple:
    """Run ``argv``; (wall seconds, peak RSS MiB, return code, CPU seconds).  The peak RSS
    is the child's ru_maxrss from wait4 (kB on Linux), as /usr/bin/time -v reports it;
    the CPU seconds its user + system time (all its threads)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, argv))} exited {proc.returncode}: {err[-2000:]}")
    return wall, usage.ru_maxrss / 1024, proc.returncode, usage.ru_utime + usage.ru_stime


def _brdfgen(*args) -> list:
    return [sys.executable, "-m", "brdfgen.cli", *map(str, args)]


def standard_scene(folder: Path, resolution, options: dict | None = None) -> Path:
    """A scene with the materials of examples/scene.toml and one output: the benchmark
    stack's merl4d table at ``resolution`` under ``options`` (option fields; None or {}:
    the defaults)."""
    folder.mkdir(parents=True, exist_ok=True)
    text = _EXAMPLES.read_text().split("[[outputs]]", 1)[0]
    res = ", ".join(str(n) for n in resolution)
    text += (f'\n[[outputs]]\nmaterial = "{STANDARD_MATERIAL}"\nkind = "table"\n'
             f'format = "merl4d"\nresolution = [{res}]\npath = "out/standard.brdf4d"\n')
    if options:
        text += f"options = {_toml_inline(options)}\n"
    scene = folder / "standard.toml"
    scene.write_text(text)
    return scene


def many_outputs_scene(folder: Path, n: int) -> Path:
    """A scene of ``n`` small table outputs (4×8×4×8 merl4d), each of its own material
    (one anisotropic gold interface, α_x stepped), so each is a bake of its own."""
    folder.mkdir(parents=True, exist_ok=True)
    parts = []
    for i in range(n):
        ax = 0.2 + 0.5 * i / max(n, 1)
        parts.append(f'[materials.m{i}]\nlayers = [{{ type = "conductor", ior = "Au", '
                     f'alpha = [{ax:.6f}, 0.1] }}]\n')
    for i in range(n):
        parts.append(f'[[outputs]]\nmaterial = "m{i}"\nkind = "table"\nformat = "merl4d"\n'
                     f'resolution = [4, 8, 4, 8]\npath = "out/t{i:05d}.brdf4d"\n')
    scene = folder / f"many{n}.toml"
    scene.write_text("\n".join(parts))
    return scene


def fingerprint_cost(cells: int = 1 << 24, chunk: int = 1 << 22) -> dict:
    """CPU seconds per GB of float32 RGB cells of FingerprintStream as a table bake uses
    it (planes lent, the summary's slow path read back): the hash alone, the summary
    alone, both (threads off, so the CPU time is the work's; random values, the standard
    table's 4-D shape scaled to ``cells``)."""
    import resource

    import numpy as np

    from ..io.dataset import Axis
    from ..manifest import FingerprintStream
    rng = np.random.default_rng(1)
    planes = [rng.random(chunk, dtype=np.float32) - 0.1 for _ in range(3)]
    shape = (cells // (180 * 90 * 180) or 1, 180, 90, 180)
    shape = shape + (3,)
    n = shape[0] * 180 * 90 * 180
    axes = [Axis.regular(f"a{i}", 0.0, 1.0, k) for i, k in enumerate(shape[:-1])]

    def cpu():
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime
    out = {}
    for part in ("hash", "summary", "both"):
        stream = FingerprintStream(shape, np.float32, "RGB", axes, threads=False,
                                   reread=lambda at, k: [p[:k] for p in planes])
        if part == "hash":
            stream._summarise = lambda own, pos: None
        elif part == "summary":
            stream._hash = lambda own: None
        c0 = cpu()
        for at in range(0, n, chunk):
            k = min(chunk, n - at)
            stream.add([p[:k] for p in planes], lend=True)
        stream.wait()
        out[part] = (cpu() - c0) / (n * 12 / 1e9)
    return out


def _spread(xs) -> str:
    return f"{min(xs):.2f} s (spread {max(xs) / min(xs):.2f}×, {len(xs)} runs)"


def pipeline_rows(lines, tmp: Path, resolution, outputs=(250, 1000), repeat: int = 3,
                  noop_scene: Path | None = None, options: str = "paper") -> dict:
    """Append the pipeline's rows to ``lines`` (Markdown) and return the numbers:
    the standard table at ``resolution`` under the STANDARD_OPTIONS ``options`` baked
    alone and by ``brdfgen bake``; scenes of ``outputs`` = (N, M) small outputs; a no-op
    bake of ``noop_scene`` (default: a copy of examples/scene.toml)."""
    import json
    tmp = Path(tmp)
    res = ",".join(str(n) for n in resolution)
    fields = standard_options(options)
    scene = standard_scene(tmp / "standard", resolution, fields)
    alone_out = tmp / "standard" / "alone.brdf4d"
    alone_argv = [sys.executable, "-c", _TABLE_ALONE, str(_EXAMPLES), STANDARD_MATERIAL, res,
                  str(alone_out), json.dumps(fields)]
    bake_argv = _brdfgen("bake", scene, "--force", "--no-progress")
    # Equal conditions for both variants: each replaces its own output of the same size
    # from an unmeasured first run (a re-bake: freeing the old 3 GB file costs this
    # machine's file system 1-2 s, which the bake must not pay alone), and each starts
    # with no dirty pages left by the other (os.sync, untimed): the write-back of the run
    # before otherwise competes with the run measured.
    run_measured(alone_argv)
    run_measured(bake_argv)
    alone, bake = [], []
    for _ in range(repeat):
        os.sync()
        alone.append(run_measured(alone_argv))
        os.sync()
        bake.append(run_measured(bake_argv))
    shutil.rmtree(tmp / "standard")
    t_alone = [run[0] for run in alone]
    t_bake = [run[0] for run in bake]
    rss_alone = max(run[1] for run in alone)
    rss_bake = max(run[1] for run in bake)
    cpu_alone = sorted(run[3] for run in alone)
    cpu_bake = sorted(run[3] for run in bake)
    d = {"alone_s": min(t_alone), "bake_s": min(t_bake), "ratio": min(t_bake) / min(t_alone),
         "rss_alone_mib": rss_alone, "rss_bake_mib": rss_bake,
         "cpu_alone_s": cpu_alone[len(cpu_alone) // 2], "cpu_bake_s": cpu_bake[len(cpu_bake) // 2]}

    many = {}
    for n in outputs:
        times = []
        for _ in range(max(1, repeat - 1)):
            sc = many_outputs_scene(tmp / f"many{n}", n)
            times.append(run_measured(_brdfgen("bake", sc, "--no-progress"))[0])
            shutil.rmtree(tmp / f"many{n}")
        many[n] = times
    n0, n1 = outputs
    d["many"] = {n: min(t) for n, t in many.items()}
    d["many_ratio"] = min(many[n1]) / min(many[n0])

    ex = tmp / "example"
    ex.mkdir()
    noop_file = ex / "scene.toml"
    shutil.copy(_EXAMPLES if noop_scene is None else noop_scene, noop_file)
    run_measured(_brdfgen("bake", noop_file, "--no-progress"))
    noop = [run_measured(_brdfgen("bake", noop_file, "--no-progress"))[0]
            for _ in range(repeat)]
    shutil.rmtree(ex)
    d["noop_s"] = min(noop)
    noop_name = "examples/scene.toml" if noop_scene is None else Path(noop_scene).name

    lines.append(f"### The scene pipeline (`brdfgen bake`, fresh processes, best of {repeat})")
    lines.append("")
    lines.append("| path | time | peak RSS | CPU (median) | ratio |")
    lines.append("|---|---|---|---|---|")
    lines.append(f"| standard table {res.replace(',', '×')} merl4d ({options} options), "
                 f"`bake_table` alone, over its previous output | "
                 f"{_spread(t_alone)} | {rss_alone:.0f} MiB | {d['cpu_alone_s']:.1f} s | 1 |")
    lines.append(f"| the same table by `brdfgen bake --force` over its previous output "
                 f"(plan, fingerprint, manifest) | "
                 f"{_spread(t_bake)} | {rss_bake:.0f} MiB | {d['cpu_bake_s']:.1f} s | "
                 f"{d['ratio']:.2f}× the table alone |")
    lines.append(f"| scene of {n0} small outputs (4×8×4×8 merl4d) | {_spread(many[n0])} | | | "
                 f"1 |")
    lines.append(f"| scene of {n1} small outputs | {_spread(many[n1])} | | | "
                 f"{d['many_ratio']:.2f}× ({n1 // n0}× the outputs) |")
    lines.append(f"| no-op `brdfgen bake` of {noop_name} (everything up to date) | "
                 f"{_spread(noop)} | | | |")
    lines.append("")
    cost = fingerprint_cost()
    d["fingerprint_cpu_s_per_gb"] = cost
    cells = 1
    for k in resolution:
        cells *= int(k)
    gb = cells * 12 / 1e9
    lines.append(f"- the fingerprint's work (one thread each, CPU seconds per GB of float32 "
                 f"RGB cells): hash {cost['hash']:.2f}, summary {cost['summary']:.2f}, both "
                 f"{cost['both']:.2f}; for this {gb:.2f} GB table {cost['both'] * gb:.1f} "
                 f"CPU-s, which the bake overlaps with its writes on two threads")
    lines.append("")
    return d


def run(args) -> int:
    """``brdfgen bench bake``: the pipeline rows alone (module docstring)."""
    import tempfile
    full = getattr(args, "n", 0) >= FULL[0] * FULL[1] * FULL[2] * FULL[3]
    lines = ["# brdfgen bench bake", ""]
    out_dir = Path(args.output) if getattr(args, "output", None) else None
    if out_dir:
        out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        pipeline_rows(lines, Path(tmp), FULL if full else QUICK,
                      (250, 1000) if full else (50, 200),
                      repeat=max(1, min(getattr(args, "repeat", 3), 3)),
                      options=getattr(args, "options", "paper"))
    text = "\n".join(lines)
    print(text)
    if out_dir:
        (out_dir / "bake.md").write_text(text + "\n")
    return 0
