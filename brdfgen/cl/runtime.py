"""The one place brdfgen talks to OpenCL: device selection, builds and kernel caches.

Device choice (first match wins):

1. the ``device`` argument (CLI ``--device``), else the ``BRDFGEN_DEVICE`` environment
   variable: ``"P:D"`` (platform and device indices as ``brdfgen devices`` lists them) or a
   case-insensitive substring of ``"<platform name> / <device name>"``;
2. ``PYOPENCL_CTX``, handed to :func:`pyopencl.create_some_context` unchanged;
3. PoCL's CPU device from ``pocl-binary-distribution`` (no system setup needed), else the
   first device found.

Programs are built with ``-I <kernels>`` and ``-DBRDFGEN_DOUBLE=0|1``.  PoCL keeps its own
kernel cache keyed by source text and options but does not hash ``#include``d headers
(docs/platform.md §1), so every source is prefixed with a digest of the whole ``kernels/``
folder: editing a header forces a rebuild, an unchanged tree starts warm.
"""

from __future__ import annotations

import hashlib
import os
import threading
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import BuildError, DeviceError, InputError

__all__ = ["kernels_dir", "available_devices", "Runtime", "get_runtime", "precision_dtype"]

PRECISIONS = ("float32", "float64")


def kernels_dir() -> Path:
    """The folder holding the OpenCL sources: inside the installed wheel, or the checkout's
    top-level ``kernels/`` for a source or editable install.  The only place that knows."""
    here = Path(__file__).resolve().parent.parent  # brdfgen/
    for candidate in (here / "kernels", here.parent / "kernels"):
        if (candidate / "brdfgen_real.h").is_file():
            return candidate
    raise DeviceError(f"brdfgen kernels not found next to {here} (broken install?)")


