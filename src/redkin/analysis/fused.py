"""Which fused compiled kernel serves a model, and the one of chain models with closed-form legs.

:func:`fused_frames`: the distance-leg models whose kernels compute their frames themselves
(:mod:`redkin.kernels.lfni_zbg`). :func:`chain_plan` says whether a model's fast path (``kinematics.fast_state_T``) is one the kernel
repeats, and gives its arrays (the kernel knows no model); :func:`chain_local_indices` runs it. The
models: a tricept's central U-P motion, the 3-PRS hinge-plane motion and the x-y-phi pattern with
distance legs, rail-link (PRS) sliders and planar RR legs driven at the base (tricept-4UPS, 3-PRS-UPS,
4-RRR and their designs), and the x-y-z pattern with arms whose forearms are parallelograms (delta-4,
orthoglide-3PRPaR). Equal to the NumPy reference bit for bit (tests/test_kernels_lfni_chain.py).
"""

from __future__ import annotations

import weakref

import numpy as np

from ..core.linalg import SINGULAR_RTOL
from ..kernels.backend import PARALLEL_MIN_POSES, apply_threads, hot_path, readonly, share_among_threads, threads
from ..kernels.tables import kernel_tables
from ..model.pose import ZBetaGamma

#: The motion's Newton as ``DerivedPose.motion_T`` solves it (``DerivedMotion.solve_T``: tol 1e-13 [m],
#: 60 iterations -> 12 Newton steps, step_tol 1e-14, y_max 1e3), as ``forward._newton_prs3_T`` passes it.
PRS3_NEWTON = (1e-13, 12.0, 1e-14, 1e3, SINGULAR_RTOL)
#: The closed forms' closure tolerance [m] (``chains.motion.actuation_T``'s default).
ACTUATION_TOL = 1e-12


def fused_frames(model) -> bool:
    """Whether the compiled kernels compute this model's frames themselves: distance legs with the
    z-beta-gamma pose (n = 3; the paper's models A and B and the design family). Other models pass
    their frames (``parameterisation.frames_T``) to the kernels."""
    return model.is_explicit_distance and model.n == 3 and type(model.parameterisation) is ZBetaGamma


def _motion_arrays(model):
    """(code, mo_k, mo_geo, mo_f, mo_s) of the model's motion for the kernel, or None."""
    from ..chains.motion import XYZRxRyRz
    from ..kernels.lfni_chain import CENTRAL_UP, PRS3, XY_PHI, XYZ as XYZ_MOTION
    from ..model.pose import XYZ, DerivedPose, XYPhi, central_up_leg

    par = model.parameterisation
    dummy = (np.zeros(3, np.int64), np.zeros((4, 3, 3)), np.zeros(5), np.zeros((3, 3)))
    if type(par) is XYPhi:
        return (XY_PHI, *dummy)
    if type(par) is XYZ:
        return (XYZ_MOTION, *dummy)
    if type(par) is not DerivedPose:
        return None
    mo = par.motion
    pm = None if mo.fast else par.planar
    if pm is not None and pm.explicit and (pm.kx, pm.ky, pm.kg) == (0, 1, 2) and pm.z0 == 0.0:  # planar_motion_T: XYPhi's frames
        return (XY_PHI, *dummy)
    if not mo.fast and central_up_leg(mo) is not None:  # DerivedPose.motion_T's closed form
        k = np.array([mo.independent.index(c) for c in ("s", "alpha", "beta")], np.int64)
        return (CENTRAL_UP, k, *dummy[1:])
    if (mo.fast and type(mo.description) is XYZRxRyRz and len(mo.chains) == 3
            and list(mo.index_independent) == [2, 3, 4] and list(mo.index_dependent) == [0, 1, 5]):
        st = mo._stack
        geo = np.ascontiguousarray(np.stack((st.base, st.hinge, st.platform, st.rail)), float)
        sc = np.ascontiguousarray(np.stack((mo.reference[mo.index_dependent], st.length, np.sum(st.hinge * st.base, axis=1))), float)
        return (PRS3, dummy[0], geo, np.array(PRS3_NEWTON, float), sc)
    return None


#: Per model (immutable): its plan, built once (a streamed GFNI calls the kernel per chunk).
_PLANS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def cached_chain_plan(model):
    """:func:`chain_plan`, once per model."""
    if model not in _PLANS:
        _PLANS[model] = chain_plan(model)
    return _PLANS[model]


