"""A design of a chain model as array edits of its compiled form (issue 23: design evaluation without a rebuild).

The fused chain kernel (:mod:`redkin.kernels.lfni_chain`) needs only the arrays of
:func:`redkin.analysis.fused.chain_plan`. For design variables that scale or offset joint points and
platform points of rail-link (PRS) or planar RR legs, :meth:`ChainDesignForm.plan` computes the arrays of
design x directly: the edited vectors (:meth:`DesignVariables.edited`), each edited leg's closed form by
the recogniser the model build runs (``closed_forms.RECOGNISERS`` on the edited joints), and the rows of
``chain_plan`` from it, the same float operations as ``chain_plan(DesignVariables.model(x))``, so the
same arrays bit for bit (tests/test_chain_design_form.py).

What the build checks, and how a plan stands for it (None: the caller builds the design; the build then
gives the status and the reason, so a refused design is refused with the build's own words):

- the fields of an edited leg (``toml_read.chain_leg``, ``ChainLeg``): finite joint points, the last joint
  at the platform point within 1e-9 m, the closed form recognised again as the same class, and its working
  mode the leg's named one: the same tests on the same numbers;
- what stays as it was: joint axes, values, limits, strokes, the other legs, the motion's description,
  independent coordinates and reference, the home frames (the paths edit points only), so the home-frame
  checks of the motion and the model pass as they did;
- the invariants at the nominal pose (``manipulator._general_checks``: the motion and every leg close, the
  screw check finds DOF = n). The form serves only a model whose nominal pose is the reference
  configuration, where every chain closes by construction (joints given there, the last one at the
  platform point); it then asks, with a margin of ``GUARD`` (1e-6) against the checks' 1e-9..1e-12
  thresholds, that the closure is far from degenerate there: every counterpart's det J_be(S) at least
  GUARD x Hadamard's bound (:func:`lfni_signs_designs_T` with rtol = GUARD), each rail-link
  leg's link off the normal of its rail (|l . e| >= GUARD L: the leg's twists of rank 5) and the three
  hinge-plane constraints of a 3-PRS motion of full rank (smallest singular value of their 3 x 6
  Jacobian and of its dependent block >= GUARD x the largest), each planar RR leg's joints off one line
  (|sin| of the elbow angle >= GUARD: rank 3). Where these hold, the closures have unique, regular
  solutions at the reference and the platform's DOF is n; a design near a degenerate geometry gets None
  (the build decides).

A batch of designs (:meth:`ChainDesignForm.plans`) is planned design by design (the recognisers are the
build's, run on each design's joints) and guarded together: the constraints' singular values in one
batched SVD, the reference's determinants in one kernel call over the designs
(:func:`lfni_signs_designs_T`, which also evaluates the batch on the grid).
"""

from __future__ import annotations

import numpy as np

from ..chains import closed_forms as _cf
from ..core.linalg import SINGULAR_RTOL

#: Relative margin of the nominal-pose guard (module docstring).
GUARD = 1e-6


class _Moved:
    """A joint with its point moved (what ``dataclasses.replace(joint, point=...)`` gives the recognisers:
    they read the letter, point, axis / direction / axes)."""

    def __init__(self, joint, point):
        self._joint, self.point = joint, point

    def __getattr__(self, name):
        return getattr(self._joint, name)


