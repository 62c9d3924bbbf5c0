"""Issue #11: the `rotate` design-variable kind (a joint angle on a circle) of [design.variables]."""

import json

import numpy as np
import pytest

from redkin.io import ModelFileError, design_problem, load_model, model_from_toml, model_to_toml, shipped_models
from redkin.analysis.kinematics import inverse_kinematics


def rz(a):
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])


def with_variables(model, variables):
    return model.replace(design={"variables": variables})


def test_a_point_on_a_circle_moves_to_the_closed_form_position():
    """4-RPR's base revolute of leg 1 sits at 45 deg on a 0.6 m circle; a rotate variable with
    default 0.2 at x = 0.5 turns it by 0.3 rad: (0.6 cos(45 deg + 0.3), 0.6 sin(45 deg + 0.3), 0)."""
    m = load_model("4-RPR")
    var = {"v": {"default": 0.2, "lower": -1.0, "upper": 1.0,
                 "rotate": {"axis": [0, 0, 2], "paths": ["legs[1].joints[1].point"]}}}
    built = design_problem(with_variables(m, var)).model([0.5])
    a = np.pi / 4 + 0.3
    np.testing.assert_allclose(built.chains()[0].joints[0].point, [0.6 * np.cos(a), 0.6 * np.sin(a), 0.0], atol=1e-12)
    for old, new in zip(m.chains()[1:], built.chains()[1:]):  # the other legs are not named
        np.testing.assert_array_equal(old.joints[0].point, new.joints[0].point)
    # the P actuator now runs along the new line: the leg length is the closed-form distance
    p = np.array([0.05, -0.03, 0.1])
    A = m.chains()[0].joints[2].point  # platform revolute at the reference pose (0, 0, 0)
    B = np.array([0.6 * np.cos(a), 0.6 * np.sin(a), 0.0])
    q, _ = inverse_kinematics(built, p)
    assert q[0] == pytest.approx(np.linalg.norm([p[0], p[1], 0.0] + rz(p[2]) @ A - B), rel=1e-12)


def test_rotation_about_another_axis_on_a_distance_leg_model():
    """Model A (legs as base/platform points): base point 1 about X by -0.25 rad: (bx, by cos a, by sin a)."""
    m = load_model("A")
    var = {"tilt": {"default": 0.0, "lower": -0.5, "upper": 0.5,
                    "rotate": {"axis": [1, 0, 0], "paths": ["legs[1].base"]}}}
    built = design_problem(with_variables(m, var)).model([-0.25])
    b = m.base_points[0]
    assert b[2] == 0.0
    np.testing.assert_allclose(built.base_points[0], [b[0], b[1] * np.cos(-0.25), b[1] * np.sin(-0.25)], atol=1e-12)
    np.testing.assert_array_equal(built.base_points[1:], m.base_points[1:])


def test_leg_pairs_spread_with_opposite_axes():
    """6-UPS+1's base_half_angle: legs 1, 3, 5 about -Z, 2, 4, 6 about +Z; the pair (1, 2) at 15 and 105 deg
    (half angle 45 deg) at half angle 50 deg sits at 10 and 110 deg; leg 7 stays; the U axes turn along."""
    m = load_model("6-UPS+1")
    P = design_problem(m)
    x = P.lambda0.copy()
    k = P.names.index("base_half_angle")
    assert x[k] == pytest.approx(np.radians(45))
    x[k] = np.radians(50)
    built = P.model(x)
    for leg, deg in ((0, 10.0), (1, 110.0), (2, 130.0), (3, 230.0)):
        a = np.radians(deg)
        np.testing.assert_allclose(built.chains()[leg].joints[0].point, [0.15 * np.cos(a), 0.15 * np.sin(a), 0.0], atol=1e-12)
        axes = built.chains()[leg].joints[0].axes if hasattr(built.chains()[leg].joints[0], "axes") else None
        if axes is not None:  # the tangent stays a tangent of the base circle
            np.testing.assert_allclose(np.asarray(axes)[0], [-np.sin(a), np.cos(a), 0.0], atol=1e-12)
    np.testing.assert_array_equal(built.chains()[6].joints[0].point, m.chains()[6].joints[0].point)


@pytest.mark.parametrize("name", [n for n in shipped_models() if load_model(n).design.get("variables")])
def test_defaults_give_the_model_back(name):
    m = load_model(name)
    P = design_problem(m)
    assert model_to_toml(P.model(P.lambda0, name=m.name)) == model_to_toml(m)


def test_round_trip_through_a_written_optimum_model_file():
    """A design written as a model file starts from x: its own variables at y mean the geometry of y."""
    P = design_problem(load_model("tricept-4UPS"))
    x = np.array([1.1, 0.9, 0.25])
    again = model_from_toml(model_to_toml(P.model(x, name="opt")))
    assert [again.design["variables"][n]["default"] for n in P.names] == pytest.approx(x.tolist())
    assert again.design["variables"]["platform_twist"]["rotate"] == P.base.design["variables"]["platform_twist"]["rotate"]
    Q = design_problem(again)
    y = np.array([1.2, 1.05, -0.4])
    for a, b in zip(Q.model(y).chains(), P.model(y).chains()):
        for ja, jb in zip(a.joints, b.joints):
            np.testing.assert_allclose(getattr(ja, "point", 0.0), getattr(jb, "point", 0.0), atol=1e-12)
    assert Q.gfni_values(y[None])[0] == pytest.approx(P.gfni_values(y[None])[0], rel=1e-9)


BAD = [
    ({"axis": [0, 0, 0], "paths": ["legs[1].platform"]}, "design.variables.v.rotate.axis: expected a non-zero direction"),
    ({"axis": [0, 0, 1]}, "design.variables.v.rotate: missing field(s) ['paths']"),
    ({"axis": [0, 0, 1], "paths": ["legs[1].platform"], "centre": [0, 0, 0]}, "unknown field(s) ['centre']"),
    ({"axis": [0, 1], "paths": ["legs[1].platform"]}, "design.variables.v.rotate.axis"),
    ({"axis": [0, 0, 1], "paths": []}, "design.variables.v.rotate.paths: expected a non-empty list"),
    ([{"axis": [0, 0, 1], "paths": ["legs[1].platform"]}, {"axis": [0, 0, 0], "paths": ["legs[2].platform"]}],
     "design.variables.v.rotate[2].axis"),
    ("legs[1].platform", "design.variables.v.rotate: expected a table {axis"),
    ({"axis": [0, 0, 1], "paths": ["legs[1].platform[1]"]}, "rotate needs whole 3-vectors"),
    ({"axis": [0, 0, 1], "paths": ["legs[1].joints[1].axes"]}, "write axes[*]"),
    ({"axis": [0, 0, 1], "paths": ["legs[9].platform"]}, "design.variables.v.rotate[1].paths: 'legs[9].platform': index 9"),
]


@pytest.mark.parametrize("rotate, words", BAD)
def test_bad_rotate_forms_name_the_field(rotate, words):
    m = load_model("tricept-4UPS")
    var = {"default": 0.0, "lower": -0.5, "upper": 0.5, "rotate": rotate}
    text = model_to_toml(m).replace("[design.constraints]", "[design.variables.v]\n" + "".join(
        f"{k} = {_toml(v)}\n" for k, v in var.items()) + "\n[design.constraints]")
    with pytest.raises((ModelFileError, ValueError)) as exc:
        design_problem(model_from_toml(text))
    assert words in str(exc.value), str(exc.value)


def _toml(v):
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return json.dumps(v)
