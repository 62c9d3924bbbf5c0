"""``redkin study`` / ``redkin reproduce``: the whole study of any models, and the paper's study of
A and B with its comparison columns, written as a self-contained report (outer shell)."""

from .paper import run_study  # noqa: F401
from .study import STEP_NAMES, run_models_study  # noqa: F401
