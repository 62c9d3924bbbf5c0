"""Optimum design: design problems over a model's design variables and their optimisers (Eq. 30).

``problem`` holds the paper's :class:`DesignProblem` on the lambda family, the general
:class:`ModelDesignProblem` of a model file's [design] table, :func:`optimize_design` and the
memory estimates. A design is evaluated through :mod:`redkin.analysis` (GFNI of the built model);
this layer imports the analyses, ``model`` and the layers below, never ``render``, ``report`` or
the command line. The public names of ``problem`` are re-exported here
(``from redkin.design import DesignProblem, optimize_design``); private ones are imported from it.
"""

from .problem import (
    COMPILED_DESIGN_BYTES_PER_SAMPLE, COMPILED_DESIGN_OVERHEAD, DESIGN_BATCH_SAMPLES, INFEASIBLE, LAMBDA0,
    LAMBDA_PAPER, MAX_ITERATIONS, DesignProblem, DesignResult, ModelDesignProblem, derived_name, design_bytes,
    design_bytes_per_sample, flatness, optimize_design,
)

__all__ = ["LAMBDA0", "LAMBDA_PAPER", "derived_name", "INFEASIBLE", "MAX_ITERATIONS", "DESIGN_BATCH_SAMPLES",
           "COMPILED_DESIGN_BYTES_PER_SAMPLE", "COMPILED_DESIGN_OVERHEAD", "design_bytes_per_sample", "design_bytes",
           "DesignProblem", "DesignResult", "optimize_design", "flatness", "ModelDesignProblem"]
