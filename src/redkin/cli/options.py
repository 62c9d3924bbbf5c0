"""How the command line is declared: the parser class, the argparse value types, and every option
shared by several commands, each with its help text written once.

Global options (:func:`add_global_options`) are accepted before or after the command name: the
top-level parser holds them with their defaults, and every command's parser gets them from a parent
parser whose defaults are ``argparse.SUPPRESS``, so a value given after the command replaces one
given before it and an absent one leaves it alone.
"""

from __future__ import annotations

import argparse
import re

from .. import validate
from ..errors import MEMORY_ENV, MEMORY_OPTION, InputError, parse_size
from ..outputs import OVERWRITE_OPTION

MODEL_HELP = "a shipped model name (redkin models lists them) or a TOML model file"
MODELS_HELP = "one or more shipped model names or TOML model files"
DESIGN_MODEL_HELP = "a model with a [design.variables] table (e.g. B)"
JSON_HELP = "print one JSON object instead of text (+inf as null)"
POSE_HELP = "the model's independent coordinates, comma-separated (SI units, rad)"
STEP_HELP = "grid step(s) in pose units (default: the model's)"
PLOT_HELP = "PNG (or PDF, SVG) file (default {})"
TRAJECTORY_HELP = "NAME of the model's [trajectories] or FILE.csv (header t and the model's coordinate names)"
GLOBAL_TITLE = "global options (before or after COMMAND)"


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``redkin fk: error: ... (see redkin fk --help)``), exit 2."""

    def error(self, message):
        message = " ".join(str(message).split())
        if message.endswith("expected one argument"):  # argparse took '-0.1,...' for an option
            option = re.match(r"argument (--[\w-]+)", message)
            option = option.group(1) if option else "--pose"
            message += f"; a value that starts with '-' is written with '=', e.g. {option}=-0.1" + (",0,0" if option == "--pose" else "")
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


# ----------------------------------------------------------------- value types


def validated(parse, option: str):
    """An argparse type from a check of :mod:`redkin.validate`: its InputError as argparse's one line
    (``argument --poses: expected an integer in 1..10**7, got '3.0'``)."""

    def typed(text: str):
        try:
            return parse(text)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc).removeprefix(f"{option}: ")) from None

    typed.__name__ = option  # argparse names the type in its "invalid ... value" message
    return typed


#: --tol: a tolerance [m], a finite number in (0, 1e-2].
tolerance_type = validated(
    lambda text: validate.positive_number(validate.number_text(text, "--tol", "m"), "--tol", "m", 1e-2), "--tol")


def count_type(option: str, maximum: int | None = None):
    """The type of ``option``: a count in 1..maximum (:func:`redkin.validate.count_text`; None: the
    bound is the library's, checked where the value is used)."""
    return validated(lambda text: validate.count_text(text, option, 1, maximum), option)


#: --seed: a seed in 0..2**63-1 (:func:`redkin.validate.seed_text`).
seed_type = validated(lambda text: validate.seed_text(text, "--seed"), "--seed")


def size_type(text: str) -> int:
    """A memory size such as 512M or 4G [bytes] (:func:`redkin.errors.parse_size`)."""
    try:
        return parse_size(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix(f"{MEMORY_OPTION}: ")) from None


#: --threads: a thread count >= 1.
thread_count_type = validated(lambda text: validate.count_text(text, "--threads", 1, None), "--threads")


# ----------------------------------------------------------------- shared options


def add_global_options(parser: argparse.ArgumentParser, default=None) -> None:
    """--threads, --backend (the compiled hot paths, :mod:`redkin.kernels.backend`) and --max-memory,
    in their own group; ``default`` is theirs (``argparse.SUPPRESS`` on a command's parser)."""
    group = parser.add_argument_group(GLOBAL_TITLE)
    group.add_argument("--threads", type=thread_count_type, metavar="N", default=default,
                       help="worker threads of the compiled kernels (default $REDKIN_THREADS, else every available core)")
    group.add_argument("--backend", choices=("numba", "numpy"), default=default,
                       help="numba: the compiled kernels (default, or $REDKIN_BACKEND); numpy: the NumPy reference path")
    group.add_argument(MEMORY_OPTION, type=size_type, metavar="SIZE", default=default,
                       help=f"refuse a request needing more memory than SIZE, e.g. 512M, 4G "
                            f"(default ${MEMORY_ENV}, else half the machine's memory)")


def _global_parent() -> argparse.ArgumentParser:
    parent = argparse.ArgumentParser(add_help=False)
    add_global_options(parent, argparse.SUPPRESS)  # absent after the command: the value before it stays
    return parent


def add_command(subparsers, name: str, func, help_text: str, description: bool = True) -> argparse.ArgumentParser:
    """The parser of command ``name`` (running ``func(args) -> exit status``; None for a command that
    only holds subcommands), with the global options."""
    p = subparsers.add_parser(name, help=help_text, parents=[_global_parent()],
                              **({"description": help_text} if description else {}))
    if func is not None:
        p.set_defaults(func=func)
    return p


def model_argument(p, help_text: str = MODEL_HELP) -> None:
    p.add_argument("model", help=help_text)


def models_argument(p, help_text: str = MODELS_HELP) -> None:
    p.add_argument("models", nargs="+", metavar="MODEL", help=help_text)


def json_option(p, help_text: str = JSON_HELP) -> None:
    p.add_argument("--json", action="store_true", help=help_text)


def overwrite_option(p) -> None:
    p.add_argument(OVERWRITE_OPTION, action="store_true",
                   help="replace an existing output file or a non-empty directory that redkin did not write")


def seed_option(p, help_text: str) -> None:
    p.add_argument("--seed", type=seed_type, default=0, help=help_text)


def grid_options(p) -> None:
    """--step and --window of the grid commands (workspace, gfni, plot-lfni)."""
    p.add_argument("--step", help=STEP_HELP)
    p.add_argument("--window", help="window size per coordinate (default: the model's)")
