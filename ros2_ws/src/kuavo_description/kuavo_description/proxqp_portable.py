"""ProxQP from proxsuite's portable build, so that a run's trace does not depend on the heap.

ROS-free. proxsuite ships its extension three times (AVX-512, AVX2 and portable) and imports
the widest one the CPU runs. Its AVX kernels round differently with where their data lie:
one dense QP updated and solved 30 times, in 16 fresh solver objects over arrays at eight
8-byte offsets, gave 2 different solutions with the AVX-512 or the AVX2 build and 1 with the
portable one (617 / 748 / 862 µs per update and solve there). Where NumPy and Eigen allocate
differs from one process to the next, so the whole-body controller's QP, and through it the
closed loop, differed in the last bits between two processes running one scenario (first at
the first WBC tick of a landing, with identical inputs), and Case 2's eighth jump, seeds
alike, went 0.629 or 0.6545 m. With the portable build, four processes with different heaps
gave identical traces.

This module imports proxsuite with its instruction-set probe answering "no AVX", which makes
it load the portable build. One process cannot hold two builds (nanobind refuses the
duplicate types), so it has to be the process's first import of proxsuite; if proxsuite was
imported before, the build already loaded stays, :data:`PORTABLE` is False and a warning
says so.
"""

from __future__ import annotations

import sys
import types
import warnings

PORTABLE_BUILD = "proxsuite.proxsuite_pywrap"
_PROBE = "proxsuite.instructionset"


def _import_portable():
    if "proxsuite" not in sys.modules:
        probe = types.ModuleType(_PROBE)
        probe.has_AVX512F = probe.has_AVX2 = lambda: False
        sys.modules[_PROBE] = probe
        try:
            import proxsuite
        finally:
            del sys.modules[_PROBE]  # a later import of the probe gets the real one
    import proxsuite

    return proxsuite


proxsuite = _import_portable()
BUILD = proxsuite.proxqp.__name__.rsplit(".", 1)[0]
"""The build loaded, e.g. ``proxsuite.proxsuite_pywrap`` (portable) or ``proxsuite.proxsuite_pywrap_avx512``."""
PORTABLE = BUILD == PORTABLE_BUILD
if not PORTABLE:
    warnings.warn(
        f"proxsuite was imported before kuavo_description.proxqp_portable and loaded {BUILD}: "
        "whole-body QP results (and closed-loop traces) can then differ between processes",
        stacklevel=2,
    )
