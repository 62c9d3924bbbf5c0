"""The paper's machine as code: the symmetric RPU-UPR-2UPU family of design vector lambda (Sec. 3.1,
Eq. 30), its constants (l0, tool length l, stroke, workspace grid; Eq. 31, conventions.md), the test
trajectory of Eq. (33) and the strategies of Table 5.

The shipped models A and B (``redkin.load_model("A")``) are members of the family, written as model
files by tools/make_model_files.py; a model file names the Eq. (33) trajectory as the generator
"paper-eq33" (:data:`redkin.cases.GENERATORS`). Everything here is an application of the general
layers below (model, analysis) to this one machine.
"""

from __future__ import annotations

import numpy as np

from .. import validate
from ..analysis.monte_carlo import window_pair
from ..analysis.trajectory import MAX_SAMPLES, Strategy, all_strategies
from ..validate import count
from ..errors import InputError
from ..model import JointAxis, Leg, Manipulator, WorkspaceSettings, ZBetaGamma
from ..model.fields import is_number, number

PAPER_L0 = 0.5  # [m] initial limb length l0, the dimensional factor of Eq. (30)
PAPER_TOOL_LENGTH = 0.2  # [m] l, Eq. (31)
PAPER_STROKE = (0.48, 0.80)  # [m] conventions.md
PAPER_WORKSPACE = WorkspaceSettings(
    lower=[0.30, -0.2, -0.2], upper=[1.00, 0.2, 0.2], step=[0.05] * 3, window=[0.1] * 3
)
PAPER_SOURCE = (
    "Kinematic performance evaluation method of a 3-DOF redundantly actuated parallel "
    "manipulator (RPU-UPR-2UPU for friction stir welding); geometry per conventions.md"
)


def family_points(lam, l0: float = PAPER_L0) -> tuple[np.ndarray, np.ndarray]:
    """Joint centres of the symmetric RPU-UPR-2UPU family for design vectors lam (..., 4).

    Returns A (..., 4, 3) platform points (platform frame) and B (..., 4, 3) base points [m]:
    A = (0, a1, 0), (-a2, 0, 0), (0, -a1, 0), (a2, 0, 0); B likewise with b1, b2;
    [a1, a2, b1, b2] = lambda l0 (Eq. 30, conventions.md).
    """
    lam = np.asarray(lam, dtype=float)
    if lam.shape[-1:] != (4,) or not np.isfinite(lam).all() or (lam <= 0).any():
        raise InputError(f"lambda: expected positive ratios [|a1|, |a2|, |b1|, |b2|] / l0 of shape (..., 4), got {lam.tolist()}")
    if not (is_number(l0) and np.isfinite(l0) and l0 > 0):
        raise InputError(f"l0: expected a positive length [m], got {l0!r}")
    a1, a2, b1, b2 = np.moveaxis(np.round(lam * l0, 12), -1, 0)  # 0.6 * 0.5 -> 0.3, not 0.30000000000000004
    zero = np.zeros_like(a1)

    def points(u, v):
        return np.stack(
            [np.stack(c, -1) for c in ((zero, u, zero), (-v, zero, zero), (zero, -u, zero), (v, zero, zero))], -2
        )

    return points(a1, a2), points(b1, b2)


