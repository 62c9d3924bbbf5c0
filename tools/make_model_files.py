"""Regenerate the shipped model files (run from the repository root: python tools/make_model_files.py).

A and B come from the design vectors of the paper through redkin.cases.paper.from_design_vector;
hexa8 is an illustrative user-defined 6-DOF design. tests/test_model_io_reliability.py runs
``--check`` (compare only, exit 1 when a file differs from what this script writes), so a stale
file fails the tests. The check compares every number to a relative 1e-12 (:data:`CHECK_RTOL`; an
absolute 1e-15 for round-off zeros) and all other text exactly: the geometry is computed with NumPy, whose last digit differs between
versions (numpy 2.4 wrote ...444 where the shipped file has ...443), so a shipped file stays valid
under any NumPy; a change of the 12th digit or above, or of any word, is stale.
"""

import re
import sys
from pathlib import Path

import numpy as np

if __name__ == "__main__":  # a script of a checkout: its own src first. Imported (the tests), sys.path stays as it
    # is: a relative "src" there outlived the import and sent every process the suite spawned (study workers) to
    # the checkout's src instead of the installed redkin, with its own numba cache, compiled cold every time
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from redkin.io import load_model, model_to_toml  # noqa: E402
from redkin.model import JointAxis, Leg, Manipulator, WorkspaceSettings  # noqa: E402
from redkin.cases.paper import from_design_vector  # noqa: E402
from redkin.chains import DerivedMotion, examples  # noqa: E402
from redkin.chains.gallery import GALLERY  # noqa: E402
from redkin.model import from_chains  # noqa: E402
from redkin.model.pose import LocalXYZRxRyRz, XYPhi, XYZFixedAngles  # noqa: E402

HEADER = """redkin model file: SI units (m), angles in rad.
{what}
Generated from the design vector with redkin.cases.paper.from_design_vector(lambda, l0=0.5);
tests/test_model_io.py checks that this file and the constructor agree.
The legs are written as joint chains at the reference pose of [motion]; each is an X-P-Y leg
actuated along the line of its joint centres, so it loads as the distance leg of the paper
(q = |r + R A - B|, Eqs. 7-9) and every number of the paper's study is unchanged.
[windows] paper: the V_work window the paper reports for this manipulator (Sec. 3.1-3.2),
used for the simulations compared with the paper (conventions.md).
[trajectories] paper: the trajectory of Eq. (33) in that window (generator paper-eq33, Sec. 4.1,
Tables 4-5): z = z_min + 0.025 t, beta, gamma on a circle of 0.05 rad about the centre, t in [0, 4] s."""

#: Eq. (33) in the paper window, as A and B's files name it.
PAPER_TRAJECTORY = {"paper": {"generator": "paper-eq33", "window": "paper", "duration": 4.0, "samples": 401}}


#: A and B are written joint by joint (RPU, UPU, UPR, UPU with the conventions' axes) at this pose
#: (z, beta, gamma) = (0.6 m, 0, 0), R = I; they load to the distance legs (the accelerator).
PAPER_REFERENCE = [0.6, 0.0, 0.0]


def _variable(default, lower, upper, paths, description, kind="scale"):
    return {"default": default, "lower": lower, "upper": upper, kind: paths, "description": description}


def paper_design(model):
    """[design] of A and B: the paper's lambda = [|a1|, |a2|, |b1|, |b2|] / l0 as design variables that
    scale the joint centres (legs written as base/platform points), bounds 0.5 and 1.5 x lambda0 (Eq. 30)."""
    lam = model.design["lambda"]
    pairs = [("platform", 2, 1, 3), ("platform", 1, 2, 4), ("base", 2, 1, 3), ("base", 1, 2, 4)]
    what = ["|a1| / l0 (platform, chains 1 and 3)", "|a2| / l0 (platform, chains 2 and 4)",
            "|b1| / l0 (base, chains 1 and 3)", "|b2| / l0 (base, chains 2 and 4)"]
    variables = {
        f"lambda{k + 1}": _variable(float(lam[k]), round(0.5 * L0[k], 12), round(1.5 * L0[k], 12),
                                    [f"legs[{i}].{side}[{c}]", f"legs[{j}].{side}[{c}]"], what[k])
        for k, (side, c, i, j) in enumerate(pairs)
    }
    return model.replace(design={**model.design, "variables": variables})


