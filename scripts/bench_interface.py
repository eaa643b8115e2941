"""Single-interface throughput: OpenCL float32/float64 vs the NumPy twin (issue 2).

Same as ``brdfgen bench interface``; run with ``.venv/bin/python scripts/bench_interface.py``.
"""
import sys

from brdfgen.cli import main

sys.exit(main(["bench", "interface", *sys.argv[1:]]))
