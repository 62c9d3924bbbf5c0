"""Issue 20 follow-up: a fresh-eyes trial of main (model-file key bounds, legs as a set, derived
names, an early Ctrl-C, the physics verdict's skipped criteria, wording)."""
import re
import time
from pathlib import Path

import pytest

import redkin
from redkin import io
from redkin.io import ModelFileError, load_model

SHIPPED = Path(redkin.__file__).parent / "models"


def _with_source(tmp_path, line, name="m.toml"):
    text = (SHIPPED / "4-RRR.toml").read_text()
    assert re.search(r"(?m)^source = ", text)
    path = tmp_path / name
    path.write_text(re.sub(r'(?m)^source = .*$', lambda _: line, text, count=1))
    return path


@pytest.mark.parametrize("line", [
    'source = "Table 2 of https://x.org/paper.v1.2.3.4.5.6.7.8.pdf"',
    "source = 'Table 2 of https://x.org/paper.v1.2.3.4.5.6.7.8.pdf'",
    'source = """Table 2 of\nhttps://x.org/paper.v1.2.3.4.5.6.7.8.pdf\na.b.c.d.e.f.g.h.i = 1\n[a.b.c.d.e.f.g.h.i]"""',
    "source = '''Table 2 of\na.b.c.d.e.f.g.h.i.j = 1'''",
    'source = "x" # see a.b.c.d.e.f.g.h.i = 1',
    'source = "x"\n"a.b.c.d.e.f.g.h.i" = 1',
])
def test_dots_inside_strings_and_quoted_keys_are_not_key_parts(tmp_path, line):
    path = _with_source(tmp_path, line)
    if '"a.b.c.d.e.f.g.h.i" = 1' in line:  # a valid key, refused for its field, not its parts
        with pytest.raises(ModelFileError, match="unknown field"):
            load_model(path)
    else:
        assert load_model(path).m == 4


@pytest.mark.parametrize("line, shown", [
    ('source = "x"\na.b.c.d.e.f.g.h.i = 1', "a.b.c.d.e.f.g.h.i"),
    ('source = "x"\n[a.b."c.d".e.f.g.h.i.j]', 'a.b."c.d".e.f.g.h.i.j'),
    ('source = "x"\n[[a . b.c.d.e.f.g.h.i]]', "a . b.c.d.e.f.g.h.i"),
    ('source = "x"\nt = { x = 1, a.b.c.d.e.f.g.h.i = 2 }', "a.b.c.d.e.f.g.h.i"),
])
def test_nine_part_keys_and_headers_are_still_refused(tmp_path, line, shown):
    path = _with_source(tmp_path, line)
    n = (SHIPPED / "4-RRR.toml").read_text().split("\n").index(
        next(x for x in (SHIPPED / "4-RRR.toml").read_text().split("\n") if x.startswith("source = "))) + 2
    with pytest.raises(ModelFileError, match=rf"m.toml: line {n}: a dotted key of more than 8 parts \(.{{0,2}}{re.escape(shown.split(chr(34))[0])}"):
        load_model(path)


def test_the_key_scan_stays_linear_on_unclosed_strings():
    for text in ['"""\\"' * 200_000, "'" * 900_000, '"' * 900_000, "a." * 400_000, 'x = [' + '"a",' * 250_000 + ']']:
        t0 = time.thread_time()  # this thread's CPU: not the wall clock of a loaded machine, nor threads left running
        try:
            io.check_text_bounds(text, "x.toml")
        except ModelFileError:
            pass
        assert time.thread_time() - t0 < 1.0


# --- 2. legs given as a set (iterates sorted, not in the order of the lengths) ---------------------

