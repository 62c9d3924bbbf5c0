"""Global options (--threads, --backend, --max-memory) before or after the command name (issue 21)."""

import os

import pytest

from redkin.cli import build_parser, main
from redkin.cli import machine as cli_machine
from redkin.errors import MEMORY_ENV
from redkin.kernels import backend as kernels

GLOBAL = ("--threads", "--backend", "--max-memory")


@pytest.fixture
def settings(monkeypatch):
    """What `redkin models` runs with: (backend, threads, $REDKIN_MAX_MEMORY) seen inside the command."""
    seen = []

    def spy(args):
        seen.append((kernels.backend(), kernels.threads(), os.environ.get(MEMORY_ENV)))
        return 0

    monkeypatch.setattr(cli_machine, "cmd_models", spy)
    monkeypatch.delenv("REDKIN_BACKEND", raising=False)
    monkeypatch.delenv("REDKIN_THREADS", raising=False)
    monkeypatch.delenv(MEMORY_ENV, raising=False)
    yield seen
    kernels.set_backend(None)
    kernels.set_threads(None)


def test_after_the_command_works_as_before_it(settings):
    values = ["--backend", "numpy", "--threads", "1", "--max-memory", "64M"]
    assert main([*values, "models"]) == 0
    assert main(["models", *values]) == 0
    assert settings[0] == settings[1] == ("numpy", 1, str(64 * 2**20))


def test_an_option_given_only_before_is_kept_and_after_replaces_before(settings):
    assert main(["--backend", "numpy", "--threads", "1", "models", "--max-memory", "1G"]) == 0
    assert settings[-1] == ("numpy", 1, str(2**30))  # the command's parser leaves the values before it alone
    assert main(["--backend", "numpy", "models", "--backend", "numba"]) == 0
    assert settings[-1][0] == "numba"


@pytest.mark.parametrize("argv", [["simulate", "workspace", "A"], ["simulate", "trajectory", "A"], ["gfni", "A"],
                                  ["sweep", "B", "--out", "s"], ["reproduce"]])
def test_every_command_parser_takes_them(argv):
    args = build_parser().parse_args([*argv, "--threads", "3", "--backend", "numpy", "--max-memory", "2G"])
    assert (args.threads, args.backend, args.max_memory) == (3, "numpy", 2 * 2**30)
    args = build_parser().parse_args(argv)
    assert (args.threads, args.backend, args.max_memory) == (None, None, None)


def test_gfni_with_the_backend_after_the_model(capsys):
    """`redkin gfni B --backend numpy` was refused ("unrecognized arguments"); it is `redkin --backend numpy gfni B`."""
    try:
        assert main(["--backend", "numpy", "gfni", "B", "--step", "0.1", "--json"]) == 0
        before = capsys.readouterr()
        assert main(["gfni", "B", "--step", "0.1", "--json", "--backend", "numpy"]) == 0
        after = capsys.readouterr()
    finally:
        kernels.set_backend(None)
    assert after.out == before.out and '"gfni": ' in after.out and after.err == before.err


def test_a_bad_value_after_the_command_names_the_command(capsys):
    with pytest.raises(SystemExit) as exit_:  # argparse ends the run itself, exit 2
        main(["models", "--threads", "0"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("redkin models: error: argument --threads: expected an integer >= 1, got '0'")


@pytest.mark.parametrize("argv", [["--help"], ["gfni", "--help"], ["simulate", "workspace", "--help"], ["models", "--help"]])
def test_help_lists_each_global_option_once(capsys, argv):
    with pytest.raises(SystemExit):
        build_parser().parse_args(argv)
    text = capsys.readouterr().out
    listed = [line.split()[0] for line in text.splitlines() if line.startswith("  --")]
    for option in GLOBAL:
        assert listed.count(option) == 1, (option, text)
    assert "global options (before or after COMMAND):" in text


def test_a_value_that_starts_with_a_dash_is_shown_with_its_own_option(capsys):
    # argparse reads '-5G' as an option; the hint names the option the user typed, not --pose
    with pytest.raises(SystemExit) as exit_:
        main(["--max-memory", "-5G", "gfni", "B"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "argument --max-memory: expected one argument" in err and "e.g. --max-memory=-0.1 " in err
