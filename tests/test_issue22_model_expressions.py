"""Issue 22, writing a model by hand: ``[parameters]``, expressions in numeric fields (a safe
evaluator: syntax-tree walk, no eval) and repeated legs (:mod:`redkin.io.expressions`).

Independent references: Python's math for the expressions, the rotation about z written out for the
repeated legs, the shipped 3-RPR file (tools/make_model_files.py's own comparison), and the planar
3-RRR's closed-form inverse kinematics (two circles: the elbow on the branch of the reference).
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from redkin.analysis.kinematics import kinematic_state
from redkin.analysis.mobility import mobility
from redkin.io import ModelFileError, load_model, model_to_toml
from redkin.io.expressions import MAX_EXPRESSION_CHARS, MAX_REPEAT, evaluate, expand_document
from redkin.io.toml_read import model_from_toml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
from make_model_files import same_file  # noqa: E402


def test_importing_the_model_file_tool_leaves_sys_path_alone():
    """tools/make_model_files.py puts its checkout's src first only when run as a script: imported, a path it
    added outlived the import in every process the suite spawned (their redkin then another copy)."""
    import importlib.util

    before = list(sys.path)
    spec = importlib.util.spec_from_file_location("make_model_files_imported_again", ROOT / "tools" / "make_model_files.py")
    spec.loader.exec_module(importlib.util.module_from_spec(spec))
    assert sys.path == before


def doc_examples() -> dict[str, str]:
    """name -> text of the TOML examples in docs/model-files.md's "Writing a model by hand"."""
    text = (ROOT / "docs" / "model-files.md").read_text()
    section = text.split("## Writing a model by hand", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```toml\n(.*?)```", section, re.S)
    return {re.search(r'^name = "([^"]+)"', b, re.M).group(1): b for b in blocks}


# ----------------------------------------------------------------- the evaluator


@pytest.mark.parametrize("text, want", [
    ("1 + 2 * 3 ** 2", 1 + 2 * 3 ** 2),
    ("-2 ** 2", -(2 ** 2)),
    ("(1 - 3) / 4", -0.5),
    ("r * cos(pi / 3) + atan2(1, 2)", 0.3 * math.cos(math.pi / 3) + math.atan2(1, 2)),
    ("hypot(3, 4) - sqrt(2) + radians(90) - degrees(1)", 5 - math.sqrt(2) + math.pi / 2 - 180 / math.pi),
    ("min(r, 1) + max(-r, -1) + abs(-r) + e", 0.3 - 0.3 + 0.3 + math.e),
    ("asin(0.5) + acos(0.5) + atan(1) + tan(0.2) + sin(0.1)",
     math.asin(0.5) + math.acos(0.5) + math.atan(1) + math.tan(0.2) + math.sin(0.1)),
    ("+r", 0.3),
])
def test_expressions_equal_python_math(text, want):
    assert evaluate(text, {"r": 0.3}, "f", "file") == pytest.approx(want, rel=1e-15, abs=1e-15)


@pytest.mark.parametrize("text, says", [
    ("__import__('os').system('true')", "not allowed"),
    ("r.real", "not allowed"),
    ("(lambda: 1)()", "not allowed"),
    ("1 if r else 2", "not allowed"),
    ("[1, 2][0]", "not allowed"),
    ("open('x')", "unknown function 'open'"),
    ("sin(x=1)", "not allowed"),
    ("q + 1", "unknown name 'q'"),
    ("2 ** 65", "exponent"),
    ("1 / 0", "division by zero"),
    ("sqrt(-1)", "math domain error"),
    ("(-1) ** 0.5", "not a finite real number"),
    ("10.0 ** 60 * 10.0 ** 60 * 10.0 ** 60 * 10.0 ** 60 * 10.0 ** 60 * 10.0 ** 60", "not a finite real number"),
    ("1 +", "not a number or an arithmetic expression"),
    ("True + 1", "not allowed"),
    ("'a' * 3", "not allowed"),
    ("1 // 2", "not allowed"),
    ("atan2(1)", "atan2"),
])
def test_expressions_outside_the_grammar_are_one_error_naming_the_field(text, says):
    with pytest.raises(ModelFileError, match=re.escape(says)) as info:
        evaluate(text, {"r": 0.3}, "legs[2].joints[1].point[3]", "my.toml")
    assert str(info.value).startswith("my.toml: legs[2].joints[1].point[3]: ")


def test_expression_length_is_bounded():
    ok = "1" + " + 1" * ((MAX_EXPRESSION_CHARS - 1) // 4)
    assert len(ok) <= MAX_EXPRESSION_CHARS and evaluate(ok, {}, "f", "o") == (MAX_EXPRESSION_CHARS - 1) // 4 + 1
    with pytest.raises(ModelFileError, match=f"at most {MAX_EXPRESSION_CHARS} characters"):
        evaluate(ok + " + 1", {}, "f", "o")


# ----------------------------------------------------------------- parameters and repeats in a file

PLANAR = """name = "p"
[parameters]
{params}
[motion]
pattern = "x-y-phi"
reference = [0.0, 0.0, 0.0]
[workspace]
lower = [-0.05, -0.05, -0.1]
upper = [0.05, 0.05, 0.1]
step = [0.05, 0.05, 0.1]
window = [0.05, 0.05, 0.1]
{legs}"""

RPR_LEG = """[[legs]]
name = {name}
{repeat}
range = [0.25, 1.0]
platform = ["px", "py", 0.0]
joints = [
  {{ type = "R", point = ["bx", "by", 0.0], axis = [0.0, 0.0, 1.0] }},
  {{ type = "P", axis = ["(px - bx) / hypot(px - bx, py - by)", "(py - by) / hypot(px - bx, py - by)", 0.0], value = "hypot(px - bx, py - by)", actuated = true }},
  {{ type = "R", point = ["px", "py", 0.0], axis = [0.0, 0.0, 1.0] }},
]
"""


def planar(params: str, name='"RPR"', repeat="repeat = { count = 3, about = [0.0, 0.0, 1.0] }") -> str:
    return PLANAR.format(params=params, legs=RPR_LEG.format(name=name, repeat=repeat))


POLAR = 'rb = 0.6\nrp = 0.2\nbx = "rb * cos(pi / 2)"\nby = "rb * sin(pi / 2)"\npx = "rp * cos(pi / 2 + 0.3)"\npy = "rp * sin(pi / 2 + 0.3)"'


def test_a_repeated_leg_is_turned_about_its_axis():
    model = model_from_toml(planar(POLAR))
    assert [leg.name for leg in model.legs] == ["RPR 1", "RPR 2", "RPR 3"]
    for k, chain in enumerate(model.chains()):
        t = math.pi / 2 + k * 2 * math.pi / 3  # written out: the base joint at angle t on its circle
        np.testing.assert_allclose(chain.joints[0].point, [0.6 * math.cos(t), 0.6 * math.sin(t), 0.0], atol=1e-15)
        np.testing.assert_allclose(chain.joints[2].point,
                                   [0.2 * math.cos(t + 0.3), 0.2 * math.sin(t + 0.3), 0.0], atol=1e-15)
    st = kinematic_state(model, [0.0, 0.0, 0.0])  # three equal legs of a symmetric machine
    np.testing.assert_allclose(st.q, math.dist((0.0, 0.6), (0.2 * math.cos(math.pi / 2 + 0.3), 0.2 * math.sin(math.pi / 2 + 0.3))),
                               rtol=1e-14)


def test_copies_see_k_and_name_their_number():
    b = ["rb * cos(pi/2 + k*2*pi/3)", "rb * sin(pi/2 + k*2*pi/3)"]
    a = ["rp * cos(pi/2 + 0.3 + k*2*pi/3)", "rp * sin(pi/2 + 0.3 + k*2*pi/3)"]
    L = f"hypot({a[0]} - {b[0]}, {a[1]} - {b[1]})"
    leg = (f'[[legs]]\nname = "leg {{k}} of 3"\nrepeat = {{ count = 3 }}\nrange = [0.25, 1.0]\n'
           f'platform = ["{a[0]}", "{a[1]}", 0.0]\njoints = [\n'
           f'  {{ type = "R", point = ["{b[0]}", "{b[1]}", 0.0], axis = [0.0, 0.0, 1.0] }},\n'
           f'  {{ type = "P", axis = ["({a[0]} - {b[0]}) / {L}", "({a[1]} - {b[1]}) / {L}", 0.0], value = "{L}", actuated = true }},\n'
           f'  {{ type = "R", point = ["{a[0]}", "{a[1]}", 0.0], axis = [0.0, 0.0, 1.0] }},\n]\n')
    by_k = model_from_toml(PLANAR.format(params="rb = 0.6\nrp = 0.2", legs=leg))
    turned = model_from_toml(planar(POLAR))
    assert [leg.name for leg in by_k.legs] == ["leg 1 of 3", "leg 2 of 3", "leg 3 of 3"]
    for ca, cb in zip(by_k.chains(), turned.chains()):
        for ja, jb in zip(ca.joints, cb.joints):
            np.testing.assert_allclose(getattr(ja, "point", 0.0), getattr(jb, "point", 0.0), atol=1e-15)
            np.testing.assert_allclose(ja.axis if hasattr(ja, "axis") else 0.0, jb.axis if hasattr(jb, "axis") else 0.0,
                                       atol=1e-15)


def test_the_shipped_3_rpr_written_by_hand_loads_to_its_numbers():
    text = planar('rb = 0.6\nrp = 0.15\nbx = "rb * cos(pi/4)"\nby = "rb * sin(pi/4)"\npx = "rp * cos(3*pi/4)"\npy = "rp * sin(3*pi/4)"',
                  repeat='repeat = { count = 3, about = [0.0, 0.0, 1.0], angle = "pi/2" }')
    text = text.replace('pattern = "x-y-phi"\nreference = [0.0, 0.0, 0.0]',
                        'description = "xyz-RxRyRz"\nindependent = ["x", "y", "gamma"]\nreference = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]')
    text = text.replace("[workspace]\nlower = [-0.05, -0.05, -0.1]\nupper = [0.05, 0.05, 0.1]\nstep = [0.05, 0.05, 0.1]\n"
                        "window = [0.05, 0.05, 0.1]",
                        '[workspace]\nlower = [-0.2, -0.2, -0.3]\nupper = [0.2, 0.2, 0.3]\nstep = [0.05, 0.05, 0.1]\n'
                        'window = [0.1, 0.1, 0.2]\n[poses]\nhome = [0.0, 0.0, 0.0]')
    text = text.replace('name = "p"', 'name = "3-RPR"\ntheta = [1.0, 1.0, 1.0]').replace("range = [0.25, 1.0]",
                                                                                        'label = "RPR"\nrange = [0.25, 1.0]')
    shipped = load_model("3-RPR")
    mine = model_from_toml(text).replace(description=shipped.description, source=shipped.source)
    assert same_file(model_to_toml(shipped), model_to_toml(mine))  # every number to 1e-12 relative, all text exact
    assert not same_file(model_to_toml(shipped), model_to_toml(mine).replace("0.61846584384", "0.61846584385"))


def test_a_quoted_number_is_an_expression_of_itself():
    text = (ROOT / "src" / "redkin" / "models" / "B.toml").read_text()
    quoted = text.replace("step = [0.05, 0.05, 0.05]", 'step = ["0.05", "1/20", 0.05]').replace("tool = [0.0, 0.0, 0.2]",
                                                                                                 'tool = [0.0, 0.0, "0.2"]')
    assert quoted != text
    assert model_to_toml(model_from_toml(quoted)) == model_to_toml(load_model("B"))


def test_a_file_without_expressions_is_read_as_it_is():
    import tomllib

    doc = tomllib.loads((ROOT / "src" / "redkin" / "models" / "4-RRR.toml").read_text())
    assert expand_document(doc, "4-RRR") is doc


@pytest.mark.parametrize("change, says", [
    (lambda t: t.replace("rb = 0.6", "pi = 0.6"), "parameters.pi: expected a name"),
    (lambda t: t.replace("rb = 0.6", "k = 0.6\nrb = 0.6"), "parameters.k: k is the copy number"),
    (lambda t: t.replace("rb = 0.6", "rb = true"), "parameters.rb: expected a number"),
    (lambda t: t.replace("rb = 0.6", 'rb = "rp * 3"'), "parameters.rb: 'rp' is given after this parameter"),
    (lambda t: t.replace("rb = 0.6", 'rb = "norm(1, 2)"'), "parameters.rb: unknown function 'norm'"),
    (lambda t: t.replace("count = 3,", "count = 1,"), "repeat.count: expected a whole number 2..64"),
    (lambda t: t.replace("count = 3,", f"count = {MAX_REPEAT + 1},"), "repeat.count"),
    (lambda t: t.replace("count = 3,", "count = 3.0,"), "repeat.count"),
    (lambda t: t.replace("about = [0.0, 0.0, 1.0]", "about = [0.0, 0.0, 0.0]"), "repeat.about: expected 3 numbers"),
    (lambda t: t.replace("about = [0.0, 0.0, 1.0]", "angle = 1.0"), "repeat.angle: an angle turns the copies"),
    (lambda t: t.replace("about = [0.0, 0.0, 1.0]", "about = [0.0, 0.0, 1.0], angle = 120"),
     "repeat.angle: expected an angle within [-2 pi, 2 pi] [rad], got 120: degrees?"),
    (lambda t: t.replace("about = [0.0, 0.0, 1.0]", "about = [0.0, 0.0, 1.0], turns = 2"), "expected {count"),
    (lambda t: t.replace('value = "hypot(px - bx, py - by)"', 'value = "hypot(px - bx, py - by) +"'),
     "legs[1] (copy k = 0).joints[2].value: not a number"),
])
def test_bad_parameters_and_repeats_name_the_field(change, says):
    with pytest.raises(ModelFileError, match=re.escape(says)):
        model_from_toml(change(planar(POLAR)), origin="my.toml")


def test_a_bad_vector_in_a_repeated_leg_is_named_not_turned():
    text = planar(POLAR).replace('point = ["bx", "by", 0.0]', 'point = ["bx", "by"]')
    with pytest.raises(ModelFileError, match=re.escape("legs[1].joints[1].point: expected 3 numbers")):
        model_from_toml(text)


def test_deeply_nested_expressions_within_the_length_bound_evaluate():
    assert evaluate("+" * 499 + "1", {}, "f", "o") == 1.0
    assert evaluate("(" * 100 + "1" + ")" * 100, {}, "f", "o") == 1.0
    with pytest.raises(ModelFileError, match="o: f: not a number"):  # past the parser's own nesting limit: one error
        evaluate("(" * 249 + "1" + ")" * 249, {}, "f", "o")


def test_repeated_legs_count_against_the_leg_bound():
    from redkin.io.bounds import MAX_LEGS

    legs = "".join(RPR_LEG.format(name=f'"RPR {i}"', repeat="repeat = { count = 64, about = [0.0, 0.0, 1.0] }")
                   for i in range(MAX_LEGS // 64 + 1))
    with pytest.raises(ModelFileError, match="legs"):
        model_from_toml(PLANAR.format(params=POLAR, legs=legs))


# ----------------------------------------------------------------- the docs' examples


def test_the_docs_examples_load_in_under_40_lines_with_3_dof():
    examples = doc_examples()
    assert set(examples) == {"3-RRR-by-hand", "exechon-like"}
    for name, text in examples.items():
        assert len(text.rstrip("\n").splitlines()) < 40, name
        model = model_from_toml(text, origin=name)
        res = mobility(model)
        assert res.defined and res.dof == 3, name
    exechon = model_from_toml(examples["exechon-like"])
    assert exechon.m == 4 and exechon.n == 3 and [leg.joints for leg in exechon.legs] == ["UPR", "UPR", "SPR", "UPS"]


def test_the_docs_3rrr_matches_its_closed_form_ik():
    """The base joint angle of each RRR leg from the elbow's circle-circle intersection (on the branch
    of the reference configuration), independent of redkin's chain solve."""
    model = model_from_toml(doc_examples()["3-RRR-by-hand"])
    rb, re_, rp, turn = 0.5, 0.45, 0.12, math.radians(50)
    rng = np.random.default_rng(7)
    poses = rng.uniform([-0.05, -0.05, -0.15], [0.05, 0.05, 0.15], size=(30, 3))
    st = kinematic_state(model, poses)
    for k in range(3):
        t = math.pi / 2 + k * 2 * math.pi / 3
        B = rb * np.array([math.cos(t), math.sin(t)])
        E0 = re_ * np.array([math.cos(t + turn), math.sin(t + turn)])  # leg 1's elbow at 90 deg + turn, turned
        A0 = rp * np.array([math.cos(t), math.sin(t)])
        l1, l2 = np.linalg.norm(E0 - B), np.linalg.norm(A0 - E0)
        cross = lambda a, b: a[0] * b[1] - a[1] * b[0]  # noqa: E731
        side0 = np.sign(cross(A0 - B, E0 - B))  # +1: the elbow left of B -> A (the working mode)
        for p, q in zip(poses, st.q[:, k]):
            c, s = math.cos(p[2]), math.sin(p[2])
            A = p[:2] + np.array([[c, -s], [s, c]]) @ A0
            d = np.linalg.norm(A - B)
            u = (A - B) / d
            along = (d**2 + l1**2 - l2**2) / (2 * d)
            E = B + along * u + side0 * math.sqrt(l1**2 - along**2) * np.array([-u[1], u[0]])
            angle = math.atan2(*(E - B)[::-1]) - math.atan2(*(E0 - B)[::-1])
            assert abs((angle - q + math.pi) % (2 * math.pi) - math.pi) < 1e-12


def test_angles_written_in_degrees_are_refused_not_read_as_turns():
    text = planar(POLAR)
    with pytest.raises(ModelFileError, match=r"workspace.lower: coordinate 3 \(phi \[rad\]\) = -20.0 is outside \[-2 pi, 2 pi\]: degrees\?"):
        model_from_toml(text.replace("lower = [-0.05, -0.05, -0.1]", "lower = [-0.05, -0.05, -20.0]"))
    with pytest.raises(ModelFileError, match=r"poses.tilted: coordinate 3 \(phi \[rad\]\) = 10.0"):
        model_from_toml(text.replace("[workspace]", "[poses]\ntilted = [0.0, 0.0, 10.0]\n[workspace]"))
    model = model_from_toml(text.replace("[workspace]", '[poses]\nturned = [0.0, 0.0, "2 * pi"]\n[workspace]'))
    assert model.poses["turned"][2] == 2 * math.pi  # a whole turn is still an angle