def chain_plan(model):
    """The kernel's arguments for the model (a dict), or None where the fused kernel does not repeat its
    fast path: n = 3, :func:`~redkin.analysis.kinematics.fast_model`, a motion of :mod:`redkin.kernels.lfni_chain`
    and every actuated leg a distance leg, a rail-link slider, (x-y-phi only) a planar RR leg at its base or
    an arm with a parallelogram forearm at its shoulder."""
    from ..chains.closed_forms import PlanarRRIK, RailLinkIK
    from ..chains.parallelogram_forms import ArmParallelogramIK
    from ..kernels.arm_parallelogram import stroke_arc
    from ..kernels.lfni_chain import ARM_PARALLELOGRAM, DISTANCE, PLANAR_RR, RAIL_LINK, XY_PHI
    from .kinematics import fast_model

    if model.n != 3 or model.is_explicit_distance or not fast_model(model):
        return None
    motion = _motion_arrays(model)
    if motion is None:
        return None
    m = model.m
    if len(model.kernel_legs) != m:
        return None
    kind = np.zeros(m, np.int64)
    A, B = np.zeros((m, 3)), np.zeros((m, 3))
    rl_geo, rl_sc = np.zeros((m, 4, 3)), np.zeros((m, 6))
    rr_v, rr_f, rr_l = np.zeros((m, 6, 3)), np.zeros((m, 5)), np.ones((m, 3))
    mode = np.zeros(m)
    pa_v, pa_f = np.zeros((m, 8, 3)), np.zeros((m, 11))
    base_cos, platform_cos = np.full(m, -3.0), np.full(m, -3.0)
    for i, leg in enumerate(model.kernel_legs):
        if model.distance_actuators[i]:
            kind[i] = DISTANCE
            A[i], B[i] = model.platform_points[i], model.base_points[i]
            if getattr(leg, "base_cone_max", None) is not None:  # reachability_T's np.cos of the limit
                base_cos[i] = np.cos(leg.base_cone_max)
            if getattr(leg, "platform_cone_max", None) is not None:
                platform_cos[i] = np.cos(leg.platform_cone_max)
            continue
        chain = leg.chain
        cf = chain.closed_form
        if type(cf) is RailLinkIK and cf.actuates(chain):
            kind[i] = RAIL_LINK
            rl_geo[i] = (cf.base_point, cf.rail, cf.hinge, cf.platform_point)
            rl_sc[i] = (cf.length, cf.length**2, cf.mode, chain.home_values[0], cf.slider0, 0.0)
        elif type(cf) is PlanarRRIK and cf.actuates(chain) and motion[0] == XY_PHI:
            kind[i] = PLANAR_RR
            base, elbow = [j for j in chain.joints if j.n_coords][:2]  # as PlanarRRIK.actuator_row_T
            e0 = elbow.point - cf.base_point
            z = np.asarray(base.axis, float)
            rr_v[i, :5] = (cf.base_point, cf.platform_point, e0, np.cross(z, e0), z)
            rr_f[i] = (float(z @ e0), chain.home_values[0], 1e-12 * cf.l1 * cf.l2, ACTUATION_TOL, cf.reference_angles[0])
            rr_l[i] = (cf.l1**2, cf.l2**2, 2.0 * cf.l1)
            mode[i] = cf.mode
        elif type(cf) is ArmParallelogramIK and cf.actuates(chain):
            arc = (1.0, 0.0, -2.0) if cf.slider else stroke_arc(*model.strokes[i], chain.home_values[0])
            if arc is None:  # an R shoulder's range past +-pi: no arc test
                return None
            kind[i] = ARM_PARALLELOGRAM
            pa_v[i] = (cf.base_point, cf.axis, cf.u_par, cf.u_perp, cf.omega_u, cf.platform_point, cf.hinge, cf.hinge_home)
            pa_f[i] = (float(cf.slider), cf.mode, cf.length, cf.length**2, cf.half_u2_minus_l2, chain.home_values[0],
                       ACTUATION_TOL, cf.singular_power, *arc)
        else:
            return None
    c = np.ascontiguousarray
    return dict(motion=motion, kind=kind, A=c(A), B=c(B), ra_fma=int(np.sum(kind == DISTANCE)) >= 2, rl_geo=rl_geo,
                rl_sc=rl_sc, rr_v=rr_v, rr_f=rr_f, rr_l=rr_l, mode=mode, planar=bool(np.any(kind == PLANAR_RR)),
                lo=c(model.strokes[:, 0], float), hi=c(model.strokes[:, 1], float), base_cos=base_cos,
                platform_cos=platform_cos, tool=c(model.tool, float), pa_v=pa_v, pa_f=pa_f)


