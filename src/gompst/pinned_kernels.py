"""Importing this module pins the CPU math kernels (:func:`gompst.kernels.pin_cpu_kernels`).

The first import of every stage script, before numpy or torch is loaded; raises
:class:`gompst.kernels.KernelPinError` when it comes too late.
"""

from gompst.kernels import pin_cpu_kernels

pin_cpu_kernels()
