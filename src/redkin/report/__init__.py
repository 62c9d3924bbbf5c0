"""``redkin reproduce``: the paper's study as one run, written as a report (outer shell)."""

from .study import run_study  # noqa: F401
