"""OpenCL plumbing: device choice, program builds, kernel retrieval.  No physics here."""

from .runtime import (  # noqa: F401
    Runtime, available_devices, get_runtime, kernels_dir, precision_dtype,
)