@lru_cache(maxsize=1)
def kernels_digest() -> str:
    """SHA-256 over every file in kernels/ (names and bytes): the build cache key."""
    h = hashlib.sha256()
    root = kernels_dir()
    for p in sorted(root.rglob("*")):
        if p.is_file() and p.suffix in (".h", ".cl"):
            h.update(p.relative_to(root).as_posix().encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def precision_dtype(precision: str) -> np.dtype:
    """numpy dtype of a precision name ("float32" or "float64")."""
    if precision not in PRECISIONS:
        raise InputError("precision", f"{precision!r} is not one of {', '.join(PRECISIONS)}")
    return np.dtype(precision)


def _cl():
    import pyopencl as cl  # imported lazily: `brdfgen --version` must not need a device
    return cl


def available_devices():
    """List of (platform index, device index, platform, device) for every OpenCL device."""
    cl = _cl()
    out = []
    try:
        platforms = cl.get_platforms()
    except cl.LogicError:
        platforms = []
    for pi, p in enumerate(platforms):
        try:
            devices = p.get_devices()
        except cl.Error:
            continue
        for di, d in enumerate(devices):
            out.append((pi, di, p, d))
    return out


def _pyopencl_include_dir() -> Path:
    import pyopencl
    return Path(pyopencl.__file__).resolve().parent / "cl"


def _describe(p, d) -> str:
    return f"{p.name.strip()} / {d.name.strip()}"


def _select_device(spec: str | None):
    cl = _cl()
    devices = available_devices()
    if not devices:
        raise DeviceError("no OpenCL platform found; install pocl-binary-distribution "
                          "(scripts/setup.sh does) or a GPU driver's ICD")
    if spec:
        spec = spec.strip()
        if ":" in spec and all(part.isdigit() for part in spec.split(":", 1)):
            pi, di = (int(x) for x in spec.split(":", 1))
            for e in devices:
                if e[0] == pi and e[1] == di:
                    return e[3]
        else:
            for e in devices:
                if spec.lower() in _describe(e[2], e[3]).lower():
                    return e[3]
        listing = "; ".join(f"{e[0]}:{e[1]} {_describe(e[2], e[3])}" for e in devices)
        raise InputError("device", f"{spec!r} matches no OpenCL device (have: {listing})")
    if os.environ.get("PYOPENCL_CTX"):
        return cl.create_some_context(interactive=False).devices[0]
    for e in devices:
        if "portable computing language" in e[2].name.lower() and \
                e[3].type & cl.device_type.CPU:
            return e[3]
    return devices[0][3]


class Runtime:
    """Context, queue and build/kernels caches of one OpenCL device."""

    def __init__(self, device):
        cl = _cl()
        self.device = device
        self.context = cl.Context([device])
        self.queue = cl.CommandQueue(self.context)
        self._programs: dict = {}
        self._kernels: dict = {}
        self._lock = threading.Lock()

    # -- capabilities -------------------------------------------------------------------
    @property
    def name(self) -> str:
        return _describe(self.device.platform, self.device)

    @property
    def has_fp64(self) -> bool:
        return "cl_khr_fp64" in self.device.extensions.split()

    def check_precision(self, precision: str) -> np.dtype:
        dtype = precision_dtype(precision)
        if dtype == np.float64 and not self.has_fp64:
            raise DeviceError(f"precision float64 needs cl_khr_fp64, which {self.name} lacks; "
                              "use precision float32 or another device")
        return dtype

    # -- builds -------------------------------------------------------------------------
    def build_options(self, precision: str, defines: dict | None = None,
                      fast_math: bool = False) -> list[str]:
        # pyopencl's own headers (Random123's philox.cl, pyopencl-complex.h) are on the path
        # too: `#include <pyopencl-random123/philox.cl>`.
        opts = ["-I", str(kernels_dir()), "-I", str(_pyopencl_include_dir()),
                f"-DBRDFGEN_DOUBLE={int(precision == 'float64')}"]
        for k, v in sorted((defines or {}).items()):
            opts.append(f"-D{k}={v}")
        if fast_math:
            # only where a benchmark showed no accuracy loss (brdfgen bench perf reports it)
            opts.append("-cl-fast-relaxed-math")
        return opts

    def program(self, source_name: str, precision: str, defines: dict | None = None,
                fast_math: bool = False):
        """Build (once per process; PoCL's disk cache makes later processes warm) the
        program of ``kernels/<source_name>`` at the given precision."""
        self.check_precision(precision)
        key = (source_name, precision, tuple(sorted((defines or {}).items())), fast_math)
        with self._lock:
            prg = self._programs.get(key)
            if prg is None:
                text = (kernels_dir() / source_name).read_text()
                prg = self._build(text, self.build_options(precision, defines, fast_math),
                                  source_name)
                self._programs[key] = prg
            return prg

    def build_source(self, text: str, precision: str, label: str = "<inline>"):
        """Build a program from source text (used for element-wise wrappers)."""
        self.check_precision(precision)
        key = ("<text>", hashlib.sha256(text.encode()).hexdigest(), precision)
        with self._lock:
            prg = self._programs.get(key)
            if prg is None:
                prg = self._build(text, self.build_options(precision), label)
                self._programs[key] = prg
            return prg

    def build_checkout(self, tree, source_name: str, precision: str = "float32"):
        """(program, source text) of ``kernels/<source_name>`` of another checkout ``tree``
        (a folder holding a kernels/ folder), built with that folder on the include path
        instead of ours and not cached: for timing two versions of a kernel side by side
        in one process (scripts/refracted_pairs_kernel.py, scripts/refracted_rows_kernel.py)."""
        self.check_precision(precision)
        kd = Path(tree) / "kernels"
        text = (kd / source_name).read_text()
        options = ["-I", str(kd), "-I", str(_pyopencl_include_dir()),
                   f"-DBRDFGEN_DOUBLE={int(precision == 'float64')}"]
        cl = _cl()
        try:
            # the tree in the source keeps PoCL's program cache apart per checkout
            return cl.Program(self.context, f"/* {tree} */\n{text}").build(options=options), text
        except cl.RuntimeError as exc:
            raise BuildError(f"building {kd / source_name} for {self.name} failed\n"
                             f"options: {' '.join(options)}\n{exc}") from None

    def _build(self, text: str, options: list[str], label: str):
        cl = _cl()
        source = f"/* brdfgen kernels {kernels_digest()} */\n{text}"
        try:
            return cl.Program(self.context, source).build(options=options)
        except cl.RuntimeError as exc:
            raise BuildError(f"building {label} for {self.name} failed\n"
                             f"options: {' '.join(options)}\n{exc}") from None

    def kernel(self, source_name: str, kernel_name: str, precision: str,
               defines: dict | None = None, fast_math: bool = False):
        """The kernel object, retrieved once and reused (pyopencl warns on repeats)."""
        key = (source_name, kernel_name, precision, tuple(sorted((defines or {}).items())),
               fast_math)
        k = self._kernels.get(key)
        if k is None:
            prg = self.program(source_name, precision, defines, fast_math)
            k = _cl().Kernel(prg, kernel_name)
            self._kernels[key] = k
        return k

    def inline_kernel(self, text: str, kernel_name: str, precision: str):
        key = ("<text>", hashlib.sha256(text.encode()).hexdigest(), kernel_name, precision)
        k = self._kernels.get(key)
        if k is None:
            k = _cl().Kernel(self.build_source(text, precision), kernel_name)
            self._kernels[key] = k
        return k


_RUNTIMES: dict = {}
_RUNTIMES_LOCK = threading.Lock()


def get_runtime(device: str | None = None) -> Runtime:
    """The process-wide :class:`Runtime` for a device spec (see module docstring)."""
    spec = device if device is not None else os.environ.get("BRDFGEN_DEVICE") or None
    with _RUNTIMES_LOCK:
        rt = _RUNTIMES.get(spec)
        if rt is None:
            rt = Runtime(_select_device(spec))
            _RUNTIMES[spec] = rt
        return rt
