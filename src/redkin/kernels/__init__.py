"""Array kernels of the hot paths, compiled with numba, and the switch that selects them.

The kernels know no model: they take arrays (geometry, poses, Jacobians) and return arrays. The
NumPy implementations in ``kinematics``, ``forward``, ``indices``, ``workspace`` and ``monte_carlo`` stay the
reference; tests hold the two equal. ``backend.py`` decides which one runs.
"""

from .backend import compiled, hot_path, set_backend, set_threads, threads

__all__ = ["compiled", "hot_path", "set_backend", "set_threads", "threads"]
