"""Float64 NumPy twins of the OpenCL kernel functions: the readable specification.

Each module mirrors one header in ``kernels/`` (same function names, same argument order,
same degenerate-input rules); ``tests/`` compare the two.  Directions are arrays of shape
(..., 3) in the local frame of :mod:`brdfgen.conventions`; scalars broadcast.
"""
