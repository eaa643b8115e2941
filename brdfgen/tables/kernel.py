"""The device side of a table bake: which kernel of ``kernels/bake_table.cl`` computes a
range of cells, with which fixed arguments.

Two evaluations:

- ``"rows"`` (``bake_table_rows``, kernels/table_rows.h): a Rusinkiewicz table one row
  (θh, φh, θd) at a time.  Along a row the half vector and wi·h = cos θd are fixed, so the
  lobes of the half-vector-driven recursion (the default options) are computed once per θd
  sample -- exactly, no interpolation -- and each lobe's D(h) and the top lobe's Fresnel once
  per row; a cell costs one G2 per lobe.  Used for Rusinkiewicz tables whose recursion
  cosine is |wi·h| (``cosine = "half"``) or that have no recursion at all (one interface
  with the exact top lobe).  The refracted lobes (the defaults, ``lobes = "refracted"``)
  take ``bake_table_refracted_rows`` (kernels/refracted_rows.h): their lobes depend on both
  directions, so only the top lobe's D and Fresnel and each interface's constants are per
  row, and the rest is evaluated for a tile of cells at once, vectorised along the row; a
  work item takes a block of up to REFR_ROW_BLOCK rows of one (θh, θd) and computes what
  depends on the two cosines alone once for all of them (:func:`refracted_row_items`).
- ``"cells"`` (``bake_table``): every cell on its own through ``material_brdf``, the lobes
  from the lobe cache (layered.h; ``lobe_cache_nodes`` nodes, 0 = the exact recursion per
  cell) or the refracted lobes' tables.  Everything else: view-driven statistical
  options, spherical tables (for the refracted lobes too: only Rusinkiewicz tables have
  rows), and ``lobe_cache_nodes = 0``.

A row evaluation computes whole rows: a chunk [start, start + n) that does not start or
end on a row boundary is computed from the rows that cover it, and ``enqueue`` returns
where cell ``start`` lies in the output buffers.

The calibrated model (docs/calibrated.md) bakes through either evaluation: after it, the
kernel ``table_add_calibration`` (kernels/calibrated.cl) adds the calibration's residual
to the chunk's cells in place, on the device.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..material import MAX_INTERFACES, Material
from ..model import material_args, optical_stack, tabulate_lobe_cache
from ..options import ModelOptions
from ..reference.lobe_cache import LOBE_RECORD
from ..reference.refracted_rows import REFR_ROW_BLOCK
from ..reference.table_param import TABLE_PARAM_RUSINKIEWICZ
from .spec import TableSpec

__all__ = ["TableKernel", "table_evaluation", "row_chunk_cells", "refracted_row_items",
           "EVALUATIONS"]

EVALUATIONS = ("rows", "cells")
#: Work-group size of bake_table_refracted_rows (the global size is rounded up to it; the
#: kernel skips items past its rows).  A chunk of the standard table is ~1.7 k work items
#: of very unequal cost; left to PoCL, the run used one of the two cores (measured on the
#: 2-core machine: 57 ns per cell against 30 ns with groups of 8 to 90 items).
REFRACTED_ROW_GROUP = 16
#: Work-group size of bake_table_rows (the statistical lobes' rows, one work item a row) and
#: of bake_table (one work item a cell): None leaves it to the driver, which
#: scripts/table_kernels_group.py measured against explicit sizes (docs/performance.md,
#: "Dense tables", work-group sizes).
ROW_GROUP = None
CELL_GROUP = None


def _cl():
    # pyopencl loads with the first table kernel, not with brdfgen (cold start: the CLI)
    import pyopencl as cl
    return cl


def table_evaluation(material: Material, spec: TableSpec, options: ModelOptions,
                     lobe_cache_nodes: int) -> str:
    """"rows" where bake_table_rows computes this table exactly, else "cells".
    lobe_cache_nodes = 0 asks for the exact recursion in every cell ("cells").  Decided on
    the stack the kernel bakes, without its optically absent interfaces
    (brdfgen.model.optical_stack): an index-matched coat over one interface is that
    interface's exact BRDF, whose rows apply."""
    material = optical_stack(material)
    if not lobe_cache_nodes or spec.param_code != TABLE_PARAM_RUSINKIEWICZ:
        return "cells"
    if not options.runs_recursion(material) or options.lobes == "refracted":
        return "rows"
    return "rows" if options.cosine == "half" else "cells"


