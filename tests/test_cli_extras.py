"""Without the optional 'explore' extra (README's first line installs only '.[sim]'), redkin sweep
and atlas say which extra to install (exit 2), never 'internal error' (exit 3)."""

import sys

import pytest

from redkin.cli import main


@pytest.mark.parametrize(
    "argv, missing",
    [
        (["sweep", "B", "--out", "{tmp}/B.zarr", "--designs", "4"], "zarr"),  # the store comes before the cluster
        (["atlas", "{tmp}", "--out", "{tmp}/atlas"], "zarr"),
    ],
)
def test_missing_explore_extra_is_a_one_line_hint(argv, missing, tmp_path, monkeypatch, capsys):
    for name in ("dask", "distributed", "zarr", "pymoo"):
        monkeypatch.setitem(sys.modules, name, None)  # import fails with ModuleNotFoundError(name=...)
    monkeypatch.delenv("REDKIN_DEBUG", raising=False)
    code = main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"needs {missing}" in err and "pip install 'redkin[explore]'" in err
    assert "internal error" not in err and len(err.strip().splitlines()) == 1


def test_a_missing_module_of_no_extra_is_still_a_bug(tmp_path, monkeypatch, capsys):
    import redkin.cli as cli

    def boom(args):
        import redkin_no_such_module  # noqa: F401

    monkeypatch.setattr(cli, "_run", boom)
    monkeypatch.delenv("REDKIN_DEBUG", raising=False)
    assert main(["models"]) == 3
    assert "internal error: ModuleNotFoundError" in capsys.readouterr().err


def test_optimize_maxiter_help_says_per_restart(capsys):
    """optimize_design's local method restarts Nelder-Mead (up to 6 times) with --maxiter each:
    `--maxiter 20` gave 362 evaluations, which the help must not call 'iterations'."""
    import inspect

    import redkin.design as design

    assert "restarts=6" in inspect.getsource(design.optimize_design)  # the behaviour the help describes
    with pytest.raises(SystemExit):
        main(["optimize", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "iterations per restart" in text and "up to 6 restarts" in text
