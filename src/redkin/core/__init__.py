"""Numeric kernels on plain NumPy arrays (no model, no I/O).

Everything here is batched over leading axes: a function documented for
``(..., 3, 3)`` accepts any number of leading pose axes.
"""
