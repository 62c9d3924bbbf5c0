"""Gaps found by a self-chosen (non-blind) mutation sample before the blind one of issue 20
(benchmarks/mutation.py --modules newer --sample 70 --seed 11): each test names the mutant it kills."""

import numpy as np
import pytest

from redkin.errors import InputError
from redkin.io import load_model, model_from_toml, model_to_toml


def test_simulate_workspace_refuses_an_unknown_mode_string():
    # monte_carlo.simulate_workspace: `not isinstance(mode, str) or mode not in MODES` ('or' -> 'and'
    # lets any string through and the run goes on as the default mode)
    from redkin.analysis.monte_carlo import simulate_workspace

    B = load_model("B")
    window = (B.workspace.lower, B.workspace.upper)
    with pytest.raises(InputError, match=r"^mode: expected one of hybrid, all-position, got 'bogus'"):
        simulate_workspace(B, window, n_poses=2, n_draws=2, mode="bogus")


def test_a_quoted_window_name_is_shown_cut_to_forty_characters():
    # io._key: a table key that is not a plain name is shown as the file writes it, cut to 40
    # characters (show(k, 40): the first 37 characters and "..."); 40 -> 41 shows one more
    key = "a window name with spaces that runs well past forty characters"
    text = model_to_toml(load_model("B")) + f'\n[windows."{key}"]\nlower = 1.0\n'
    with pytest.raises(InputError) as exc:
        model_from_toml(text, "f.toml")
    quoted = '"' + key
    assert "windows." + quoted[:37] + "..." in str(exc.value)
    assert "windows." + quoted[:38] not in str(exc.value)


def test_a_pose_last_motion_of_the_xyzrxryrz_description_runs_the_compiled_newton(monkeypatch):
    # chains.motion.DerivedMotion._solve_fast_T: the compiled Newton serves the XYZRxRyRz
    # description ('is' -> 'is not' sends it to the NumPy loop, same numbers, 10x slower)
    from redkin.chains import motion
    from redkin.kernels.backend import compiled

    model = load_model("3-PRS-UPS")
    dm = getattr(model.parameterisation, "motion", None)
    if not isinstance(dm, motion.DerivedMotion) or not dm.fast or not compiled():
        pytest.skip("needs derived motion and the numba backend")
    calls = []
    real = motion.DerivedMotion._solve_fast_compiled_T

    def spy(self, *a, **k):
        calls.append(1)
        return real(self, *a, **k)

    monkeypatch.setattr(motion.DerivedMotion, "_solve_fast_compiled_T", spy)
    p = np.array([model.workspace.lower + 0.5 * (model.workspace.upper - model.workspace.lower)]).T
    dm._solve_fast_T(p, 1e-12, 50)
    assert calls, "the compiled pose-last Newton did not run"
