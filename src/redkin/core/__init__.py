"""Numeric kernels on plain NumPy arrays (no model, no I/O).

Layout: the kernels here and the ``_T`` kernels of :mod:`redkin.analysis.kinematics` work
*pose-last* (structure of arrays): a batch of N poses is ``p (n, N)``, rotations
``R (3, 3, N)``, leg vectors ``(m, 3, N)``, Jacobians ``(m, n, N)``. Every
element-wise formula then runs on contiguous rows of N numbers, which is about
eight times faster in NumPy than the same formula on ``(N, 3, 3)`` stacks. The
public API converts to and from the usual pose-first ``(..., n)`` layout.
"""