#: Poses per chunk of :func:`planar_angles`: its three (m, chunk) arguments stay in cache (4 legs: 384 KiB).
PLANAR_CHUNK = 4096


def planar_angles(plan, pT) -> np.ndarray:
    """arctan2(c_y, c_x) + mode arccos(cos_in) (m, N) [rad] of the planar RR legs (PlanarRRIK.proximal_T before
    the wrap): the arguments compiled (:func:`~redkin.kernels.lfni_chain.planar_rr_inputs_T`), NumPy's arctan2
    and arccos (their values are NumPy's, not libm's), chunk by chunk of :data:`PLANAR_CHUNK` poses, the chunks
    shared among the kernels' threads (both release the GIL): a serial pass here kept two threads at 1.7x."""
    from ..kernels.lfni_chain import planar_rr_inputs_T

    N, m = pT.shape[1], plan["mode"].shape[0]
    theta = np.empty((m, N))
    pT, rr_v, rr_l = readonly(pT, plan["rr_v"], plan["rr_l"])
    mode = plan["mode"][:, None]
    C = min(N, PLANAR_CHUNK)

    def work(starts) -> None:
        cy, cx, cos_in = np.empty((m, C)), np.empty((m, C)), np.empty((m, C))
        for lo in starts:
            hi = min(N, lo + C)
            planar_rr_inputs_T(pT, lo, hi, rr_v, rr_l, cy, cx, cos_in)
            k, out = hi - lo, theta[:, lo:hi]
            with np.errstate(invalid="ignore", divide="ignore"):
                np.arctan2(cy[:, :k], cx[:, :k], out=out)
                ci = np.arccos(cos_in[:, :k], out=cos_in[:, :k])
                ci *= mode
                out += ci

    share_among_threads(work, range(0, N, C), min(threads(), -(-N // C)) if N >= PARALLEL_MIN_POSES else 1)
    return theta


def chain_local_indices(model, pT: np.ndarray, subsets, plan, full: bool = True) -> tuple:
    """E (N, s), E_dir (N, s, 3), lfni (N,), argmin (N,), reason code (N,) int8 at poses pT (3, N) by
    :func:`redkin.kernels.lfni_chain.chain_indices_T`, and the indices (K,) of the poses it left to the
    reference (the 3-PRS Newton did not settle there). ``full`` False: E, E_dir are not computed (one row)."""
    from ..chains.solve import RANK_RTOL
    from ..kernels.lfni_chain import chain_indices_T

    pT = np.ascontiguousarray(pT, float)
    N = pT.shape[1]
    tables = kernel_tables(model.theta, subsets)
    with hot_path(N):
        apply_threads(N)
        theta1 = planar_angles(plan, pT) if plan["planar"] else np.zeros((model.m, 1))
        E, E_dir, lfni, argmin, code, rest = chain_indices_T(*readonly(
            pT, *plan["motion"], plan["kind"], plan["A"], plan["B"], plan["ra_fma"], plan["rl_geo"], plan["rl_sc"],
            ACTUATION_TOL, RANK_RTOL, plan["rr_v"], plan["rr_f"], theta1, plan["pa_v"], plan["pa_f"], plan["lo"], plan["hi"],
            plan["base_cos"], plan["platform_cos"], plan["tool"], *tables, SINGULAR_RTOL, bool(full)))
    return E, E_dir, lfni, argmin, code, np.flatnonzero(rest)


def distance_indices(model, pT: np.ndarray, subsets, batch: tuple) -> tuple:
    """E (..., s), E_dir (..., s, 3), lfni, argmin, reason code (...,) int8 (leading shape ``batch``) of a
    distance-leg model with n = 3 at poses pT (3, N) by the compiled kernels: the z-beta-gamma pose by
    :func:`redkin.kernels.lfni_zbg.zbg_indices_T` (vectorised, frames included), any other by
    :func:`redkin.kernels.lfni.distance_indices_T` from its frames; the fields of ``indices.LocalIndices``
    in its order."""
    from ..kernels.lfni import distance_indices_T

    zeros = model.parameterisation.structural_zeros
    zr, zw = zeros if zeros is not None else (np.zeros((3, 3), bool),) * 2
    cone = lambda x: -3.0 if x is None else float(np.cos(x))  # noqa: E731  (-3: no limit)
    legs = model.kernel_legs
    A, B = np.ascontiguousarray(model.platform_points, float), np.ascontiguousarray(model.base_points, float)
    tool = np.asarray(model.tool, float)
    limits = (np.ascontiguousarray(model.strokes[:, 0], float), np.ascontiguousarray(model.strokes[:, 1], float),
              np.array([cone(g.base_cone_max) for g in legs]), np.array([cone(g.platform_cone_max) for g in legs]))
    s, N = len(subsets), pT.shape[1]
    E, E_dir = np.empty((N, s)), np.empty((N, s, 3))
    lfni, argmin, code = np.empty(N), np.empty(N, np.intp), np.empty(N, np.int8)
    tables = kernel_tables(model.theta, subsets)
    if fused_frames(model):
        from ..kernels.lfni_zbg import zbg_indices_T

        with hot_path(N):
            apply_threads(N)
            zbg_indices_T(pT[0], pT[1], pT[1], pT[2], pT[2], False, A[None], B[None], tool, *limits,  # angles: trig in the kernel
                          *tables, SINGULAR_RTOL, E, E_dir, lfni, argmin, code)
    else:
        with hot_path(N):
            for lo in range(0, N, 1 << 18):  # one chunk's frames (pose-last) at a time
                sl = slice(lo, lo + (1 << 18))
                r, R, J_r, J_w = model.parameterisation.frames_T(np.ascontiguousarray(pT[:, sl]))  # contiguous: SIMD trig
                apply_threads(r.shape[1])
                e, ed, lfni[sl], argmin[sl], code[sl] = distance_indices_T(*readonly(
                    r, R, J_r, J_w, A, B, tool, np.asarray(zr, bool), np.asarray(zw, bool), *limits, *tables, SINGULAR_RTOL))
                E[sl], E_dir[sl] = e, ed
    return E.reshape(batch + (s,)), E_dir.reshape(batch + (s, 3)), lfni.reshape(batch), argmin.reshape(batch), code.reshape(batch)


def chain_indices(model, pT: np.ndarray, subsets, batch: tuple, reference) -> tuple:
    """E (..., s), E_dir (..., s, 3), lfni, argmin, reason code (...,) int8 (leading shape ``batch``) of a
    :func:`chain_plan` model at poses pT (3, N): the fused kernel, the poses it leaves (a 3-PRS Newton that did
    not settle, an arm at a stroke end) by ``reference`` (``indices.reference_indices_T``); the fields of
    ``indices.LocalIndices`` in its order."""
    E, E_dir, lfni, argmin, code, rest = chain_local_indices(model, pT, subsets, cached_chain_plan(model))
    if rest.size:
        ref = reference(model, np.ascontiguousarray(pT[:, rest]), subsets)
        E[rest], E_dir[rest], lfni[rest], argmin[rest], code[rest] = ref.E, ref.E_dir, ref.lfni, ref.argmin, ref.reason_code
    s = len(subsets)
    return E.reshape(batch + (s,)), E_dir.reshape(batch + (s, 3)), lfni.reshape(batch), argmin.reshape(batch), code.reshape(batch)


def chain_lfni_values(model, pT: np.ndarray, subsets, reference) -> np.ndarray | None:
    """LFNI (N,) at poses pT (3, N), +inf where unreachable (``workspace.lfni_values_T``), by the fused kernel
    without E(S), the poses it leaves by ``reference`` (as :func:`chain_indices`); None where :func:`chain_plan`
    does not serve the model."""
    plan = cached_chain_plan(model)
    if plan is None:
        return None
    _, _, lfni, _, _, rest = chain_local_indices(model, pT, subsets, plan, full=False)
    if rest.size:  # the reference's value there, as lfni_values_T's
        lfni[rest] = reference(model, np.ascontiguousarray(pT[:, rest]), subsets).lfni
    return lfni
