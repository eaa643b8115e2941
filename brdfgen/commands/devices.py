"""``brdfgen devices``: list OpenCL devices and the default choice."""

from __future__ import annotations

import sys


def run(args) -> int:
    from ..cl.runtime import available_devices, get_runtime
    devices = available_devices()
    if not devices:
        print("no OpenCL devices found", file=sys.stderr)
        return 1
    chosen = get_runtime(args.device).device
    for pi, di, p, d in devices:
        mark = "*" if d.int_ptr == chosen.int_ptr else " "
        fp64 = "fp64" if "cl_khr_fp64" in d.extensions.split() else "no-fp64"
        print(f"{mark} {pi}:{di}  {p.name.strip()} / {d.name.strip()}  "
              f"[{d.version.strip()}; {d.max_compute_units} CU; {fp64}; "
              f"{d.global_mem_size // 2**20} MiB]")
    print("(* = default; choose with --device P:D or BRDFGEN_DEVICE; PYOPENCL_CTX is honoured)")
    return 0


def register(sub):
    p = sub.add_parser("devices", help="list OpenCL devices and the default choice")
    p.set_defaults(func=run)