def test_unordered_legs_are_refused_and_arrays_accepted():
    import numpy as np
    import redkin
    from redkin import validate
    from redkin.errors import InputError
    B = redkin.load_model("B")
    p = np.array([0.6, 0.05, 0.1])
    q = redkin.inverse_kinematics(B, p)[0]
    legs = [2, 0, 3]  # as a set it iterates 0, 2, 3: the lengths of 2, 0, 3 read for 0, 2, 3
    sol = redkin.forward_kinematics(B, q[legs], legs=legs, start=p + 0.01)
    assert bool(sol.success) and np.allclose(sol.p, p, atol=1e-9)
    sol = redkin.forward_kinematics(B, q[legs], legs=np.array(legs), start=p + 0.01)
    assert bool(sol.success) and np.allclose(sol.p, p, atol=1e-9)
    for unordered in (set(legs), frozenset(legs), dict.fromkeys(legs), dict.fromkeys(legs).keys()):
        with pytest.raises(InputError, match=r"^legs: expected distinct 0-based leg indices in 0\.\.3 \(a list or tuple of integers"):
            redkin.forward_kinematics(B, q[legs], legs=unordered, start=p + 0.01)
        with pytest.raises(InputError, match="a list or tuple of integers"):
            validate.legs_subset(unordered, 4)
    assert validate.legs_subset(np.array(legs, dtype=np.int32), 4) == (2, 0, 3)
    assert sorted(validate.legs_subset({2, 0}, 4, ordered=False)) == [0, 2]  # force legs: order means nothing
    with pytest.raises(InputError, match="no order"):
        validate.legs_subset({2: 1}, 4, ordered=False)


# --- 12. study's optimum of a model named near the 64-character limit ------------------------------

