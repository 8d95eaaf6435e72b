"""The CPU math kernels, pinned to the AVX2 code paths: the same bytes on every x86-64 machine.

numpy, OpenBLAS, torch (ATen) and MKL choose their SIMD code path from the CPU they find, and
their AVX-512 loops round differently from the AVX2 ones (``exp``, ``log``, ``power``, pairwise
sums, GEMM): a run on a machine with AVX-512 rewrote the last digits of the committed
collection grid, the ingest summary and every training curve (docs/reproducibility.md).
:func:`pin_cpu_kernels` sets the environment variables that make them take the AVX2 paths
whatever the machine has; with them, this AVX-512 machine reproduced the AVX2 machine's committed
``collect_grid.csv`` byte for byte. Machines without AVX2 + FMA still differ (documented bound).

The libraries read these variables when they are loaded, so the pin must come before numpy or
torch is imported: every stage script imports this module first, and the ``gompst`` command
pins in ``main``. Worker processes inherit the environment. ``GOMPST_CPU_KERNELS=native`` keeps
the machine's own kernels (faster on AVX-512, no longer byte-identical across machines).
"""

from __future__ import annotations

import os
import sys

__all__ = ["PINNED_KERNELS", "KernelPinError", "pin_cpu_kernels"]

#: Environment variable → value: the AVX2 (x86-64-v3) code path of each library.
PINNED_KERNELS = {
    # numpy: no AVX-512 ufunc loops (names of numpy >= 2.4; unknown names are ignored)
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    "OPENBLAS_CORETYPE": "Haswell",  # numpy's BLAS: the AVX2 kernels
    "ATEN_CPU_CAPABILITY": "avx2",  # torch's vectorised CPU kernels
    "MKL_ENABLE_INSTRUCTIONS": "AVX2",  # torch's BLAS (MKL)
    "ONEDNN_MAX_CPU_ISA": "AVX2",  # torch's oneDNN primitives
}
_OPT_OUT = "GOMPST_CPU_KERNELS"
_LOADED_TOO_EARLY = ("numpy", "torch", "scipy")


class KernelPinError(RuntimeError):
    """The kernels cannot be pinned any more: a library that reads them is already loaded."""


def pin_cpu_kernels() -> bool:
    """Set :data:`PINNED_KERNELS` in ``os.environ`` (unless ``GOMPST_CPU_KERNELS=native``).
    Returns whether the kernels are pinned. Raises :class:`KernelPinError` if a variable must
    change while numpy, torch or scipy is already imported (it would no longer take effect)."""
    if os.environ.get(_OPT_OUT) == "native":
        return False
    missing = {k: v for k, v in PINNED_KERNELS.items() if os.environ.get(k) != v}
    if not missing:
        return True
    loaded = [name for name in _LOADED_TOO_EARLY if name in sys.modules]
    if loaded:
        raise KernelPinError(
            f"cannot pin the CPU kernels ({', '.join(sorted(missing))}): {', '.join(loaded)} "
            "already imported; import gompst.kernels first (or set GOMPST_CPU_KERNELS=native)"
        )
    os.environ.update(missing)
    return True