#: lambda0 of the paper (A): the bounds of the family's design variables are 0.5 and 1.5 x lambda0.
L0 = [0.6, 0.4, 1.2, 0.7]


def paper_models():
    A = from_design_vector(
        [0.6, 0.4, 1.2, 0.7], name="A",
        description="Manipulator A: the RPU-UPR-2UPU before optimisation, lambda0 = [0.6, 0.4, 1.2, 0.7] "
                    "(Sec. 3.1, initial design from the paper's Ref. [16])",
    ).replace(windows={"paper": ([0.5, -0.1, -0.15], [0.6, 0.0, -0.05])}, reference=PAPER_REFERENCE,
              trajectories=PAPER_TRAJECTORY)
    B = from_design_vector(
        [0.90, 0.60, 1.54, 0.40], name="B",
        description="Manipulator B: the RPU-UPR-2UPU after GFNI optimisation as the paper reports it, "
                    "lambda* = [0.90, 0.60, 1.54, 0.40] (Eq. 32)",
    ).replace(windows={"paper": ([0.55, -0.05, -0.2], [0.65, 0.05, -0.1])}, reference=PAPER_REFERENCE,
              trajectories=PAPER_TRAJECTORY)
    return paper_design(A), paper_design(B)


def hexa8():
    """8 UPS legs: base points on a 0.5 m circle every 45 deg, platform points on a 0.25 m circle
    shifted by +-22.5 deg (pairs of legs share a platform point)."""
    legs = []
    for k in range(8):
        tb = np.deg2rad(45 * k)
        tp = np.deg2rad(45 * k + (22.5 if k % 2 == 0 else -22.5))
        radial, tangential = [np.cos(tb), np.sin(tb), 0.0], [-np.sin(tb), np.cos(tb), 0.0]
        legs.append(Leg(
            f"leg {k + 1}", joints="UPS", base_point=[0.5 * np.cos(tb), 0.5 * np.sin(tb), 0.0],
            platform_point=[0.25 * np.cos(tp), 0.25 * np.sin(tp), 0.0], stroke=[0.3, 0.9],
            base_axes=(JointAxis("base", tangential), JointAxis("base", radial)),
        ))
    return Manipulator(
        name="hexa8", legs=tuple(legs), parameterisation=XYZFixedAngles(), tool=[0, 0, 0.1],
        workspace=WorkspaceSettings(lower=[-0.1, -0.1, 0.4, -0.2, -0.2, -0.2], upper=[0.1, 0.1, 0.6, 0.2, 0.2, 0.2],
                                    step=[0.05, 0.05, 0.05, 0.1, 0.1, 0.1], window=[0.1, 0.1, 0.1, 0.2, 0.2, 0.2]),
        poses={"home": [0, 0, 0.5, 0, 0, 0]},
        description="Illustrative redundantly actuated 6-DOF hexapod: 8 UPS legs on circles of radius 0.5 m (base) "
                    "and 0.25 m (platform); not a published design, a test and example geometry for the general "
                    "m-leg, n-DOF code.",
        source="redkin example (user-defined design)",
    )


LIBRARY_NOTE = ("Geometry exactly as docs/reference-machines.md; the actuator ranges and joint limits are "
                "illustrative (chosen so that the whole workspace box is reachable), not from a publication.")


def _box(lower, upper, step, window):
    return WorkspaceSettings(lower=lower, upper=upper, step=step, window=window)


def _xy(legs, joint=None):
    """Paths of the x, y components of a joint point (or of the platform point) of legs (from 1)."""
    where = "platform" if joint is None else f"joints[{joint}].point"
    return [f"legs[{i}].{where}[{c}]" for i in legs for c in (1, 2)]


#: [design] of 4-RRR: radii of the base, elbow and platform joints (link lengths follow), >= 90 % of the box reachable.
RRR4_DESIGN = {"variables": {
    "base_radius": _variable(1.0, 0.7, 1.3, _xy(range(1, 5), 1), "scale of the actuated joints' distance from the centre"),
    "elbow_radius": _variable(1.0, 0.8, 1.2, _xy(range(1, 5), 2), "scale of the elbows' distance from the centre"),
    "platform_radius": _variable(1.0, 0.5, 1.5, _xy(range(1, 5)) + _xy(range(1, 5), 3),
                                 "scale of the platform joints' distance from the centre"),
}, "constraints": {"min_reachable": 0.9}}