def _rk(*args, cwd, timeout=120, **kw):
    import os
    import subprocess
    import sys
    env = dict(os.environ, PYTHONPATH=str(Path(redkin.__file__).parents[1]))
    return subprocess.run([sys.executable, "-m", "redkin.cli", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout, **kw)


def test_study_optimum_of_a_long_named_model_is_a_valid_model(tmp_path):
    name = "R" * 60
    text = re.sub(r'(?m)^name = .*$', f'name = "{name}"', (SHIPPED / "4-RRR.toml").read_text(), count=1)
    (tmp_path / "long.toml").write_text(text)
    run = _rk("study", "long.toml", "--quick", "--steps", "optimize", "--out", "st", cwd=tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "failed" not in run.stdout and "ModelError" not in run.stdout + run.stderr
    optimum = load_model(tmp_path / "st" / f"optimum_{name}.toml")
    assert len(optimum.name) == 64 and optimum.name.endswith("-optimum") and optimum.name.startswith("R" * 40)


# --- 8. Ctrl-C while the command line is still importing -----------------------------------------

def _default_sigint():
    import signal
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # as from a shell: not ignored, not pytest's handler
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _numpy_loading(pid: int) -> bool:
    """Whether process ``pid`` has mapped NumPy's core extension (it is importing redkin's dependencies)."""
    try:
        with open(f"/proc/{pid}/maps") as fh:
            return "_multiarray_umath" in fh.read()
    except OSError:
        return True  # ended already


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc to see the child's imports")
@pytest.mark.parametrize("sig_name", ["SIGINT", "SIGTERM"])
def test_a_signal_during_the_first_imports_is_one_line_not_a_traceback(tmp_path, sig_name):
    """The signal lands once NumPy's extension is mapped (redkin's code is running its imports, not
    the interpreter's own startup, which no program can guard), then 0.02 .. 0.3 s later."""
    import os
    import signal
    import subprocess
    import sys
    sig = getattr(signal, sig_name)
    env = dict(os.environ, PYTHONPATH=str(Path(redkin.__file__).parents[1]))
    bad = []
    for delay in (0.0, 0.0, 0.0, 0.01, 0.02, 0.04, 0.08, 0.15, 0.3):
        proc = subprocess.Popen([sys.executable, "-m", "redkin.cli", "models"], cwd=tmp_path, env=env, text=True,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, preexec_fn=_default_sigint)
        t0 = time.monotonic()
        while not _numpy_loading(proc.pid) and time.monotonic() - t0 < 30:
            time.sleep(0.001)
        time.sleep(delay)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        if "Traceback" in err or proc.returncode not in (0, 128 + sig):
            bad.append((delay, proc.returncode, err[-300:]))
        elif proc.returncode:
            assert err.strip().splitlines()[-1] in ("redkin: interrupted", "redkin: terminated", "redkin models: interrupted",
                                                    "redkin models: terminated"), err
    assert not bad, bad


def test_import_redkin_is_light_and_its_public_names_load_on_use():
    import subprocess
    import sys
    code = ("import sys, redkin; heavy = [m for m in ('numpy', 'redkin.model', 'redkin.analysis.kinematics') if m in sys.modules]; "
            "assert not heavy, heavy; from redkin import load_model, local_indices, mobility; "
            "assert callable(redkin.mobility) and redkin.load_model is load_model; import redkin.analysis.mobility as m; "
            "assert redkin.mobility is m.mobility; assert set(redkin.__all__) <= set(dir(redkin)); assert redkin.io.load_model is load_model; "
            "assert not hasattr(redkin, 'nope'); print('ok')")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         env={**__import__("os").environ, "PYTHONPATH": str(Path(redkin.__file__).parents[1])})
    assert run.stdout.strip() == "ok", run.stderr


# --- d. the physics verdict names the printed criteria it did not judge ---------------------------

def _physics_report(samples):
    """A hand-made report (dict form, as tests/test_issue20_signals.py): every judged figure within its bound."""
    kin = {"poses": 3, "max_position_error_m": 1e-15, "max_rotation_error_rad": 1e-15, "max_closure_error_m": 1e-15,
           "max_ik_error": 1e-9, "unsolved": 0, "unstable": 0, "not_at_rest": 0, "warnings": {},
           "settle_ms_mean": 1.0, "settle_ms_max": 2.0}

    def chain(n):
        return {"samples": n, "max_rel_error_vs_exact_fk": 1e-11, "max_rel_error_vs_linear": 1e-4, "rms_length_m": 1e-4,
                "lfni_predicted_rms_length_m": 1e-4, "simulated_over_predicted": 1.5, "sampling_rel_se": 0.01,
                "max_position_error_m": 1e-15, "max_rotation_error_rad": 1e-15}
    return {"mobility": {"engine_dof": 3, "redkin_dof": 3, "same_twist_system": True, "n": 3},
            "kinematics": {"gravity_off": dict(kin), "gravity_on": dict(kin)},
            "hybrid": {"chains": {f"chain {i + 1}": chain(n) for i, n in enumerate(samples)}, "fk_failures": 0,
                       "invalid_samples": 0, "unsolved_poses": 0, "warnings": {}, "poses": 1, "draws": 2,
                       "all_position": {"samples": 2, "max_rel_error_vs_least_squares": 1e-3, "rms_length_m": 1e-4,
                                        "internal_force_rms_N": 1.0, "internal_force_max_N": 2.0},
                       "best_hybrid_chain_simulated": "chain 1", "best_hybrid_chain_by_lfni": "chain 1",
                       "winner": "hybrid, chain 1 in force control"},
            "engine_warnings": {}}


def test_a_passing_verdict_names_the_ratio_bound_it_did_not_judge():
    pytest.importorskip("mujoco")
    from redkin.physics import RATIO_MIN_SAMPLES, not_judged, verdict, verdict_message
    from redkin.report.study import judged_verdict

    few = _physics_report([2, 2, 2, 2])  # 3-PRS-UPS --quick: 2 draws per mode, ratio 1.5 never judged
    ok, failed = verdict(few)
    assert ok and failed == []
    skipped = not_judged(few)
    assert skipped == [f"ratio bound not judged (fewer than {RATIO_MIN_SAMPLES} valid draws in every mode)"]
    assert verdict_message(failed, skipped) == "passed the judged bounds; " + skipped[0]
    v = judged_verdict(failed, skipped)
    assert v["ok"] is True and v["not_judged"] == skipped and v["message"].startswith("passed the judged bounds; ratio bound not judged")
    some = _physics_report([2, 100])
    some["hybrid"]["chains"]["chain 2"]["simulated_over_predicted"] = 1.0
    assert verdict(some) == (True, []) and not_judged(some) == [
        f"ratio bound not judged (fewer than {RATIO_MIN_SAMPLES} valid draws for chain 1)"]
    enough = _physics_report([100])
    enough["hybrid"]["chains"]["chain 1"]["simulated_over_predicted"] = 1.0
    assert verdict(enough) == (True, []) and not_judged(enough) == []
    assert judged_verdict([], []) == {"ok": True, "failed": []}


def test_cli_physics_passing_verdict_says_what_was_not_judged(monkeypatch, capsys):
    pytest.importorskip("mujoco")
    import json as _json

    import redkin.physics as physics
    from redkin import cli

    d = _physics_report([2, 2, 2, 2])

    class Rep:
        model, seed, seconds, kind = "A", 0, 0.1, "distance"
        mobility, kinematics, hybrid, engine_warnings = d["mobility"], d["kinematics"], d["hybrid"], d["engine_warnings"]

    monkeypatch.setattr(physics, "physics_check_model", lambda *a, **k: Rep())
    assert cli.main(["physics", "A", "--json"]) == 0
    v = _json.loads(capsys.readouterr().out)["verdict"]
    assert v["ok"] is True and v["not_judged"] and "ratio bound not judged" in v["message"], v
    assert cli.main(["physics", "A"]) == 0
    out = capsys.readouterr().out
    assert "verdict: passed the judged bounds; ratio bound not judged (fewer than 8 valid draws in every mode)" in out
    assert "every check passed" not in out


# --- b. wording: articles, plural agreement, the memory hint of each caller ------------------------

def test_articles_and_memory_messages_read_right(monkeypatch):
    import numpy as np
    import redkin
    from redkin import validate, errors
    from redkin.errors import InputError
    assert [validate.a_or_an(f"{n}-DOF") for n in (1, 3, 6, 8, 11, 18, 80)] == [
        "a 1-DOF", "a 3-DOF", "a 6-DOF", "an 8-DOF", "an 11-DOF", "an 18-DOF", "an 80-DOF"]
    B = redkin.load_model("B")
    with pytest.raises(InputError, match=r"legs: 2 legs cannot fix a 3-DOF pose \(need at least 3\)"):
        redkin.forward_kinematics(B, np.ones(2), legs=[0, 1])
    with pytest.raises(errors.ResourceLimitError, match=r"^the 38760 counterparts \(x\) need about .*; use a model with fewer legs, or raise"):
        errors.require_memory(1e12, "the 38760 counterparts (x)", 1000, hint="a model with fewer legs", plural=True)
    with pytest.raises(errors.ResourceLimitError, match=r"^the grid needs about .*; use a coarser step or fewer samples, or raise"):
        errors.require_memory(1e12, "the grid", 1000)
    monkeypatch.setenv(errors.MEMORY_ENV, "1000")
    with pytest.raises(errors.ResourceLimitError,
                       match=r"^the 38760 counterparts \(every 6 of the 20 legs\) need about .*; use a model with fewer legs, or raise"):
        redkin.counterpart_subsets(20, 6)


# ---------------------------------------------------------------- the bad-input suite's last findings


def test_a_shipped_name_beside_a_toml_file_of_that_name_says_which_was_used(tmp_path, monkeypatch, capsys):
    """`redkin info A` beside your own A.toml reads the shipped A (a command line means the same
    everywhere) and says so; on main it said nothing."""
    from redkin.cli import main

    (tmp_path / "A.toml").write_text("name = 'mine'\n")
    monkeypatch.chdir(tmp_path)
    assert main(["info", "A"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["redkin: note: 'A' is the shipped model A, not the file 'A.toml' in this directory "
                   "(write ./A.toml for the file)"]


@pytest.mark.parametrize("target", ["nowhere", "loop"])
def test_an_out_directory_through_a_dangling_or_looping_link_is_refused_and_the_link_kept(tmp_path, target):
    """A dangling link (or a loop) given as --out was replaced by the new directory (pareto) or
    accepted (exit 0): refused in one line, before the work, and the link left as it was."""
    from redkin.outputs import OutputPathError, check_directory

    link = tmp_path / "out"
    link.symlink_to(tmp_path / target if target == "nowhere" else link)
    with pytest.raises(OutputPathError, match=r"--out: .* is a symbolic link to .*, which does not exist \(or loops\)"):
        check_directory(link, "--out")
    assert link.is_symlink()


def test_a_signal_before_the_parser_names_the_typed_command(tmp_path, capsys):
    """A signal recorded while the program loaded (before its parser ran: under load the first 0.3 CPU-s)
    ends the run in one line that names the command as typed, global options and their values skipped."""
    import signal

    from redkin import interrupts
    from redkin.cli import main, typed_command

    assert typed_command(["--threads", "2", "simulate", "workspace", "A"]) == "simulate workspace"
    assert typed_command(["--backend=numpy", "--max-memory", "2G", "sweep", "B"]) == "sweep"
    old = signal.signal(signal.SIGINT, interrupts.record_only)
    try:
        interrupts._RECEIVED.append(int(signal.SIGINT))  # as record_only does while the program loads
        assert main(["--threads", "1", "sweep", "B", "--out", str(tmp_path / "s.zarr")]) == 130
    finally:
        signal.signal(signal.SIGINT, old)
        interrupts.reset_signals()
    assert capsys.readouterr().err.strip() == "redkin sweep: interrupted"
    assert not (tmp_path / "s.zarr").exists()
