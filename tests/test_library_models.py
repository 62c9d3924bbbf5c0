"""Issue #10, the model library: every shipped model (parametrised over redkin.io.shipped_models(), so a
new file is tested automatically) loads, has DOF = n by the screw check, round-trips IK/FK on its whole
workspace grid, and its J_b, J_t, E(S), LFNI agree with independent computations.

Golden values are independent of the code under test: the pose itself (FK of IK = p); central
differences of the composite maps p -> q(p) and p -> tcp(p); E(S) = ||J_t J_b(S)^-1 Theta_S||_F
(Eq. 25) by numpy.linalg.solve on the central-difference Jacobians (not the indices' kernels); the
non-redundant sibling each gallery machine declares in chains/gallery.py for `redkin models`.
No grid is subsampled (the largest, 15625 poses, round-trips in < 1 s); 200 random reachable poses
per model for the derivatives (A, B: drawn from 3000 uniform samples, about 20 % reachable).
"""

import json
import zlib
from importlib import resources
from itertools import combinations

import numpy as np
import pytest

from redkin.analysis import forward as F
from redkin.analysis import kinematics as K
from redkin.chains.gallery import GALLERY
from redkin.cli import main
from redkin.analysis.indices import counterpart_subsets, local_indices
from redkin.io import ModelFileError, load_model, model_from_toml, shipped_models
from redkin.analysis.workspace import PoseGrid

SHIPPED = shipped_models()
#: The library issue #10 asks for (A, B of the paper; docs/reference-machines.md's three; the gallery; hexa8).
REQUIRED = {"A", "B", "4-RRR", "3-PRS-UPS", "tricept-4UPS", "hexa8", *GALLERY}


@pytest.fixture(scope="module")
def models():
    return {name: load_model(name) for name in SHIPPED}


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def _grid(model) -> np.ndarray:
    return PoseGrid.from_settings(model.workspace).points().reshape(-1, model.n)


def _reachable_random_poses(model, count=200, draws=3000):
    """``count`` uniform random poses of the box that the workspace rules call reachable (seeded by name)."""
    rng = np.random.default_rng(zlib.crc32(model.name.encode()))
    ws = model.workspace
    p = ws.lower + rng.random((draws, model.n)) * (ws.upper - ws.lower)
    return p[local_indices(model, p).reason_code == 0][:count]


def _central(f, p, h=1e-6):
    """(N, k, n) central differences of f: (N, n) -> (N, k)."""
    cols = []
    for j in range(p.shape[-1]):
        e = np.zeros(p.shape[-1])
        e[j] = h
        cols.append((f(p + e) - f(p - e)) / (2 * h))
    return np.stack(cols, axis=-1)


def test_the_library_holds_at_least_12_models_with_every_required_one():
    assert len(SHIPPED) >= 12 and REQUIRED <= set(SHIPPED), sorted(REQUIRED - set(SHIPPED))


@pytest.mark.parametrize("name", SHIPPED)
def test_model_file_cites_its_source_and_carries_its_study_settings(models, name):
    m = models[name]
    text = (resources.files("redkin.models") / f"{name}.toml").read_text(encoding="utf-8")
    assert m.source and any(w in m.source.lower() for w in ("illustrative", "user-defined", "paper", "docs/reference-machines.md", "proc.", "geometry per"))
    assert "[workspace]" in text and "window = " in text and "[poses]" in text
    ws = m.workspace
    assert ws.window.shape == (m.n,) and (ws.window > 0).all() and (ws.window <= ws.upper - ws.lower + 1e-12).all()
    nominal = m.nominal_pose()
    assert np.isfinite(nominal).all() and (ws.lower - 1e-12 <= nominal).all() and (nominal <= ws.upper + 1e-12).all()


@pytest.mark.parametrize("name", SHIPPED)
def test_info_gives_dof_n_by_the_screw_check_at_the_nominal_pose(capsys, models, name):
    m = models[name]
    code, out, _ = run(capsys, "info", name, "--json")
    info = json.loads(out)
    assert code == 0 and info["n"] == m.n and info["m"] == m.m
    assert info["pose_reachable"] and np.allclose(info["mobility"]["pose"], m.nominal_pose())
    assert info["mobility"]["dof"] == m.n and info["mobility"]["spanned_by_pose_rates"]


@pytest.mark.parametrize("name", SHIPPED)
def test_ik_fk_round_trip_at_every_sample_of_the_workspace_grid(models, name):
    m = models[name]
    pts = _grid(m)
    st = K.kinematic_state(m, pts)
    ok = np.isfinite(st.q).all(axis=-1)
    assert ok.all(), f"{(~ok).sum()} grid samples without finite actuator values"
    fk = F.forward_kinematics(m, st.q, start=np.broadcast_to(m.nominal_pose(), pts.shape), max_iter=40)
    assert fk.success.all(), dict(zip(*np.unique(fk.status, return_counts=True)))
    err = np.max(np.abs(fk.p - pts), axis=-1)
    assert err.max() < 1e-10, (pts[np.argmax(err)], err.max())