class ChainDesignForm:
    """Design x (k,) -> the fused chain kernel's arrays of the built design, or None (module docstring).

    ``of(variables)``: the form of a :class:`~redkin.design.variables.DesignVariables`, or None where it does
    not serve (another kind of edit, leg or motion, a nominal pose off the reference, the NumPy backend).
    """

    def __init__(self, variables, base_plan, legs: dict, stack_rows: dict, p0: np.ndarray, frames6):
        self.variables, self.base_plan, self.legs, self.stack_rows = variables, base_plan, legs, stack_rows
        self.p0, self.frames6 = p0, frames6
        from ..analysis.indices import counterpart_subsets

        self.subsets = counterpart_subsets(variables.base.m, variables.base.n)

    @classmethod
    def of(cls, variables):
        from ..analysis.fused import chain_plan
        from ..kernels.backend import compiled
        from ..kernels.lfni_chain import PLANAR_RR, PRS3, RAIL_LINK, XY_PHI
        from ..model.pose import DerivedPose

        m = variables.base
        if not compiled() or variables.turns or not variables.ops or variables.form != "auto" or m.passive_legs:
            return None
        plan = chain_plan(m)
        if plan is None or plan["motion"][0] not in (PRS3, XY_PHI) or not m.one_actuator_per_leg:
            return None
        legs = {}
        for key, *_ in variables.ops:
            ok = key[0] == "legs" and (key[2:] == ("platform",) or (len(key) == 5 and key[2] == "joints" and key[4] == "point"))
            if not ok or key[1] >= len(m.legs) or variables.three_letter[key[1]]:
                return None
            i = key[1]
            if plan["kind"][i] not in (RAIL_LINK, PLANAR_RR) or len(m.legs[i].actuators) != 1:
                return None
            joints = m.legs[i].chain.joints
            if joints[-1].letter == "-" or any(j.letter == "P" and 0 < k < len(joints) - 1 and getattr(joints[k - 1], "point", None) is not None
                   and getattr(joints[k + 1], "point", None) is not None for k, j in enumerate(joints)):
                return None  # a rigid end (no platform joint), or a P the build may re-aim (variables._reaimed)
            legs.setdefault(i, plan["kind"][i])
        par = m.parameterisation
        if isinstance(par, DerivedPose):
            ref = np.asarray(par.motion.reference, float)
            p0 = ref[list(par.motion.index_independent)]
            rows = {id(c): k for k, c in enumerate(par.motion.chains)}
            stack_rows = {i: rows.get(id(m.legs[i].chain)) for i in legs}
            frames6 = par.motion.description.frames(ref)
        else:
            p0, stack_rows, frames6 = (None if m.reference is None else np.asarray(m.reference, float)), {}, None
        if p0 is None or not np.array_equal(np.asarray(m.nominal_pose(), float), p0):
            return None
        return cls(variables, plan, legs, stack_rows, p0, frames6)

    def plan(self, x):
        """The kernel's arrays (a dict as ``chain_plan``) of design x (k,), or None: build it (module docstring)."""
        return self.plans(np.asarray(x, float)[None])[0]

    def plans(self, X) -> list:
        """:meth:`plan` of each design of X (D, k): a list of D dicts or None, the rank and nominal-pose guards
        over the designs at once."""
        out = [self._edited(x) for x in X]
        live = [d for d, plan in enumerate(out) if plan is not None]
        if live and any(r is not None for r in self.stack_rows.values()):
            for d, ok in zip(live, self._constraints_of_full_rank([out[d] for d in live])):
                out[d] = out[d] if ok else None
            live = [d for d in live if out[d] is not None]
        if live:
            for d, ok in zip(live, self._regular_at_reference([out[d] for d in live])):
                out[d] = out[d] if ok else None
        return out

    def _edited(self, x):
        """The arrays of design x (k,) before the guards over designs (:meth:`plans`), or None where a leg's fields
        fail the build's checks."""
        from ..kernels.lfni_chain import RAIL_LINK

        m = self.variables.base
        edited = self.variables.edited(x)
        out = dict(self.base_plan)  # the arrays no design edits are shared (kernel inputs: read, never written)
        for k in ("rl_geo", "rl_sc", "rr_v", "rr_f", "rr_l", "mode"):
            out[k] = out[k].copy()
        geo, sc = out["motion"][2].copy(), out["motion"][4].copy()
        cfs = {}
        for i, kind in self.legs.items():
            leg, chain = m.legs[i], m.legs[i].chain
            joints = []
            for k, joint in enumerate(chain.joints):
                p = edited.get(("legs", i, "joints", k, "point"))
                if p is not None and not np.isfinite(p).all():
                    return None
                joints.append(joint if p is None else _Moved(joint, p))
            home_R, home_r = chain.home_R, chain.home_r  # the rebuilt chain's: copies of the same numbers
            A = np.array(edited[("legs", i, "platform")] if ("legs", i, "platform") in edited
                         else self.variables.platforms[i], float)
            if not np.isfinite(A).all() or float(np.linalg.norm(home_r + home_R @ A - joints[-1].point)) > 1e-9:
                return None  # toml_read.chain_leg: the chain does not reach the platform
            cf = _recognised([j for j in joints if j.n_coords], home_R, home_r)
            if type(cf) is not type(chain.closed_form) or (leg.mode is not None and cf.branch != leg.mode):
                return None
            cfs[i] = cf
            if kind == RAIL_LINK:
                out["rl_geo"][i] = (cf.base_point, cf.rail, cf.hinge, cf.platform_point)
                out["rl_sc"][i] = (cf.length, cf.length**2, cf.mode, chain.home_values[0], cf.slider0, 0.0)
                if not abs(float(cf.link0 @ cf.rail)) >= GUARD:  # the leg's twists of rank 5 (|l . e| / L)
                    return None
                row = self.stack_rows.get(i)
                if row is not None:
                    geo[:, row] = (cf.base_point, cf.hinge, cf.platform_point, cf.rail)
                continue
            base, elbow, last = [j for j in joints if j.n_coords][:3]  # as chain_plan (PlanarRRIK.actuator_row_T)
            e0 = elbow.point - cf.base_point
            z = np.asarray(base.axis, float)
            out["rr_v"][i, :5] = (cf.base_point, cf.platform_point, e0, np.cross(z, e0), z)
            out["rr_f"][i] = (float(z @ e0), chain.home_values[0], 1e-12 * cf.l1 * cf.l2, out["rr_f"][i, 3], cf.reference_angles[0])
            out["rr_l"][i] = (cf.l1**2, cf.l2**2, 2.0 * cf.l1)
            out["mode"][i] = cf.mode
            c, e = (last.point - cf.base_point)[:2], e0[:2]  # the joints off one line at the reference
            if not abs(c[0] * e[1] - c[1] * e[0]) >= GUARD * np.hypot(*c) * np.hypot(*e):
                return None
        if any(r is not None for r in self.stack_rows.values()):
            out["motion"] = (*out["motion"][:2], np.ascontiguousarray(geo), out["motion"][3],
                             np.ascontiguousarray(self._stack_scalars(geo, sc, cfs)))
        return out

    def _stack_scalars(self, geo, sc, cfs):
        """The 3-PRS motion's (reference, length, t . B) rows (chain_plan's mo_s) with the edited legs."""
        par = self.variables.base.parameterisation
        length = np.array([c.closed_form.length for c in par.motion.chains], float)
        for i, row in self.stack_rows.items():
            if row is not None:
                length[row] = cfs[i].length
        base, hinge = geo[0], geo[1]
        return np.stack((sc[0], length, np.sum(hinge * base, axis=1)))

    def _constraints_of_full_rank(self, plans) -> np.ndarray:
        """(D,) bool: the 3-PRS motion's hinge-plane constraints t_l . (r + R A_l - B_l) of each design keep their
        rank at the reference: the smallest singular value of their (3, 6) Jacobian and of its dependent block
        at least GUARD x the largest (module docstring)."""
        r, R, J_r6, J_w6 = self.frames6
        geo = np.stack([p["motion"][2] for p in plans])  # (D, 4, L, 3): base, hinge, platform, rail rows
        t, RA = geo[:, 1], np.einsum("ij,dlj->dli", R, geo[:, 2])
        dG = np.einsum("dli,ij->dlj", t, J_r6) + np.einsum("dli,ij->dlj", np.cross(RA, t), J_w6)  # (D, L, 6)
        ok = np.ones(len(plans), bool)
        for M in (dG, dG[:, :, list(self.variables.base.parameterisation.motion.index_dependent)]):
            s = np.linalg.svd(M, compute_uv=False)
            ok &= s[:, -1] >= GUARD * s[:, 0]
        return ok

    def _regular_at_reference(self, plans) -> np.ndarray:
        """(D,) bool: every counterpart's |det J_be(S)| at the reference > GUARD x Hadamard's bound, the motion and
        the legs closed there, for each plan (module docstring)."""
        _, code, rest, sg = lfni_signs_designs_T(plans, self.variables.base.theta, self.p0[:, None], self.subsets, GUARD)
        return ~rest[:, 0] & (code[:, 0] & 8 == 0) & (sg[:, :, 0] != 0).all(axis=1)