def from_design_vector(
    lam,
    l0: float = PAPER_L0,
    *,
    name: str = "design",
    tool_length: float = PAPER_TOOL_LENGTH,
    stroke=PAPER_STROKE,
    theta=None,
    workspace: WorkspaceSettings | None = PAPER_WORKSPACE,
    description: str = "",
    source: str = PAPER_SOURCE,
) -> Manipulator:
    """The symmetric RPU-UPR-2UPU manipulator of design vector lambda (Eq. 30).

    lambda = [|a1|, |a2|, |b1|, |b2|] / l0 (4,) [-]; l0 [m]. Base joints
    B1 = (0, b1, 0), B2 = (-b2, 0, 0), B3 = (0, -b1, 0), B4 = (b2, 0, 0);
    platform joints A_i likewise with a1, a2 (platform frame). Chains 1 and 3:
    R about X at B_i, U (X, then v) at A_i; chains 2 and 4: U (X, then v) at
    B_i, U (v, then u) at A_i (conventions.md, joint axes).
    """
    lam = validate.finite_array(lam, "lambda", 4, "(4,) [|a1|, |a2|, |b1|, |b2|] / l0")
    if lam.shape != (4,):
        raise InputError(f"lambda: expected shape (4,), got {lam.shape}")
    l0 = number(l0, "l0", "a positive length [m]")
    tool_length = number(tool_length, "tool_length", "a length [m]")
    A, B = family_points(lam, l0)
    X = JointAxis("base", [1, 0, 0])
    v = JointAxis("platform", [0, 1, 0])
    u = JointAxis("platform", [1, 0, 0])
    rpu = dict(joints="RPU", base_axes=(X,), platform_axes=(X, v), stroke=stroke)
    upu = dict(joints="UPU", base_axes=(X, v), platform_axes=(v, u), stroke=stroke)
    legs = (
        Leg("chain 1", base_point=B[0], platform_point=A[0], label="RPU", **rpu),
        Leg("chain 2", base_point=B[1], platform_point=A[1], label="UPU", **upu),
        # The paper names chain 3 U-P-R: the same chain read from the platform side.
        Leg("chain 3", base_point=B[2], platform_point=A[2], label="UPR", **rpu),
        Leg("chain 4", base_point=B[3], platform_point=A[3], label="UPU", **upu),
    )
    return Manipulator(
        name=name,
        legs=legs,
        parameterisation=ZBetaGamma(),
        tool=[0.0, 0.0, tool_length],
        theta=theta,
        workspace=workspace,
        # gamma = 0 is a constraint singularity of this joint assignment (the wrench of chains
        # 2 and 4 degenerates into the common couple; the screw check finds 4 DOF there), so the
        # nominal pose sits at gamma != 0, inside both paper windows' gamma range.
        poses={"home": [0.6, 0.0, -0.1]},
        description=description or f"RPU-UPR-2UPU, lambda = {lam.tolist()}, l0 = {l0} m",
        source=source,
        design={"family": "rpu-upr-2upu", "lambda": lam.tolist(), "l0": float(l0)},
    )


def design_vector(model: Manipulator) -> np.ndarray:
    """lambda (4,) of an RPU-UPR-2UPU family member, read back from its geometry."""
    l0 = float(model.design.get("l0", PAPER_L0))
    A, B = model.platform_points, model.base_points
    return np.array([A[0, 1], -A[1, 0], B[0, 1], -B[1, 0]]) / l0



# ---------------------------------------------------------------- Eq. (33): the test trajectory


def paper_trajectory(window, samples: int = 401, duration: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """The trajectory of Eq. (33) in the window (lower, upper) of (z, beta, gamma).

    z = z_min + 0.025 t, beta = mean(beta) + 0.05 sin(pi t), gamma = mean(gamma) + 0.05 cos(pi t),
    t in [0, duration] s, ``samples`` uniform samples. Returns t (T,) [s], poses (T, 3).
    """
    lower, upper = window_pair(window, "two (z, beta, gamma) poses")
    lower, upper = (validate.finite_array(w, "window", 3, "(3,) (z, beta, gamma)") for w in (lower, upper))
    if lower.shape != (3,) or upper.shape != (3,):
        raise InputError(f"window: expected (lower, upper), two (z, beta, gamma) poses, got shapes {lower.shape}, {upper.shape}")
    samples = count(samples, "samples", 2, MAX_SAMPLES)
    try:
        ok = not isinstance(duration, (bool, np.bool_)) and bool(np.isfinite(duration) and duration > 0)
    except TypeError:
        ok = False
    if not ok:
        raise InputError(f"duration: expected a positive finite time [s], got {duration!r}")
    t = np.linspace(0.0, duration, samples)
    p = np.stack(
        (
            lower[0] + 0.025 * t,
            0.5 * (lower[1] + upper[1]) + 0.05 * np.sin(np.pi * t),
            0.5 * (lower[2] + upper[2]) + 0.05 * np.cos(np.pi * t),
        ),
        axis=-1,
    )
    return t, p



def paper_strategies(model: Manipulator) -> list[Strategy]:
    """The rows of Table 5 for ``model``: every fixed force chain (m - n = 1; chain 1 first) or fixed
    counterpart, then the switching strategies argmin E, EX, EY, EZ. These are all the strategies
    redkin compares (:func:`redkin.analysis.trajectory.all_strategies`, the default of
    :func:`~redkin.analysis.trajectory.simulate_trajectory`), in the table's order."""
    return all_strategies(model)
