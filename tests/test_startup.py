"""Instant start (issue 23): what a command loads, and the small calls that skip numba.

A small call on a path whose compiled kernel repeats the NumPy reference's operations runs the reference
while numba is not loaded (:func:`redkin.kernels.backend.compiled_for`), so ``redkin info`` and ``redkin
lfni`` answer without numba's import and cache load. That is only sound where the two paths agree bit
for bit: the tests below hold them equal on every shipped model whose small calls are routed (n <= 3:
the kinematic state, E(S) and LFNI, reachability), at poses inside the box, beyond it and at NaN (the n = 6
models' small grids: tests/test_first_run.py). Structural
facts are checked in fresh processes: the parser and ``--help`` import no numba, SciPy or model, a
one-pose ``info`` / ``lfni`` of A or 3-PRS-UPS imports no numba, a large call does.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import redkin
from redkin.analysis import indices, kinematics, workspace
from redkin.io import shipped_models
from redkin.kernels import backend, set_backend

pytest.importorskip("numba")

#: The shipped models whose small calls take the reference: every one with n <= 3.
ROUTED = [name for name in shipped_models() if redkin.load_model(name).n <= 3]


def equal(a, b) -> bool:
    """Bit for bit: equal values, NaN at the same places, the same sign of zero."""
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind != "f":
        return np.array_equal(a, b)
    number = ~np.isnan(a)
    return np.array_equal(a, b, equal_nan=True) and np.array_equal(np.signbit(a[number]), np.signbit(b[number]))


def poses(model, count=60, seed=23):
    """Poses of the box and 30 % beyond it on each side, the nominal pose first."""
    ws = model.workspace
    lo, hi = np.asarray(ws.lower), np.asarray(ws.upper)
    P = np.random.default_rng(seed).uniform(lo - 0.3 * (hi - lo), hi + 0.3 * (hi - lo), (count, model.n))
    P[0] = model.nominal_pose()
    return P


def both(fn):
    """fn() on the NumPy reference, then on the compiled kernels (numba is imported in this process, so
    small calls take the kernels: compiled_for is compiled() here)."""
    out = []
    for name in ("numpy", "numba"):
        set_backend(name)
        try:
            assert backend.compiled_for(1) == (name == "numba")
            out.append(fn())
        finally:
            set_backend(None)
    return out


@pytest.mark.parametrize("name", ROUTED)
def test_small_calls_equal_the_reference_bit_for_bit(name):
    model = redkin.load_model(name)
    P = poses(model)
    ref, new = both(lambda: indices.local_indices(model, P))
    for field in ("E", "E_dir", "lfni", "argmin", "reason_code"):
        assert equal(getattr(ref, field), getattr(new, field)), field
    ref, new = both(lambda: workspace.evaluate_poses(model, P))
    for field in ("reason", "q", "stroke_violated", "reachable"):
        assert equal(getattr(ref, field), getattr(new, field)), field
    for field in ("E", "E_dir", "lfni", "argmin", "reason_code"):
        assert equal(getattr(ref.indices, field), getattr(new.indices, field)), field
    # one pose a call, as the command line asks: the reference's einsum sums a single pose its own way
    # (indices._counterpart_errors_n3_T sums det in the kernel's order for that reason)
    for i in range(0, len(P), 6):
        ref, new = both(lambda: indices.local_indices(model, P[i]))
        for field in ("E", "E_dir", "lfni", "argmin", "reason_code"):
            assert equal(getattr(ref, field), getattr(new, field)), (field, i)
    pT = P.T.copy()
    pT[:, 5] = np.nan
    ref, new = both(lambda: kinematics.kinematic_state_T(model, pT))
    for key in ("r", "R", "J_r", "J_w", "q", "J_b", "J_t"):
        assert equal(ref[key], new[key]), key


def run(code: str) -> dict:
    """The JSON that ``code`` prints, run in a fresh interpreter on this checkout's redkin."""
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(redkin.__file__)))
    env.pop("REDKIN_BACKEND", None)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.splitlines()[-1])


HEAVY = ("numba", "numpy", "scipy", "redkin.analysis", "redkin.model", "redkin.chains")
LOADED = f"import json, sys; print(json.dumps({{k: k in sys.modules for k in {HEAVY!r}}}))"