def lfni_signs_T(plan, theta, pT, subsets, rtol: float = SINGULAR_RTOL) -> tuple:
    """LFNI (N,) (+inf where unreachable), reason bits (N,) int8, rest (N,) bool (poses the kernel leaves to the
    reference: their other outputs are placeholders) and the signs (s, N) int8 of det J_be(S) (0: |det| <= rtol x
    Hadamard's bound) at poses pT (3, N) of the model whose kernel arrays are ``plan`` (``analysis.fused.chain_plan``),
    theta (m,) its weights: :func:`lfni_signs_designs_T` of the one plan."""
    return tuple(a[0] for a in lfni_signs_designs_T([plan], theta, pT, subsets, rtol))


def lfni_signs_designs_T(plans, theta, pT, subsets, rtol: float = SINGULAR_RTOL) -> tuple:
    """:func:`lfni_signs_T` of D plans of one model at the same poses pT (3, N), in one kernel call
    (:func:`redkin.kernels.lfni_chain.chain_lfni_signs_designs_T`; the planar legs' base angles as
    ``fused.chain_local_indices`` gives them): LFNI, reason bits, rest (D, N) and signs (D, s, N). The plans are
    designs of one :class:`ChainDesignForm`: they differ only in the motion's geometry and the legs' rows
    rl_geo, rl_sc, rr_v, rr_f (stacked over the designs); every other array is the first's."""
    from ..analysis.fused import ACTUATION_TOL, planar_angles
    from ..chains.solve import RANK_RTOL
    from ..kernels.backend import hot_path, readonly
    from ..kernels.lfni_chain import chain_lfni_signs_designs_T
    from ..kernels.tables import kernel_tables

    pT = np.ascontiguousarray(pT, float)
    first, D = plans[0], len(plans)
    rows = lambda f: np.stack([f(p) for p in plans])  # noqa: E731
    with hot_path(D * pT.shape[1]):
        theta1 = rows(lambda p: planar_angles(p, pT)) if first["planar"] else np.zeros((D, len(theta), 1))
        motion, mo_k, _, mo_f, _ = first["motion"]
        return chain_lfni_signs_designs_T(*readonly(
            pT, motion, mo_k, rows(lambda p: p["motion"][2]), mo_f, rows(lambda p: p["motion"][4]), first["kind"], first["A"],
            first["B"], first["ra_fma"], rows(lambda p: p["rl_geo"]), rows(lambda p: p["rl_sc"]), ACTUATION_TOL, RANK_RTOL,
            rows(lambda p: p["rr_v"]), rows(lambda p: p["rr_f"]), theta1, first["pa_v"], first["pa_f"], first["lo"], first["hi"],
            first["base_cos"], first["platform_cos"], first["tool"], *kernel_tables(theta, subsets), rtol))


def _recognised(joints, home_R, home_r):
    """The closed form ``closed_forms.with_closed_form`` attaches to a chain of these joints (with
    coordinates) at the home frame, or None."""
    A_of = lambda a0: home_R.T @ (np.asarray(a0) - home_r)  # noqa: E731  as with_closed_form's
    chain = _Frame(home_R)
    for recognise in _cf.RECOGNISERS:
        solver = recognise(chain, joints, A_of)
        if solver is not None:
            return solver
    return None


class _Frame:
    """What the recognisers read of a chain: its home rotation."""

    def __init__(self, home_R):
        self.home_R = home_R
