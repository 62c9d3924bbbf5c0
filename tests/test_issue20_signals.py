"""Issue 20, signals: an interrupt is an interrupt wherever it lands.

* SIGINT while MuJoCo initialises makes its import fail (pybind11: ``ImportError: initialization
  failed``): the run must end with 130 and keep the old report, not call the step "not installed".
* A signal whose exception Python swallows (a weakref callback in the import machinery,
  "Exception ignored in: <function _get_module_lock...>") must still end the run with 143 and
  leave no result behind.

The deterministic tests inject the signal from inside the run (a meta-path importer for mujoco, a
weakref callback), in a fresh CLI process; one test sends real SIGINTs at a few offsets.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from redkin.outputs import MARKER, _marker_text

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")

STUDY = ["study", "4-RRR", "--quick", "--steps", "models,physics"]

#: Run the CLI with argv[2:] after installing the fault named by argv[1].
DRIVER = textwrap.dedent('''
    import importlib.abc, importlib.machinery, os, signal, sys, weakref

    fault = sys.argv[1]

    class MujocoInit(importlib.abc.MetaPathFinder, importlib.abc.Loader):
        """import mujoco: SIGINT arrives while it initialises; the import fails as pybind11 reports it."""
        def find_spec(self, name, path=None, target=None):
            return importlib.machinery.ModuleSpec(name, self) if name == "mujoco" else None
        def create_module(self, spec):
            return None
        def exec_module(self, module):
            if fault == "broken":  # no signal: MuJoCo itself cannot initialise
                raise ImportError("initialization failed")
            try:
                os.kill(os.getpid(), signal.SIGINT)
            except KeyboardInterrupt as exc:
                if fault == "chained":
                    raise ImportError("initialization failed") from exc
            raise ImportError("initialization failed")  # "flag": no trace of the interrupt in the error

    if fault in ("chained", "flag", "broken"):
        sys.meta_path.insert(0, MujocoInit())
    if fault == "swallowed":  # SIGTERM inside a weakref callback (as _get_module_lock's): Python swallows it
        import redkin.report.study as study
        real = study.model_summary

        class Lock:
            pass

        def summary(model):
            lock = Lock()
            ref = weakref.ref(lock, lambda r: os.kill(os.getpid(), signal.SIGTERM))
            del lock
            return real(model)

        study.model_summary = summary
    from redkin.cli import main
    sys.exit(main(sys.argv[2:]))
''')


def _run(tmp_path, fault, argv):
    return subprocess.run([sys.executable, "-c", DRIVER, fault, *argv], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)


def _old_report(tmp_path, kind="study"):
    out = tmp_path / "o"
    out.mkdir()
    (out / MARKER).write_text(_marker_text(kind))
    (out / "results.json").write_text('{"steps": "the old, complete result"}')
    (out / "report.html").write_text("<html>old report</html>")
    return out, _snapshot(out)


def _snapshot(d):
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("fault", ["chained", "flag"])
def test_sigint_while_mujoco_initialises_is_an_interrupt(tmp_path, fault):
    """"chained": the ImportError carries the KeyboardInterrupt as its cause (pybind11's raise_from);
    "flag": nothing in the error says so, only the signal handler saw it."""
    out, before = _old_report(tmp_path)
    r = _run(tmp_path, fault, [*STUDY, "--out", str(out)])
    assert r.returncode == 130, r.stderr
    assert r.stderr.strip().splitlines()[-1:] == ["redkin study: interrupted"], r.stderr
    assert "not installed" not in r.stdout + r.stderr
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_mujoco_failing_to_initialise_is_not_a_missing_extra(tmp_path):
    """No signal, MuJoCo's import fails: the physics step fails with that error (exit 1), never
    "skipped: the optional extra is not installed"."""
    r = _run(tmp_path, "broken", [*STUDY, "--out", str(tmp_path / "o")])
    assert r.returncode == 1, r.stderr
    phys = json.loads((tmp_path / "o" / "results.json").read_text())["steps"]["physics"]
    assert phys["status"] == "failed" and "initialization failed" in phys["error"], phys
    assert "not installed" not in json.dumps(phys)


def test_sim_extra_missing_only_for_a_missing_mujoco():
    from redkin.report.study import sim_extra_missing

    assert sim_extra_missing(ModuleNotFoundError("No module named 'mujoco'", name="mujoco"))
    assert sim_extra_missing(ModuleNotFoundError("No module named 'mujoco._x'", name="mujoco._x"))
    assert not sim_extra_missing(ModuleNotFoundError("No module named 'scipy'", name="scipy"))
    assert not sim_extra_missing(ImportError("initialization failed"))
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise ImportError("initialization failed") from exc
    except ImportError as exc:
        with pytest.raises(KeyboardInterrupt):
            sim_extra_missing(exc)


def test_a_swallowed_sigterm_still_ends_the_run_with_143(tmp_path):
    """SIGTERM raised inside a weakref callback: Python prints "Exception ignored in ..." and carries on;
    the run must still end with 143, one line, and leave nothing behind."""
    r = _run(tmp_path, "swallowed", ["study", "4-RRR", "--quick", "--steps", "models", "--out", str(tmp_path / "fresh")])
    assert r.returncode == 143, r.stderr
    assert r.stderr.strip().splitlines() == ["redkin study: terminated"], r.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_swallowed_sigterm_keeps_the_old_result(tmp_path):
    out, before = _old_report(tmp_path)
    r = _run(tmp_path, "swallowed", ["study", "4-RRR", "--quick", "--steps", "models", "--out", str(out)])
    assert r.returncode == 143, r.stderr
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def _temporaries(parent, name):
    return [p for p in parent.iterdir() if p.name.startswith(f".{name}.") and "redkin-tmp" in p.name]


def test_real_sigint_just_after_the_models_step_keeps_the_old_report(tmp_path):
    """Real timing: SIGINT 0 to 0.1 s after the models step wrote its drawing (the physics step, with
    MuJoCo's ~40 ms import, starts then; on a 2-core machine 0.01-0.025 s hit the import and the run
    before the fix exited 0 with the old report replaced): exit 130, the old report kept, no temporary left."""
    for offset in (0.0, 0.01, 0.015, 0.02, 0.025, 0.05, 0.1):
        out, before = _old_report(tmp_path)
        proc = subprocess.Popen([sys.executable, "-m", "redkin.cli", *STUDY, "--out", str(out)], cwd=tmp_path,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        t0 = time.monotonic()
        while not any((d / "machine_4-RRR.png").exists() for d in _temporaries(tmp_path, "o")):
            if proc.poll() is not None or time.monotonic() - t0 > 120:
                proc.kill()
                pytest.fail(f"the run ended before the models step was done: {proc.communicate()}")
            time.sleep(0.005)
        time.sleep(offset)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
        assert proc.returncode == 130, (offset, stderr)
        # the first line: 1 run in ~20 under load showed a Python traceback of MuJoCo's import code after it
        assert stderr.strip().splitlines()[:1] == ["redkin study: interrupted"], (offset, stderr)
        assert _snapshot(out) == before, offset
        assert sorted(p.name for p in tmp_path.iterdir()) == ["o"], offset
        for p in out.iterdir():
            p.unlink()
        out.rmdir()
