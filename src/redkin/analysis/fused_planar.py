"""The fused compiled kernel of planar x-y machines (n = 2): :func:`planar_plan` says whether it repeats a
model's fast path (``kinematics.fast_state_T`` on the closed-form planar motion of ``chains.planar``, p = (x, y),
gamma from an R-R arm) and gives its arrays (the kernel knows no model); :func:`planar_indices` and
:func:`planar_lfni_values` run :mod:`redkin.kernels.lfni_planar`. The models: xy-2RR, xy-3RR and their designs.
Equal to the NumPy reference bit for bit (tests/test_kernels_lfni_planar.py).
"""

from __future__ import annotations

import weakref

import numpy as np

from ..chains.solve import RANK_RTOL
from ..core.linalg import SINGULAR_RTOL
from ..kernels.backend import apply_threads, hot_path, readonly
from .fused import ACTUATION_TOL

#: Per model (immutable): its plan, built once.
_PLANS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def cached_planar_plan(model):
    """:func:`planar_plan`, once per model."""
    if model not in _PLANS:
        _PLANS[model] = planar_plan(model)
    return _PLANS[model]


def planar_plan(model):
    """The kernel's arguments (a dict) for a :func:`~redkin.analysis.kinematics.fast_model` with n = 2 on a planar
    motion whose arm fixes gamma (``chains.planar.PlanarMotion`` with ``kg`` -1), one actuator per leg, every
    leg an arm (``PlanarArmIK``) or a planar R-R-R leg (``PlanarRRIK``) driven at its base; else None."""
    from ..chains.closed_forms import PlanarRRIK
    from ..chains.planar import PlanarArmIK
    from ..kernels.lfni_planar import ARM, PLANAR_RR
    from ..model.pose import DerivedPose
    from .kinematics import fast_model

    par = model.parameterisation
    if model.n != 2 or type(par) is not DerivedPose or par.motion.fast or any(model.distance_actuators):
        return None
    pm = par.planar
    if pm is None or pm.kg >= 0 or len(model.kernel_legs) != model.m or not fast_model(model):
        return None
    m = model.m
    kind, geo, rr_v, sc, mode = np.zeros(m, np.int64), np.zeros((m, 4, 3)), np.zeros((m, 3, 3)), np.zeros((m, 5)), np.zeros(m)
    for i, leg in enumerate(model.kernel_legs):
        chain = leg.chain
        cf = chain.closed_form
        if type(cf) is PlanarArmIK and cf.actuates(chain):
            kind[i] = ARM
            geo[i, :2] = cf.base_point, cf.platform_point
            sc[i, :4] = cf.l1, chain.home_values[0], cf.reference, ACTUATION_TOL
        elif type(cf) is PlanarRRIK and cf.actuates(chain):
            kind[i] = PLANAR_RR
            base, elbow = [j for j in chain.joints if j.n_coords][:2]  # as PlanarRRIK.actuator_row_T
            e0 = elbow.point - cf.base_point
            z = np.asarray(base.axis, float)
            geo[i, :3] = cf.base_point, cf.platform_point, (cf.l1**2, cf.l2**2, 2.0 * cf.l1)
            rr_v[i] = e0, np.cross(z, e0), z
            sc[i] = float(z @ e0), chain.home_values[0], 1e-12 * cf.l1 * cf.l2, ACTUATION_TOL, cf.reference_angles[0]
            mode[i] = cf.mode
        else:
            return None
    bx, by, l1, l2, arm_mode, u0x, u0y = pm.arm
    mo = np.array([bx, by, l1, l2, arm_mode, u0x, u0y, l1 * l1, l2 * l2, 2.0 * l1, u0x * u0x + u0y * u0y,
                   RANK_RTOL * l1 * l2, np.cos(pm.gamma0), np.sin(pm.gamma0), pm.z0, 0.0])  # planar_motion_T's scalars
    leg_of = {id(leg.chain.closed_form): i for i, leg in enumerate(model.kernel_legs)}  # a chain that is a leg: its test once
    reach = np.array([[*cf.base_point, *cf.platform_point, cf.l1**2, cf.l2**2, 2.0 * cf.l1, leg_of.get(id(cf), -1)]
                      for cf in pm.reach], float).reshape(-1, 10)
    c = np.ascontiguousarray
    return dict(kx=pm.kx, ky=pm.ky, z0=pm.z0, mo=mo, reach=c(reach), kind=kind, geo=geo, rr_v=rr_v, sc=sc, mode=mode,
                lo=c(model.strokes[:, 0], float), hi=c(model.strokes[:, 1], float), tool=c(model.tool, float),
                theta=c(model.theta, float))


def planar_local_indices(model, pT: np.ndarray, subsets, plan, full: bool = True) -> tuple:
    """E (N, s), E_dir (N, s, 3), lfni (N,), argmin (N,), reason code (N,) int8 at poses pT (2, N) [m] by
    :mod:`redkin.kernels.lfni_planar`; ``full`` False: E, E_dir not computed (one row)."""
    from ..kernels.lfni_planar import planar_indices_T, planar_inputs_T

    pT = np.ascontiguousarray(pT, float)
    N = pT.shape[1]
    legs = np.ascontiguousarray(np.asarray(subsets, np.int64).reshape(-1, 2))
    with hot_path(N):
        apply_threads(N)
        F, theta1, cx, cos_in = planar_inputs_T(*readonly(pT, plan["kx"], plan["ky"], plan["mo"], plan["reach"], plan["kind"], plan["geo"]))
        with np.errstate(invalid="ignore", divide="ignore"):  # PlanarArmIK / PlanarRRIK: NumPy's arctan2 and arccos,
            np.arctan2(theta1, cx, out=theta1)  # in place (an arm's row adds mode 0 x arccos(1) = +0: its wrap is the same)
            np.arccos(cos_in, out=cos_in)
            cos_in *= plan["mode"][:, None]
            theta1 += cos_in
        return planar_indices_T(*readonly(pT, plan["kx"], plan["ky"], plan["z0"], F, theta1, plan["kind"], plan["geo"],
                                          plan["rr_v"], plan["sc"], plan["lo"], plan["hi"], plan["tool"], plan["theta"], legs,
                                          SINGULAR_RTOL, bool(full)))


def planar_indices(model, pT: np.ndarray, subsets, batch: tuple) -> tuple:
    """E (..., s), E_dir (..., s, 3), lfni, argmin, reason code (...,) (leading shape ``batch``) of a
    :func:`planar_plan` model at poses pT (2, N): the fields of ``indices.LocalIndices`` in its order."""
    E, E_dir, lfni, argmin, code = planar_local_indices(model, pT, subsets, cached_planar_plan(model))
    s = len(subsets)
    return E.reshape(batch + (s,)), E_dir.reshape(batch + (s, 3)), lfni.reshape(batch), argmin.reshape(batch), code.reshape(batch)


def planar_lfni_values(model, pT: np.ndarray, subsets) -> np.ndarray | None:
    """LFNI (N,) at poses pT (2, N), +inf where unreachable (``workspace.lfni_values_T``), without E(S); None
    where :func:`planar_plan` does not serve the model."""
    plan = cached_planar_plan(model)
    if plan is None:
        return None
    return planar_local_indices(model, pT, subsets, plan, full=False)[2]