class TableKernel:
    """The kernel and fixed arguments that bake ``material``'s table ``spec``.

    evaluation: "auto" (:func:`table_evaluation`), "rows" or "cells" (benchmarks compare
    them; "rows" must apply).  Buffers of :meth:`capacity` cells per channel hold a chunk.
    """

    def __init__(self, rt, material: Material, spec: TableSpec, options: ModelOptions,
                 precision: str, luts=None, lobe_cache_nodes: int = 0,
                 evaluation: str = "auto", fast_math: bool = False, calibration=None):
        material = optical_stack(material)     # as evaluate sees it (brdfgen.model)
        if evaluation == "auto":
            evaluation = table_evaluation(material, spec, options, lobe_cache_nodes)
        if evaluation not in EVALUATIONS:
            raise InputError("evaluation", f"{evaluation!r} is not one of auto, rows, cells")
        if evaluation == "rows" and table_evaluation(material, spec, options, 1) != "rows":
            raise InputError("evaluation", "rows needs a Rusinkiewicz table with the "
                             "refracted lobes, the statistical lobes and cosine = 'half', or "
                             "a single interface with the exact top lobe")
        self.evaluation = evaluation
        self.refracted_rows = False
        #: work-group size of the launches (None: the driver's choice); it never changes a
        #: value (each work item computes its cells alone; tests/test_table_bake.py)
        self.group = CELL_GROUP if evaluation == "cells" else ROW_GROUP
        self.queue = rt.queue
        self.dtype = rt.check_precision(precision)
        self.sizes = [int(n) for n in spec.logical_sizes()]
        self.row = self.sizes[3]
        trig = np.ascontiguousarray(spec.trig(), self.dtype)
        if evaluation == "cells":
            self.kernel = rt.kernel("bake_table.cl", "bake_table", precision,
                                    fast_math=fast_math)
            self.fixed = self._cell_args(rt, material, spec, options, precision, luts, trig,
                                         lobe_cache_nodes)
        elif options.lobes == "refracted" and options.runs_recursion(material):
            self.kernel = rt.kernel("bake_table.cl", "bake_table_refracted_rows", precision,
                                    fast_math=fast_math)
            self.fixed = self._refracted_row_args(rt, material, options, precision, luts,
                                                  trig)
            self.refracted_rows = True
            self.group = REFRACTED_ROW_GROUP
        else:
            self.kernel = rt.kernel("bake_table.cl", "bake_table_rows", precision,
                                    fast_math=fast_math)
            self.fixed = self._row_args(rt, material, options, precision, luts, trig)
        self.correction = None
        if calibration is not None:
            from ..precision import device_layers
            self.correction = (rt.kernel("calibrated.cl", "table_add_calibration", precision),
                               [np.int32(spec.param_code)] + [np.uint32(n) for n in self.sizes]
                               + [self._buffer(rt, trig),
                                  self._buffer(rt, np.ascontiguousarray(
                                      device_layers(material, precision), self.dtype)),
                                  self._buffer(rt, calibration.pack().astype(self.dtype))])

    def _buffer(self, rt, host):
        cl = _cl()
        return cl.Buffer(rt.context, cl.mem_flags.READ_ONLY | cl.mem_flags.COPY_HOST_PTR,
                         hostbuf=host)

    def _cell_args(self, rt, material, spec, options, precision, luts, trig, nodes) -> list:
        """bake_table's fixed arguments: the parameterisation, sizes, the trig table and
        the material's (with the lobe cache tabulated where the recursion runs and
        ``nodes`` asks for one)."""
        args = material_args(material, options, rt, precision, luts)
        if nodes and options.runs_recursion(material):
            args = tabulate_lobe_cache(args, rt, precision, nodes)
        return [np.int32(spec.param_code)] + [np.uint32(n) for n in self.sizes] + \
            [self._buffer(rt, trig)] + list(args.kernel_args())

    def _top_fresnel(self, rt, args, precision, cos_td, n2):
        """The top interface's Fresnel RGB at the n2 cosines cos_td (a device buffer)."""
        cl = _cl()
        top = cl.Buffer(rt.context, cl.mem_flags.READ_WRITE, 3 * n2 * self.dtype.itemsize)
        rt.kernel("eval_brdf.cl", "interface_fresnel_at", precision)(
            rt.queue, (n2,), None, args.layers, cos_td, np.int32(n2), top)
        return top

    def _refracted_row_args(self, rt, material, options, precision, luts, trig) -> list:
        """bake_table_refracted_rows' fixed arguments: the top interface's Fresnel at
        cos θd of every θd sample (:attr:`top_fresnel`), the tile records of the refracted
        lobes' direction cache and weight table, and the weight/cap tables
        (brdfgen.model.material_args)."""
        args = material_args(material, options, rt, precision, luts)
        n0, n1, n2, _ = self.sizes
        cos_td = self._buffer(rt, np.abs(trig[2 * (n0 + n1):2 * (n0 + n1) + n2]))
        self.top_fresnel = self._top_fresnel(rt, args, precision, cos_td, n2)
        return [np.uint32(n) for n in self.sizes] + [
            self._buffer(rt, trig), args.layers, args.n_layers, args.options,
            self.top_fresnel, args.tile_records, args.lobe_cache_nodes, args.lobe_weights]

    def _row_args(self, rt, material, options, precision, luts, trig) -> list:
        """bake_table_rows' fixed arguments, with the per-θd side tables computed here
        (:attr:`top_fresnel`, :attr:`row_lobes`): the top interface's Fresnel and the lobe
        records at μ0 = cos θd of every θd sample (axis 2), which is wi·h along the row."""
        cl = _cl()
        args = material_args(material, options, rt, precision, luts)
        n0, n1, n2, _ = self.sizes
        cos_td = self._buffer(rt, np.abs(trig[2 * (n0 + n1):2 * (n0 + n1) + n2]))
        item = self.dtype.itemsize
        if options.exact_top:
            self.top_fresnel = self._top_fresnel(rt, args, precision, cos_td, n2)
        else:
            self.top_fresnel = cl.Buffer(rt.context, cl.mem_flags.READ_ONLY, item)
        lobes = options.runs_recursion(material)
        if lobes:
            self.row_lobes = cl.Buffer(rt.context, cl.mem_flags.READ_WRITE,
                                       n2 * MAX_INTERFACES * LOBE_RECORD * item)
            rt.kernel("eval_brdf.cl", "layered_lobe_records_at", precision)(
                rt.queue, (n2,), None, *args.recursion_args(), cos_td, np.int32(n2),
                self.row_lobes)
        else:
            self.row_lobes = cl.Buffer(rt.context, cl.mem_flags.READ_ONLY, item)
        # the statistical lobes' energy cap table (a dummy without lobes: not read)
        return [np.uint32(n) for n in self.sizes] + [self._buffer(rt, trig), args.layers,
                                                     args.options, self.top_fresnel,
                                                     self.row_lobes, np.int32(lobes),
                                                     args.lobe_weights]

    def capacity(self, n: int) -> int:
        """Cells per channel the output buffers need for chunks of up to n cells."""
        if self.evaluation == "cells":
            return n
        return (-(-n // self.row) + 1) * self.row

    def enqueue(self, start: int, n: int, out) -> int:
        """Launch cells [start, start + n) into the channel buffers ``out``; returns the
        index of cell ``start`` in them."""
        if self.evaluation == "cells":
            self.kernel(self.queue, *self._work(n), np.uint32(start), np.int32(n),
                        *self.fixed, *out)
            self._correct(start, n, out)
            return 0
        r0, r1 = start // self.row, -(-(start + n) // self.row)
        items = refracted_row_items(r0, r1 - r0, *self.sizes[1:3]) if self.refracted_rows \
            else r1 - r0
        self.kernel(self.queue, *self._work(items), np.uint32(r0), np.uint32(r1 - r0),
                    *self.fixed, *out)
        self._correct(r0 * self.row, (r1 - r0) * self.row, out)
        return start - r0 * self.row

    def _work(self, items: int) -> tuple:
        """(global size, local size) for ``items`` work items: the global size rounded up
        to the work-group size (the kernels skip items past their cells or rows)."""
        if self.group is None:
            return (items,), None
        return (-(-items // self.group) * self.group,), (self.group,)

    def _correct(self, first: int, n: int, out) -> None:
        """The calibrated model's residual added to buffer cells 0 .. n - 1, which hold
        table cells first .. first + n - 1."""
        if self.correction is not None:
            kernel, fixed = self.correction
            kernel(self.queue, (n,), None, np.uint32(first), np.uint32(n), *fixed, *out)

    def chunk_cells(self, cells_per_chunk: int) -> int:
        """cells_per_chunk rounded down to whole rows (:func:`row_chunk_cells`)."""
        return row_chunk_cells(cells_per_chunk, self.evaluation, self.row)


def refracted_row_items(row_start: int, n_rows: int, n1: int, n2: int) -> int:
    """Work items of bake_table_refracted_rows over rows [row_start, row_start + n_rows) of
    a table with n1 φh and n2 θd samples: n2 per block of REFR_ROW_BLOCK φh samples (of one
    θh) that holds one of the rows, the blocks counted from the one of row_start."""
    per_th = -(-n1 // REFR_ROW_BLOCK)

    def block(row):
        q = row // n2
        return (q // n1) * per_th + (q % n1) // REFR_ROW_BLOCK

    return (block(row_start + n_rows - 1) - block(row_start) + 1) * n2


def row_chunk_cells(cells_per_chunk: int, evaluation: str, row: int) -> int:
    """cells_per_chunk rounded down to whole rows of ``row`` cells for the row evaluation,
    so that chunks start and end on row boundaries (unchanged below one row)."""
    if evaluation == "cells" or cells_per_chunk < row:
        return cells_per_chunk
    return cells_per_chunk - cells_per_chunk % row