#: [design] of 3-PRS-UPS: radius of the PRS rails and of their platform joints, >= 90 % of the box reachable.
PRS_UPS_DESIGN = {"variables": {
    "rail_radius": _variable(1.0, 0.7, 1.3, _xy(range(1, 4), 2), "scale of the PRS rails' distance from the axis"),
    "platform_radius": _variable(1.0, 0.7, 1.3, _xy(range(1, 4)) + _xy(range(1, 4), 3),
                                 "scale of the PRS legs' S joints on the platform"),
}, "constraints": {"min_reachable": 0.9}}


def _points(legs, joint=None):
    """Paths of whole joint points (3-vectors) of legs (from 1), or of the platform points (joint None)."""
    return [f"legs[{i}].{'platform' if joint is None else f'joints[{joint}].point'}" for i in legs]


def _rotate(default, lower, upper, turns, description):
    """A rotate design variable: turns = [(axis, paths), ...], each rotated about its axis by (x - default) rad."""
    return {"default": default, "lower": lower, "upper": upper,
            "rotate": [{"axis": list(axis), "paths": paths} for axis, paths in turns], "description": description}


#: [design] of 4-RPR: base and platform radii and the twist of the platform joints on their circle
#: (the P actuators stay along the line of their revolutes), >= 90 % of the box reachable.
RPR4_DESIGN = {"variables": {
    "base_radius": _variable(1.0, 0.7, 1.3, _xy(range(1, 5), 1), "scale of the base revolutes' distance from the centre"),
    "platform_radius": _variable(1.0, 0.5, 1.5, _xy(range(1, 5)) + _xy(range(1, 5), 3),
                                 "scale of the platform revolutes' distance from the centre"),
    "platform_twist": _rotate(0.0, -0.6, 0.6, [((0, 0, 1), _points(range(1, 5)) + _points(range(1, 5), 3))],
                              "angle [rad] the platform revolutes turn on their circle (about Z)"),
}, "constraints": {"min_reachable": 0.9}}

#: [design] of tricept-4UPS: radii of the UPS legs' base U and platform S joints and the twist of the S
#: joints on their circle (legs 1-4; the passive central leg is leg 5), >= 90 % of the box reachable.
TRICEPT_DESIGN = {"variables": {
    "base_radius": _variable(1.0, 0.7, 1.3, _xy(range(1, 5), 1), "scale of the base U joints' distance from the axis"),
    "platform_radius": _variable(1.0, 0.6, 1.5, _xy(range(1, 5)) + _xy(range(1, 5), 3),
                                 "scale of the platform S joints' distance from the axis"),
    "platform_twist": _rotate(0.0, -0.6, 0.6, [((0, 0, 1), _points(range(1, 5)) + _points(range(1, 5), 3))],
                              "angle [rad] the S joints turn on their circle (about Z)"),
}, "constraints": {"min_reachable": 0.9}}

#: [design] of 6-UPS+1: the platform radius and the half angles of the leg pairs on the base and the
#: platform circles (legs 1, 3, 5 at pair centre - half, 2, 4, 6 at + half; leg 7 stays), base U axes
#: turning with their joints, >= 90 % of the box reachable.
_ODD, _EVEN = (1, 3, 5), (2, 4, 6)
STEWART1_DESIGN = {"variables": {
    "platform_radius": _variable(1.0, 0.7, 1.3, _xy(range(1, 8)) + _xy(range(1, 8), 3),
                                 "scale of the platform S joints' distance from the centre"),
    "base_half_angle": _rotate(round(float(np.radians(45.0)), 15), round(float(np.radians(30.0)), 15),
                               round(float(np.radians(55.0)), 15),
                               [((0, 0, -1), _points(_ODD, 1) + [f"legs[{i}].joints[1].axes[*]" for i in _ODD]),
                                ((0, 0, 1), _points(_EVEN, 1) + [f"legs[{i}].joints[1].axes[*]" for i in _EVEN])],
                               "half the angle [rad] between the base U joints of a leg pair (45 deg in the source)"),
    "platform_half_angle": _rotate(round(float(np.radians(15.0)), 15), round(float(np.radians(5.0)), 15),
                                   round(float(np.radians(40.0)), 15),
                                   [((0, 0, -1), _points(_ODD) + _points(_ODD, 3)),
                                    ((0, 0, 1), _points(_EVEN) + _points(_EVEN, 3))],
                                   "half the angle [rad] between the platform S joints of a leg pair (15 deg in the source)"),
}, "constraints": {"min_reachable": 0.9}}

