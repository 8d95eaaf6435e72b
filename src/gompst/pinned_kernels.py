"""Importing this module pins the CPU math kernels (:func:`gompst.kernels.pin_cpu_kernels`).

The first import of every stage script (``tests/test_kernels.py`` checks it), so a stage run as
a program pins before numpy or torch loads. Imported into a process that has loaded them
already (a test importing a stage module), it leaves that process's kernels as they are.
"""

import logging

from gompst.kernels import KernelPinError, pin_cpu_kernels

try:
    pin_cpu_kernels()
except KernelPinError as exc:
    logging.getLogger(__name__).debug("CPU kernels not pinned in this process: %s", exc)
