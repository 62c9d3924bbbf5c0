"""The fused LFNI kernel of chain models with closed-form legs (kernels/lfni_chain.py, issue 23) against the
NumPy reference path, bit for bit: E, EX/EY/EZ, LFNI, argmin and reason codes of tricept-4UPS (central
U-P motion, distance legs: R A_i as OpenBLAS's fma chain), 3-PRS-UPS and 3-PRS (the 3-PRS Newton,
rail-link sliders) and 4-RRR (x-y-phi, planar RR legs: NumPy's arctan2 / arccos), including stroke
violations, motion and leg closure failures, constraint singularities, NaN poses and the poses the
3-PRS Newton leaves to the reference.
"""

import dataclasses

import numpy as np
import pytest

from bitwise import FIELDS, assert_threads_agree, both, bit_equal as equal

import redkin
from redkin.analysis import fused, indices
from redkin.errors import InputError
from redkin.kernels import set_backend, set_threads

pytest.importorskip("numba")

CHAIN_MODELS = ["tricept-4UPS", "3-PRS-UPS", "3-PRS", "4-RRR"]


@pytest.fixture(autouse=True)
def _restore_backend():
    yield
    set_backend(None)
    set_threads(None)


def hard_poses(model, rng, count=600):
    """The box, 30 % beyond it (strokes, closure failures), the nominal pose, and per model the poses
    where its closed forms fail: a tricept at beta = +-pi/2 (the U joint's axes aligned, motion singular),
    a 4-RRR platform out of its legs' reach, a 3-PRS platform tilted until its links miss the rails."""
    ws = model.workspace
    lo, hi = np.asarray(ws.lower), np.asarray(ws.upper)
    span = hi - lo
    P = rng.uniform(lo - 0.3 * span, hi + 0.3 * span, size=(count, model.n))
    P[:3] = model.nominal_pose()
    if model.name == "tricept-4UPS":
        P[3:6, 2] = (np.pi / 2, -np.pi / 2, np.pi / 2 + 1e-11)
    elif model.name == "4-RRR":
        P[3:6, :2] = ((0.9, 0.0), (0.0, -1.2), (2.0, 2.0))
    else:
        P[3:9] = rng.uniform([0.0, -1.5, -1.5], [1.2, 1.5, 1.5], size=(6, 3))
    return P


