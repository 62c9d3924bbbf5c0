"""Optimum design: design problems over a model's design variables and their optimisers (Eq. 30).

``problem`` holds the paper's :class:`DesignProblem` on the lambda family, the general
:class:`ModelDesignProblem` of a model file's [design] table (:func:`design_problem`),
:func:`optimize_design` and the memory estimates; ``variables`` applies a model's
[design.variables] to the model object (:class:`DesignVariables`: every path resolved once, and a
batched implementation of the same edits for distance legs). A design is evaluated through
:mod:`redkin.analysis` (GFNI of the built model); this layer imports the analyses, ``io`` (the paths
name model-file numbers, and a refused design reads as a model-file error), ``model`` and the layers
below, never ``render``, ``report`` or the command line. The public names of ``problem`` and
``variables`` are re-exported here (``from redkin.design import design_problem, optimize_design``);
private ones are imported from their module.
"""

from .problem import (
    COMPILED_DESIGN_BYTES_PER_SAMPLE, COMPILED_DESIGN_OVERHEAD, DESIGN_BATCH_SAMPLES, INFEASIBLE, LAMBDA0,
    LAMBDA_PAPER, MAX_ITERATIONS, DesignProblem, DesignResult, ModelDesignProblem, derived_name, design_bytes,
    design_bytes_per_sample, design_problem, flatness, optimize_design,
)
from .variables import ALONG_LINE_TOL, DesignVariables, design_form, path_targets, rotate_targets, rotation_about

__all__ = ["LAMBDA0", "LAMBDA_PAPER", "derived_name", "INFEASIBLE", "MAX_ITERATIONS", "DESIGN_BATCH_SAMPLES",
           "COMPILED_DESIGN_BYTES_PER_SAMPLE", "COMPILED_DESIGN_OVERHEAD", "design_bytes_per_sample", "design_bytes",
           "DesignProblem", "DesignResult", "optimize_design", "flatness", "ModelDesignProblem", "design_problem",
           "DesignVariables", "design_form", "path_targets", "rotate_targets", "rotation_about", "ALONG_LINE_TOL"]