#: [design] tables of the gallery machines that have one.
GALLERY_DESIGNS = {"4-RPR": RPR4_DESIGN, "6-UPS+1": STEWART1_DESIGN}


def rrr4():
    """4-RRR (docs/reference-machines.md): planar, revolute actuators at the base, p = (x, y, phi) by the explicit x-y-phi pattern."""
    _, chains = examples.rrr4()
    ranges = [[float(c.home_values[0]) - 2.5, float(c.home_values[0]) + 2.5] for c in chains]
    return from_chains(
        "4-RRR", chains, XYPhi(), ranges, reference=[0.0, 0.0, 0.0], modes=["elbow counter-clockwise"] * 4,
        labels=["RRR"] * 4, workspace=_box([-0.2, -0.2, -0.3], [0.2, 0.2, 0.3], [0.05, 0.05, 0.05], [0.1, 0.1, 0.1]),
        poses={"home": [0.0, 0.0, 0.0]}, description="Planar 4-RRR with revolute actuators at the base (docs/reference-machines.md). " + LIBRARY_NOTE,
        source="docs/reference-machines.md (4-RRR); illustrative ranges", design=RRR4_DESIGN,
    )


def prs_ups():
    """3-PRS-UPS (docs/reference-machines.md): actuated sliders on vertical rails, parasitic x, y, gamma derived; a UPS leg."""
    motion, chains = examples.prs_ups()
    return from_chains(
        "3-PRS-UPS", chains, motion, [[-0.3, 0.5]] * 3 + [[0.2, 1.0]], modes=["slider below"] * 3 + [None],
        labels=["PRS"] * 3 + ["UPS"], tool=[0.0, 0.0, 0.1],
        workspace=_box([0.35, -0.25, -0.25], [0.55, 0.25, 0.25], [0.02, 0.05, 0.05], [0.1, 0.1, 0.1]),
        poses={"home": [0.45, 0.0, 0.0]}, description="3-PRS-UPS: three PRS legs (parasitic motion) and one UPS leg (docs/reference-machines.md). " + LIBRARY_NOTE,
        source="docs/reference-machines.md (3-PRS-UPS); illustrative ranges", design=PRS_UPS_DESIGN,
    )


def tricept():
    """tricept-4UPS (docs/reference-machines.md): a passive central U-P leg, four actuated UPS legs, p = (s, alpha, beta)."""
    motion, chains = examples.tricept()
    motion = DerivedMotion(LocalXYZRxRyRz(), ("s", "alpha", "beta"), motion.chains, motion.reference)
    return from_chains(
        "tricept-4UPS", chains, motion, [[0.3, 1.3]] * 4, labels=["UP"] + ["UPS"] * 4, tool=[0.0, 0.0, 0.2],
        workspace=_box([0.5, -0.3, -0.3], [0.9, 0.3, 0.3], [0.05, 0.05, 0.05], [0.1, 0.1, 0.1]),
        poses={"home": [0.7, 0.0, 0.0]},
        description="Tricept with four actuated UPS legs and a passive central U-P leg: R = Rx(alpha) Ry(beta), "
                    "r = R (0, 0, s) (docs/reference-machines.md). " + LIBRARY_NOTE,
        source="docs/reference-machines.md (tricept-4UPS); illustrative ranges", design=TRICEPT_DESIGN,
    )


def library_header(what: str) -> str:
    return "redkin model file: SI units (m), angles in rad.\n" + what + "\nGenerated by tools/make_model_files.py from the chain builders."


#: Working-mode names of the gallery machines whose legs have more than one IK branch (the branch is
#: the one through the reference configuration; chains/gallery.py says which).
GALLERY_MODES = {"3-PRS": "slider below", "xy-3RR": "elbow counter-clockwise", "xy-2RR": "elbow counter-clockwise"}