def spy(monkeypatch):
    """Count the calls of the fused kernel's driver."""
    calls = []
    real = fused.chain_local_indices

    def counted(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(fused, "chain_local_indices", counted)
    return calls


def test_plan_covers_the_closed_form_models():
    for name in CHAIN_MODELS:
        assert fused.chain_plan(redkin.load_model(name)) is not None, name
    for name in ("A", "6-UPS+1"):  # distance-leg kernels, n = 6 (the parallelogram arms: test_kernels_arm_parallelogram.py)
        assert fused.chain_plan(redkin.load_model(name)) is None, name


def test_fused_chain_of_a_tricept_whose_s_is_not_the_first_coordinate(rng, monkeypatch):
    """tricept-4UPS with p = (alpha, beta, s) (its file with the independent coordinates, box and home
    reordered): the fused kernel places s, alpha and beta by mo_k, so every J_r column lands where the
    reference's does, bit for bit (the shipped order has s first, where an index slip cannot show)."""
    from importlib import resources

    from redkin.io import model_from_toml

    text = (resources.files("redkin.models") / "tricept-4UPS.toml").read_text()
    for old, new in (('independent = ["s", "alpha", "beta"]', 'independent = ["alpha", "beta", "s"]'),
                     ("lower = [0.5, -0.3, -0.3]", "lower = [-0.3, -0.3, 0.5]"),
                     ("upper = [0.9, 0.3, 0.3]", "upper = [0.3, 0.3, 0.9]"),
                     ("home = [0.7, 0.0, 0.0]", "home = [0.0, 0.0, 0.7]")):
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    model = model_from_toml(text)
    shipped = redkin.load_model("tricept-4UPS")
    assert list(fused.chain_plan(model)["motion"][1]) == [2, 0, 1]
    P = hard_poses(shipped, rng)[:, [1, 2, 0]]
    calls = spy(monkeypatch)
    ref, got = both(model, P)
    assert calls, "the fused kernel did not run"
    for field in FIELDS:
        assert equal(getattr(ref, field), getattr(got, field)), field
    a, b = ref.lfni, both(shipped, P[:, [2, 0, 1]])[0].lfni  # the same machine: the same LFNI (to rounding)
    assert np.array_equal(np.isfinite(a), np.isfinite(b)) and np.allclose(a[np.isfinite(a)], b[np.isfinite(b)], rtol=1e-12)


def test_planar_rr_inputs_keep_a_leg_stretched_straight():
    """|cos| of the elbow's triangle exactly 1 (d = l1 + l2: the leg stretched straight) is a closed leg,
    as the reference's NaN test |cos_in| > 1 has it; a pin 1 ulp farther is not."""
    from redkin.kernels.lfni_chain import planar_rr_inputs_T

    rr_v = np.zeros((1, 6, 3))  # base B = 0, platform point A = 0
    rr_l = np.array([[1.0, 1.0, 2.0]])  # l1 = l2 = 1 m
    pT = np.array([[2.0, np.nextafter(2.0, 3.0)], [0.0, 0.0], [0.0, 0.0]])
    cy, cx, cos_in = np.empty((1, 2)), np.empty((1, 2)), np.empty((1, 2))
    planar_rr_inputs_T(pT, 0, 2, rr_v, rr_l, cy, cx, cos_in)
    assert cos_in[0, 0] == 1.0 and np.isnan(cos_in[0, 1])


@pytest.mark.parametrize("name", CHAIN_MODELS)
def test_fused_chain_bit_for_bit(name, rng, monkeypatch):
    model = redkin.load_model(name)
    P = hard_poses(model, rng)
    calls = spy(monkeypatch)
    ref, got = both(model, P)
    assert calls, "the fused kernel did not run"
    for field in FIELDS:
        assert equal(getattr(ref, field), getattr(got, field)), (name, field)
    codes = set(np.unique(ref.reason_code).tolist())
    assert 0 in codes and len(codes) >= 2, codes  # the poses exercise an unreachable branch
    assert np.all(np.isinf(ref.lfni[ref.reason_code != 0]))


@pytest.mark.parametrize("name", ["tricept-4UPS", "4-RRR"])
def test_fused_chain_failure_branches(name):
    """The named failures come out as the reference flags them: a motion singularity (tricept at
    beta = pi/2) and a leg out of reach (4-RRR) are closure failures (bit 8); a tricept's long legs violate
    their strokes (bit 1), a 4-RRR turned by 2.5 rad leaves its legs' reach."""
    model = redkin.load_model(name)
    P = {"tricept-4UPS": [[0.7, 0.0, np.pi / 2], [1.6, 0.0, 0.0], [0.7, 0.1, 0.1]],
         "4-RRR": [[0.9, 0.0, 0.0], [0.2, 0.2, 2.5], [0.05, 0.0, 0.1]]}[name]
    ref, got = both(model, np.array(P))
    for field in FIELDS:
        assert equal(getattr(ref, field), getattr(got, field)), field
    assert got.reason_code[0] & 8 and got.reason_code[1] == (1 if name == "tricept-4UPS" else 8) and got.reason_code[2] == 0
    assert got.lfni[0] == np.inf and got.argmin[0] == -1 and np.isfinite(got.lfni[2])


def test_weighted_and_given_subsets(rng):
    """Non-unit actuator weights (the weighted adjugate columns) and a caller's counterparts."""
    model = redkin.load_model("tricept-4UPS")
    weighted = dataclasses.replace(model, theta=np.array([1.0, 2.0, 0.5, 1.5]))
    P = hard_poses(model, rng, 300)
    for m, kw in ((weighted, {}), (model, {"subsets": [(3, 1, 0), (0, 2, 3)]})):
        ref, got = both(m, P, **kw)
        for field in FIELDS:
            assert equal(getattr(ref, field), getattr(got, field)), field


def test_poses_the_newton_leaves_take_the_reference(monkeypatch):
    """3-PRS-UPS poses where the kernel's Newton does not settle (rest: far tilts, ~2 in 10^4) are the
    reference's, in the full output and the value-only LFNI, and some of them are reachable there (the
    damped Gauss-Newton closes the motion): a kernel value in their place would show."""
    from redkin.analysis.workspace import lfni_values_T

    model = redkin.load_model("3-PRS-UPS")
    P = np.random.default_rng(0).uniform([0.0, -1.5, -1.5], [1.2, 1.5, 1.5], size=(100000, 3))
    rest = fused.chain_local_indices(model, P.T, indices.counterpart_subsets(4, 3), fused.chain_plan(model))[-1]
    P = P[np.r_[rest, 0:50]]
    ref, got = both(model, P)
    for field in FIELDS:
        assert equal(getattr(ref, field), getattr(got, field)), field
    assert np.isfinite(ref.lfni[: rest.size]).sum() >= 3
    values = []
    for name in ("numpy", "numba"):
        set_backend(name)
        values.append(lfni_values_T(model, np.ascontiguousarray(P.T)))
    assert equal(*values) and equal(values[0], ref.lfni)


@pytest.mark.parametrize("name", ["tricept-4UPS", "3-PRS-UPS", "4-RRR"])
def test_nan_poses(name, rng):
    """The public API refuses a NaN pose; the kernel given one flags it (closure failure, +inf) as the
    reference's state does, or (the 3-PRS Newton: a non-finite residual) leaves it to the reference."""
    model = redkin.load_model(name)
    P = hard_poses(model, rng, 40)
    P[7] = np.nan
    P[8, 1] = np.nan
    with pytest.raises(InputError):
        indices.local_indices(model, P)
    subsets = indices.counterpart_subsets(model.m, model.n)
    set_backend("numpy")
    ref = indices.reference_indices_T(model, P.T.copy(), subsets)  # the state's path, as the rest poses take it
    set_backend("numba")
    E, E_dir, lfni, argmin, code, rest = fused.chain_local_indices(model, P.T, subsets, fused.chain_plan(model))
    keep = np.setdiff1d(np.arange(len(P)), rest)
    for field, a, b in zip(FIELDS, (getattr(ref, f) for f in FIELDS), (E, E_dir, lfni, argmin, code)):
        assert equal(a[keep], b[keep]), field
    if name == "3-PRS-UPS":
        assert {7, 8} <= set(rest.tolist())
    else:
        assert code[7] & 8 and code[8] & 8 and lfni[7] == np.inf and argmin[8] == -1


def test_two_threads_equal_one(rng):
    model = redkin.load_model("tricept-4UPS")
    P = hard_poses(model, rng, 70000)  # above PARALLEL_MIN_POSES: a parallel call
    assert_threads_agree(model, P)


@pytest.mark.parametrize("name", CHAIN_MODELS)
def test_value_only_lfni_bit_for_bit(name, rng, monkeypatch):
    """workspace.lfni_values_T (the GFNI's values) by the fused kernel without E(S) equals the reference's,
    +inf at the same poses, the 3-PRS Newton's left poses included."""
    from redkin.analysis.workspace import lfni_values_T

    model = redkin.load_model(name)
    pT = np.ascontiguousarray(hard_poses(model, rng).T)
    if model.name.startswith("3-PRS"):
        pT[:, 10:200] = rng.uniform([0.0, -1.5, -1.5], [1.2, 1.5, 1.5], size=(190, 3)).T  # some the Newton leaves
    calls = spy(monkeypatch)
    set_backend("numpy")
    ref = lfni_values_T(model, pT)
    set_backend("numba")
    got = lfni_values_T(model, pT)
    assert calls and equal(ref, got)
    assert np.isinf(ref).any() and np.isfinite(ref).any()


def test_wrap_is_numpys_remainder(rng):
    """The kernels' wrap (the chain and the x-y kernels; fmod by Sterbenz's lemma below 4 pi, Python's %
    beyond) equals closed_forms._wrap (np.remainder) bit for bit: at the branch edges (0, +-pi, +-2 pi,
    +-4 pi and their neighbours), random angles over +-5 pi, huge ones and NaN."""
    from numba import njit

    from redkin.chains.closed_forms import _wrap
    from redkin.kernels.lfni_chain import wrap as kernel_wrap

    wrap = njit(lambda a: np.array([kernel_wrap(v) for v in a]))
    edges = np.array([0.0, -0.0, np.pi, -np.pi, 2 * np.pi, -2 * np.pi, 3 * np.pi, -3 * np.pi, 4 * np.pi, -4 * np.pi])
    x = np.concatenate([edges, np.nextafter(edges, np.inf), np.nextafter(edges, -np.inf), rng.uniform(-5 * np.pi, 5 * np.pi, 4000),
                        [1e300, -1e17, np.nan]])
    with np.errstate(invalid="ignore"):
        assert equal(_wrap(x), wrap(x))


def test_planar_angles_in_chunks_on_threads(rng, monkeypatch):
    """4-RRR's planar-leg angles (compiled arguments, NumPy's arctan2 / arccos chunk by chunk, the chunks shared
    between two threads, a short last chunk) give the reference's indices bit for bit."""
    monkeypatch.setattr(fused, "PLANAR_CHUNK", 512)
    monkeypatch.setattr(fused, "PARALLEL_MIN_POSES", 1024)
    model = redkin.load_model("4-RRR")
    P = hard_poses(model, rng, 5001)
    set_threads(2)
    ref, got = both(model, P)
    for field in FIELDS:
        assert equal(getattr(ref, field), getattr(got, field)), field


def columns_of_poses(model, rng, columns=60, per=9):
    """Poses in columns of one (alpha, beta) each, z fastest (as the design evaluator sweeps a 3-PRS grid),
    pairs of columns sharing alpha, among them z beyond the links' reach, columns tilted until the Newton does not settle, and a NaN z
    inside a column (the next pose must solve afresh)."""
    ws = model.workspace
    lo, hi = np.asarray(ws.lower), np.asarray(ws.upper)
    ab = rng.uniform(lo[1:] - 0.3 * (hi[1:] - lo[1:]), hi[1:] + 0.3 * (hi[1:] - lo[1:]), size=(columns, 2))
    ab[:4] = rng.uniform([-1.5, -1.5], [1.5, 1.5], size=(4, 2))  # far tilts: links off their rails
    far = np.random.default_rng(0).uniform([0.0, -1.5, -1.5], [1.2, 1.5, 1.5], size=(100000, 3))
    rest = fused.chain_local_indices(model, far.T, indices.counterpart_subsets(model.m, model.n), fused.chain_plan(model))[-1]
    ab[4:6] = far[rest[:2], 1:]  # tilts whose Newton does not settle (~2 in 10^4), at any z
    ab[9::2, 0] = ab[8::2, 0]  # pairs of columns of one alpha (as a grid's): beta alone tells them apart
    z = np.linspace(lo[0] - 0.5 * (hi[0] - lo[0]), hi[0] + 0.5 * (hi[0] - lo[0]), per)
    P = np.column_stack((np.tile(z, columns), np.repeat(ab, per, axis=0)))
    P[5 * per + 3, 0] = P[7 * per + 3, 0] = np.nan
    return P


@pytest.mark.parametrize("name", ["3-PRS-UPS", "3-PRS"])
def test_a_column_of_poses_reuses_its_newton_and_equals_the_reference(name, rng, monkeypatch):
    """kernels.motion_prs3.prs3_column: poses of one (alpha, beta) after each other share one motion Newton
    (vertical rails: z does not enter it); every output is still the NumPy reference's, bit for bit, at
    reachable, unreachable and resting poses alike."""
    model = redkin.load_model(name)
    assert (fused.chain_plan(model)["motion"][2][1][:, 2] == 0.0).all()  # the hinge normals: no z component
    P = columns_of_poses(model, rng)
    finite = np.isfinite(P).all(axis=1)
    calls = spy(monkeypatch)
    ref, got = both(model, P[finite])
    assert calls
    for field in FIELDS:
        assert equal(getattr(ref, field), getattr(got, field)), field
    codes = np.unique(ref.reason_code)
    assert 0 in codes and len(codes) >= 2
    subsets = indices.counterpart_subsets(model.m, model.n)
    *out, rest_at = fused.chain_local_indices(model, P.T, subsets, fused.chain_plan(model))
    rest = np.zeros(len(P), bool)
    rest[rest_at] = True
    assert rest[4 * 9:6 * 9].all() and rest[7 * 9 + 3] and rest.sum() == 2 * 9 + 1  # two resting columns, a NaN z
    alone = [fused.chain_local_indices(model, P[k:k + 1].T, subsets, fused.chain_plan(model)) for k in range(len(P))]
    assert [k for k, a in enumerate(alone) if a[-1].size] == rest_at.tolist()
    for f, field in enumerate(FIELDS):  # one pose per call: no reuse
        assert equal(out[f][~rest], np.concatenate([a[f] for a in alone])[~rest]), field


def test_a_hinge_with_a_z_component_solves_every_pose(rng):
    """Where a hinge normal has a z component z enters the motion's Newton: a column of poses then solves each
    pose afresh and equals the poses evaluated one by one (a reused Newton would give each column its first z's
    dependent coordinates). The rails, hinges and base points are tilted together (0.1 rad about x), so the
    legs stay consistent and most poses reach."""
    from redkin.design.chain_form import lfni_signs_T

    model = redkin.load_model("3-PRS-UPS")
    subsets = indices.counterpart_subsets(model.m, model.n)
    plan = fused.chain_plan(model)
    base, hinge, _, rail = plan["motion"][2]
    c, s = np.cos(0.1), np.sin(0.1)
    Q = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    for a in (base, hinge, rail):
        a[...] = a @ Q.T
    plan["motion"][4][2][...] = np.einsum("lk,lk->l", hinge, base)
    actuated = plan["rl_geo"][:, :3]  # the rail-link actuators' base point, rail and hinge
    actuated[...] = actuated @ Q.T
    assert (np.abs(hinge[:, 2]) > 0.01).sum() >= 2
    P = columns_of_poses(model, rng, columns=20, per=6)
    P = P[np.isfinite(P).all(axis=1)]
    swept = lfni_signs_T(plan, model.theta, P.T, subsets)
    alone = [lfni_signs_T(plan, model.theta, P[k:k + 1].T, subsets) for k in range(len(P))]
    ok = ~swept[2]
    assert np.isfinite(swept[0][ok]).sum() > len(P) // 2
    for f in range(4):
        one = np.concatenate([a[f] for a in alone], axis=-1)
        assert equal(swept[f][..., ok], one[..., ok]), f
    upright = lfni_signs_T(fused.chain_plan(model), model.theta, P.T, subsets)[0]
    assert not equal(upright[ok], swept[0][ok])  # the tilt matters