@pytest.mark.parametrize("name", SHIPPED)
def test_jacobians_e_and_lfni_agree_with_central_differences(models, name):
    m = models[name]
    p = _reachable_random_poses(m)
    assert len(p) == 200
    st = K.kinematic_state(m, p)
    J_b = _central(lambda x: K.inverse_kinematics(m, x)[0], p)
    J_t = _central(lambda x: K.tcp_position(m, x), p)
    rel_b = np.max(np.abs(st.J_b - J_b), axis=(-2, -1)) / np.max(np.abs(J_b), axis=(-2, -1))
    rel_t = np.max(np.abs(st.J_t - J_t), axis=(-2, -1)) / np.max(np.abs(J_t), axis=(-2, -1))
    assert rel_b.max() < 1e-6 and rel_t.max() < 1e-6, (rel_b.max(), rel_t.max())
    # E(S) = ||J_t J_b(S)^-1 Theta_S||_F of every non-redundant counterpart S (Eq. 25), by linalg.solve
    subsets = counterpart_subsets(m.m, m.n)
    assert [tuple(s) for s in subsets] == list(combinations(range(m.m), m.n))
    E_fd = np.empty((len(p), len(subsets)))
    for c, S in enumerate(subsets):
        S = list(S)
        JbS = J_b[:, S, :]
        G = np.einsum("nij,njk->nik", J_t, np.linalg.solve(JbS, np.broadcast_to(np.diag(m.theta[S]), JbS.shape)))
        E_fd[:, c] = np.sqrt(np.sum(G * G, axis=(-2, -1)))
    li = local_indices(m, p)
    finite = E_fd < 1e3  # near-singular counterparts amplify the differences' own error
    assert finite.mean() > 0.9 and finite.any(axis=1).all()
    np.testing.assert_allclose(li.E[finite], E_fd[finite], rtol=1e-6, atol=0)
    assert (li.E[~finite] > 1e2).all()
    np.testing.assert_allclose(li.lfni, E_fd.min(axis=1), rtol=1e-6, atol=0)


@pytest.mark.parametrize("name", SHIPPED)
def test_gfni_command_gives_a_finite_gfni_and_its_window(capsys, models, name):
    m = models[name]
    code, out, _ = run(capsys, "gfni", name, "--json")
    res = json.loads(out)
    assert code == 0 and res["model"] == name
    assert isinstance(res["gfni"], float) and np.isfinite(res["gfni"]) and res["gfni"] > 0
    lo, hi = np.array(res["window"]["lower"]), np.array(res["window"]["upper"])
    np.testing.assert_allclose(hi - lo, m.workspace.window, atol=1e-12)
    ws = m.workspace
    assert (ws.lower - 1e-12 <= lo).all() and (hi <= ws.upper + 1e-12).all()


def test_models_lists_every_model_with_the_non_redundant_model_it_extends(capsys):
    code, out, _ = run(capsys, "models", "--json")
    rows = {r["name"]: r for r in json.loads(out)["models"]}
    assert code == 0 and sorted(rows) == SHIPPED
    for name, r in rows.items():
        assert set(r) >= {"name", "n", "m", "actuators", "motion", "source", "extends", "extra_legs"}
        assert len(r["actuators"]) == r["m"] and set(r["actuators"]) <= {"P", "R"} and r["source"]
    declared = {name: (g.extends or None, list(g.extra_legs)) for name, g in ((k, b()) for k, b in GALLERY.items())}
    declared["3-PRS-UPS"] = ("3-PRS", [4])  # GALLERY's 3-PRS is "3-PRS-UPS without its UPS leg 4"
    for name, r in rows.items():
        assert (r["extends"], r["extra_legs"]) == declared.get(name, (None, [])), name
    code, text, _ = run(capsys, "models")
    lines = {line.split()[0]: line.split() for line in text.splitlines()[1:]}
    assert code == 0 and sorted(lines) == SHIPPED
    assert lines["4-RPR"][1:4] == ["3", "4", "P"] and "3-RPR +4" in text and "6-UPS +7,8" in text


def test_slider_ranges_take_any_sign_and_a_distance_leg_length_stays_positive(models):
    """3-PRS: a slider's value is a position on its rail, negative over part of the box (-0.066 m at the
    lowest); the P of a UPS (distance) leg is the distance of its joint centres, a length."""
    m = models["3-PRS"]
    assert (m.strokes[:, 0] < 0).all()
    q = K.kinematic_state(m, _grid(m)).q
    assert q.min() < -0.06 and (q.min(axis=0) > m.strokes[:, 0]).all() and (q.max(axis=0) < m.strokes[:, 1]).all()
    text = (resources.files("redkin.models") / "6-UPS.toml").read_text(encoding="utf-8")
    assert text.count("range = [0.1, 0.28]") == 6
    for bad in ("[-0.1, 0.28]", "[0.0, 0.28]"):
        with pytest.raises(ModelFileError, match=r"t\.toml: legs\[1\]\.range: .*0 < lo < hi \[m\]"):
            model_from_toml(text.replace("range = [0.1, 0.28]", f"range = {bad}", 1), origin="t.toml")


@pytest.mark.parametrize("name", list(GALLERY))
def test_each_shipped_gallery_file_is_the_machine_of_its_builder(models, name):
    """The file's q(p) (io -> model -> kinematics) equals the builder's (chains.gallery -> DerivedMotion.solve
    -> chains.ik.leg_ik) on the workspace grid: a wrong axis or point in a shipped file changes q."""
    from redkin.chains.ik import leg_ik

    m, g = models[name], GALLERY[name]()
    pts = _grid(m)
    assert np.allclose(pts, g.grid(), rtol=0, atol=1e-12) and m.m == g.m and m.n == g.n
    sol = g.motion.solve(pts)
    assert sol.success.all()
    q = np.stack([leg.values(leg_ik(leg, sol.R, sol.r).theta)[:, leg.actuated] for leg in g.actuated_legs], -1)
    np.testing.assert_allclose(K.inverse_kinematics(m, pts)[0], q, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(m.strokes, np.array(g.strokes, float))