def from_gallery(build):
    """A builder of a model from a chains.gallery builder: its chains, motion, strokes and study metadata
    (box, step, window, nominal pose "home"); the non-redundant machine it extends goes in the description."""

    def model():
        g = build()
        extends = (f" It extends {g.extends} (the same machine without leg(s) "
                   f"{', '.join(map(str, g.extra_legs))})." if g.extends else "")
        return from_chains(
            g.name, g.legs, g.motion, [list(s) for s in g.strokes], tool=list(g.tool),
            modes=[GALLERY_MODES.get(g.name)] * len(g.legs), labels=[leg.letters for leg in g.legs],
            workspace=_box(list(g.lower), list(g.upper), list(g.step), list(g.window)),
            poses={"home": list(g.nominal)}, description=g.description + extends, source=g.source,
            **({"design": GALLERY_DESIGNS[g.name]} if g.name in GALLERY_DESIGNS else {}),
        )

    model.__doc__ = build.__doc__
    return model


#: Shipped chain models: name -> builder (adding a machine is one line; chains/gallery.py builders go here).
REGISTRY = {
    "4-RRR": rrr4,
    "3-PRS-UPS": prs_ups,
    "tricept-4UPS": tricept,
} | {name: from_gallery(build) for name, build in GALLERY.items()}


def files() -> dict[str, str]:
    """Path -> text of every shipped model file."""
    A, B = paper_models()
    library = {
        f"src/redkin/models/{name}.toml": model_to_toml(build(), library_header(build.__doc__.strip().splitlines()[0]))
        for name, build in REGISTRY.items()
    }
    return library | {
        "src/redkin/models/A.toml": model_to_toml(A, HEADER.format(what="Manipulator A of the paper (before optimisation).")),
        "src/redkin/models/B.toml": model_to_toml(B, HEADER.format(what="Manipulator B of the paper (after optimisation, lambda* of Eq. 32).")),
        "src/redkin/models/hexa8.toml": model_to_toml(
            hexa8(), "redkin model file: SI units (m), angles in rad.\n"
            "Example of a user-defined 6-DOF design with actuation redundancy (m = 8, n = 6)."),
    }


#: Tolerances of ``--check`` on every number of a file (a NumPy version's last digits): relative,
#: and absolute [m or rad] for the round-off zeros (6.1e-17 for cos(pi / 2)).
CHECK_RTOL = 1e-12
CHECK_ATOL = 1e-15
_NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?(?![\w.])")


def same_file(old: str, new: str, rtol: float = CHECK_RTOL, atol: float = CHECK_ATOL) -> bool:
    """Whether two model-file texts agree: the text between the numbers exactly, the numbers to
    ``rtol`` relative or ``atol`` absolute."""
    if old == new:
        return True
    if _NUMBER.sub("#", old) != _NUMBER.sub("#", new):
        return False
    a = np.array([float(x) for x in _NUMBER.findall(old)])
    b = np.array([float(x) for x in _NUMBER.findall(new)])
    scale = np.maximum(np.abs(a), np.abs(b))
    return bool(np.all(np.abs(a - b) <= rtol * scale + atol))


def stale_files(generated: dict[str, str]) -> list[str]:
    """The shipped files that differ from ``generated`` (path -> text) beyond :func:`same_file`."""
    stale = []
    for path, text in generated.items():
        with open(path, encoding="utf-8") as f:
            if not same_file(f.read(), text):
                stale.append(path)
    return stale


if __name__ == "__main__":
    check = "--check" in sys.argv[1:]  # only compare: exit 1 when a shipped file is stale
    generated = files()
    stale = stale_files(generated) if check else []
    for path, text in generated.items():
        if not check:
            if stale_files({path: text}):  # a file the same to the tolerance is kept (no NumPy digit churn)
                with open(path, "w", encoding="utf-8") as f:
                    f.write(text)
                print(f"wrote {path}")
            m = load_model(path)
            print(f"{m.name}: m = {m.m}, n = {m.n}, {m.topology}")
    if stale:
        sys.exit(f"stale model file(s), regenerate with python tools/make_model_files.py: {', '.join(stale)}")