def test_the_parser_loads_no_model_and_no_numba():
    """--help: the parser alone (NumPy comes with the objectives' names of sweep and pareto, ~0.1 CPU-s)."""
    loaded = run("import contextlib, io\nfrom redkin.cli import build_parser, main\nbuild_parser()\n"
                 "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n    main(['--help'])\n" + LOADED)
    assert not any(loaded[k] for k in HEAVY if k != "numpy")


@pytest.mark.parametrize("argv", [["info", "A"], ["info", "3-PRS-UPS"], ["lfni", "A", "--pose", "0.6,0.01,-0.1"],
                                  ["lfni", "4-RRR", "--pose", "0.02,-0.01,0.1"]])
def test_a_one_pose_command_imports_no_numba(argv):
    loaded = run("import contextlib, io\nfrom redkin.cli import main\n"
                 f"with contextlib.redirect_stdout(io.StringIO()):\n    assert main({argv!r}) == 0\n" + LOADED)
    assert loaded["numpy"] and not loaded["numba"] and not loaded["scipy"]


def test_the_help_shows_the_fk_tolerance_of_the_library():
    from redkin.analysis.single_pose import FK_CHECK_TOL
    from redkin.cli.kinematics import FK_TOL_TEXT

    assert FK_TOL_TEXT == f"{FK_CHECK_TOL:g}"


def test_a_model_with_n_6_answers_one_pose_without_numba():
    """hexa8 (distance legs, n = 6): its state and E(S) equal the reference's bit for bit (issue 23), so one
    pose takes the reference without loading numba, and prints what the kernels print."""
    code = ("import contextlib, io, json, sys\n{pre}from redkin.cli import main\nout = io.StringIO()\n"
            "with contextlib.redirect_stdout(out):\n    assert main(['lfni', 'hexa8', '--pose', '0.01,0.02,0.5,0.01,0.02,0.03']) == 0\n"
            "print(json.dumps({{'numba': 'numba' in sys.modules, 'text': out.getvalue()}}))")
    reference, kernels = run(code.format(pre="")), run(code.format(pre="import numba\n"))
    assert not reference["numba"] and kernels["numba"]
    assert reference["text"] == kernels["text"] and "E(S)" in reference["text"]


@pytest.mark.parametrize("name", ["3-PRS-UPS", "A"])
def test_a_first_gfni_of_a_small_grid_imports_no_numba_and_prints_what_the_kernels_print(name):
    """`redkin gfni` of a model with n <= 3 on its own grid (1215 / 1331 poses): the LFNI, the determinant
    signs of the crossing check and the window maxima equal the kernels' bit for bit, so the first run
    takes the reference (a cold 3-PRS-UPS compiled ~10 s for it) and its JSON is the kernels' byte for byte."""
    code = ("import contextlib, io, json, sys\n{pre}from redkin.cli import main\nout = io.StringIO()\n"
            f"with contextlib.redirect_stdout(out):\n    assert main(['gfni', {name!r}, '--json']) == 0\n"
            "print(json.dumps({{'numba': 'numba' in sys.modules, 'text': out.getvalue()}}))")
    reference, kernels = run(code.format(pre="")), run(code.format(pre="import numba\n"))
    assert not reference["numba"] and kernels["numba"]
    assert reference["text"] == kernels["text"] and json.loads(reference["text"])["gfni"] > 0


def test_a_large_call_loads_the_kernels_and_the_budget_ends_the_reference_path():
    loaded = run("import numpy as np\nfrom redkin import load_model\nfrom redkin.analysis.indices import local_indices\n"
                 "from redkin.kernels import backend\nB = load_model('B')\n"
                 "local_indices(B, np.tile(B.nominal_pose(), (backend.SMALL_POSES, 1)))\n" + LOADED)
    assert loaded["numba"]
    # one-pose calls: the reference until the budget is spent (each call counts SMALL_CALL_POSES), then the kernels
    counted = run("import json, sys\nfrom redkin import load_model\nfrom redkin.analysis.indices import local_indices\n"
                  "from redkin.kernels import backend\nB = load_model('B')\np = B.nominal_pose()\ncalls = 0\n"
                  "while 'numba' not in sys.modules and calls < 10**4:\n    local_indices(B, p)\n    calls += 1\n"
                  "print(json.dumps({'calls': calls, 'limit': backend.SMALL_BUDGET // backend.SMALL_CALL_POSES}))")
    assert 100 < counted["calls"] <= counted["limit"]
