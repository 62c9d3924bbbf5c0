"""Derived motion: the dependent pose coordinates and every joint of the constraining legs.

The user names n independent coordinates p of a 6-D pose description x (e.g. z, alpha,
beta of x = (x, y, z, alpha, beta, gamma) with R = Rx(alpha) Ry(beta) Rz(gamma)); the
other 6 - n (the parasitic motion) and the joint coordinates theta_l of the constraining
legs follow from the loop closures

    F(p, u) = [ e_l(theta_l, x(p, y)) ]_l = 0,   u = (y, theta_1, ..., theta_L),

e_l the frame error of leg l against the platform (:func:`~redkin.chains.ik.closure_residual`),
solved by the batched damped Gauss-Newton of :mod:`redkin.chains.solve` (status per pose).
The Jacobians of the independent coordinates follow by implicit differentiation,

    du/dp = -(F_u^T F_u)^{-1} F_u^T F_p,   J_r = (dr/dx)(dx/dp),   J_w = (domega/dx')(dx/dp),

exact at a closed pose (F_u has full column rank there unless the pose is a constraint
singularity, reported as status singular). A closed-form pattern such as the paper's
z-beta-gamma is an accelerator of this: a test holds them equal.

Fast path (issue 10 speed target). When every constraining leg is a rail-link (PRS) leg
(:attr:`DerivedMotion.fast`: the 3-PRS of 3-PRS-UPS), its joints drop out: leg l closes iff
the spherical centre lies in its hinge plane, g_l = t_l . (r + R A_l - B_l) = 0, one scalar on
the pose, and the slider then follows in closed form. So the 6 - n dependent coordinates solve
G(p, y) = 0, c = 6 - n equations, by Newton with c x c adjugate solves on pose-last arrays
(N last, as in :mod:`redkin.core`), in cache-sized blocks; dy/dp = -G_y^{-1} G_p. How an
analysis uses it (the model layer, LFNI over a grid)::

    st = motion.solve_T(p.T)                  # PoseLastMotion: r (3, N), R (3, 3, N), J_r, J_w (3, n, N), status
    q, row, status = actuation_T(leg, st.r, st.R, st.J_r, st.J_w)   # per actuated leg: (N,), (n, N), (N,)
    J_b = np.stack([row_1, ..., row_m])       # (m, n, N), pose-last as indices.counterpart_errors_T takes it

:meth:`DerivedMotion.solve_T` falls back to :meth:`DerivedMotion.solve` (axes moved) for any
other motion, and :func:`actuation_T` to the leg IK and Joshi-Tsai rows for any other leg, so
callers need not test :attr:`~DerivedMotion.fast`. ``solve(method="auto" | "reduced")`` uses the
same Newton for the pose and adds every joint value. Tests hold all of it equal to the general path.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np

from .. import validate
from ..core.frozen import Frozen
from ..core.linalg import inverse_or_singular_T
from ..core.rotations import rot_x, rot_y, rot_z
from ..errors import InputError
from .chain import Chain
from .closed_forms import RailLinkIK, RailLinkStack
from .actuation import actuated_joint_jacobian
from .ik import closure_residual, leg_ik, start_values
from .se3 import point_jacobian
from .solve import CONVERGED, MAX_ITERATIONS, NON_FINITE, RANK_RTOL, SINGULAR, STATUS, UNREACHABLE, gauss_newton


def _compiled(poses: int) -> bool:
    """Whether the compiled kernels run a call over ``poses`` poses (:func:`redkin.kernels.backend.compiled_for`:
    the rail-link kernels equal the reference bit for bit; imported late: kernels sit beside core)."""
    from ..kernels.backend import compiled_for

    return compiled_for(poses)


class PoseDescription:
    """A 6-D pose description x -> (r, R) with dr/dx (3, 6) and the angular-velocity map (3, 6)."""

    coordinates: ClassVar[tuple[str, ...]]
    units: ClassVar[tuple[str, ...]]

    def frames(self, x: np.ndarray):
        """x (..., 6) -> r (..., 3) [m], R (..., 3, 3), J_r6 (..., 3, 6), J_w6 (..., 3, 6)."""
        raise NotImplementedError

    def frames_T(self, x_T: np.ndarray):
        """:meth:`frames` pose-last: x_T (6, N) -> r (3, N), R (3, 3, N), J_r6 (3, 6, N), J_w6 (3, 6, N).

        This default moves the axes of :meth:`frames`; a description may write it out (faster).
        """
        r, R, J_r6, J_w6 = self.frames(np.moveaxis(np.asarray(x_T, float), 0, -1))
        return np.moveaxis(r, -1, 0), np.moveaxis(R, (-2, -1), (0, 1)), np.moveaxis(J_r6, (-2, -1), (0, 1)), np.moveaxis(J_w6, (-2, -1), (0, 1))


class XYZRxRyRz(PoseDescription):
    """x = (x, y, z, alpha, beta, gamma): r = (x, y, z) [m], R = Rx(alpha) Ry(beta) Rz(gamma).

    omega = alpha' X + beta' Rx(alpha) Y + gamma' Rx(alpha) Ry(beta) Z (base frame).
    """

    coordinates = ("x", "y", "z", "alpha", "beta", "gamma")
    units = ("m", "m", "m", "rad", "rad", "rad")

    def frames(self, x):
        x = np.asarray(x, float)
        Ra, Rb, Rc = rot_x(x[..., 3]), rot_y(x[..., 4]), rot_z(x[..., 5])
        Rab = Ra @ Rb
        J_r6 = np.zeros(x.shape[:-1] + (3, 6))
        J_r6[..., [0, 1, 2], [0, 1, 2]] = 1.0
        J_w6 = np.zeros(x.shape[:-1] + (3, 6))
        J_w6[..., 0, 3] = 1.0
        J_w6[..., :, 4] = Ra[..., :, 1]
        J_w6[..., :, 5] = Rab[..., :, 2]
        return x[..., :3].copy(), Rab @ Rc, J_r6, J_w6

    def frames_T(self, x_T):
        """Pose-last frames written out entry by entry (J_r6 = [I 0] comes as (3, 6, 1), broadcast)."""
        x_T = np.asarray(x_T, float)
        ca, sa = np.cos(x_T[3]), np.sin(x_T[3])
        cb, sb = np.cos(x_T[4]), np.sin(x_T[4])
        cg, sg = np.cos(x_T[5]), np.sin(x_T[5])
        shape = x_T.shape[1:]
        c0 = np.stack((cb, sa * sb, -ca * sb))  # Rx(alpha) Ry(beta) columns
        c1 = np.stack((np.zeros(shape), ca, sa))
        c2 = np.stack((sb, -sa * cb, ca * cb))
        R = np.empty((3, 3) + shape)
        R[:, 0] = cg * c0 + sg * c1
        R[:, 1] = cg * c1 - sg * c0
        R[:, 2] = c2
        J_r6 = np.zeros((3, 6) + (1,) * len(shape))
        J_r6[[0, 1, 2], [0, 1, 2]] = 1.0
        J_w6 = np.zeros((3, 6) + shape)
        J_w6[0, 3] = 1.0
        J_w6[:, 4] = c1
        J_w6[:, 5] = c2
        return x_T[:3].copy(), R, J_r6, J_w6


def _matmul_T(A, B):
    """A B for pose-last stacks A (a, k, N or 1) and B (k, b, N) -> (a, b, N)."""
    out = A[:, 0, None] * B[0][None]
    for k in range(1, A.shape[1]):
        out = out + A[:, k, None] * B[k][None]
    return out


def _matvec_T(A, v):
    """A v for pose-last A (a, k, N) and v (k, N) -> (a, N)."""
    out = A[:, 0] * v[0]
    for k in range(1, A.shape[1]):
        out = out + A[:, k] * v[k]
    return out


@dataclass(frozen=True, eq=False)
class PoseLastMotion:
    """The derived motion pose-last (the layout of :mod:`redkin.core`): N poses on the last axis.

    x (6, N); r (3, N) [m]; R (3, 3, N); J_r, J_w (3, n, N) (NaN unless converged);
    status (N,) int8 into :data:`STATUS`; iterations (N,); residual (N,) max |G| [m] of the
    pose constraints (fast path) or max |F| of the closures (general path).
    """

    x: np.ndarray
    r: np.ndarray
    R: np.ndarray
    J_r: np.ndarray
    J_w: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray

    @property
    def success(self):
        return self.status == CONVERGED


@dataclass(frozen=True, eq=False)
class MotionSolution:
    """Per-pose derived motion at independent coordinates p (..., n).

    x : (..., 6) full pose description; r (..., 3) [m]; R (..., 3, 3); theta : tuple, per
    constraining leg, (..., k_l) PoE joint coordinates; status (...) int8 into :data:`STATUS`;
    iterations (...); residual (...) max |F| (rotation [rad], position [m]);
    J_r, J_w : (..., 3, n) with r' = J_r p', omega = J_w p' (NaN unless converged);
    joint_rates : tuple, per leg, (..., k_l, n) d theta_l / dp.
    """

    x: np.ndarray
    r: np.ndarray
    R: np.ndarray
    theta: tuple
    status: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    J_r: np.ndarray
    J_w: np.ndarray
    joint_rates: tuple

    @property
    def success(self):
        return self.status == CONVERGED

    @property
    def reason(self):
        return np.asarray(STATUS, dtype=object)[self.status]


@dataclass(frozen=True, eq=False)
class DerivedMotion(Frozen):
    """The motion of a platform constrained by legs, parameterised by named coordinates.

    description : the 6-D :class:`PoseDescription`; independent : the n names of p, in order;
    chains : the constraining legs (their actuators free); reference : (6,) x at the chains'
    reference configuration (every chain's home frame must be that pose).
    """

    description: PoseDescription
    independent: tuple
    chains: tuple
    reference: np.ndarray

    def __post_init__(self):
        names = self.description.coordinates
        ind = tuple(self.independent)
        unknown = [c for c in ind if c not in names]
        if unknown or len(set(ind)) != len(ind) or not 1 <= len(ind) <= 6:
            raise InputError(
                f"motion: independent: expected 1 to 6 distinct names of {list(names)}, got {list(ind)}"
            )
        object.__setattr__(self, "independent", ind)
        chains = tuple(self.chains)
        if not all(isinstance(c, Chain) for c in chains):
            raise InputError("motion: chains: expected Chain objects")
        if not chains and len(ind) < 6:  # nothing would fix the dependent coordinates
            raise InputError(f"motion: chains: no leg constrains the platform, so it has 6 DOF, not the {len(ind)} "
                             "independent coordinates named: give the constraining legs, or all 6 coordinates")
        object.__setattr__(self, "chains", chains)
        ref = np.array(self.reference, dtype=float)
        if ref.shape != (6,) or not np.isfinite(ref).all():
            raise InputError(f"motion: reference: expected 6 finite numbers {list(names)}, got {self.reference!r}")
        ref.setflags(write=False)
        object.__setattr__(self, "reference", ref)
        r, R, _, _ = self.description.frames(ref)
        for c in chains:
            if np.max(np.abs(c.home_R - R)) > 1e-9 or np.max(np.abs(c.home_r - r)) > 1e-9:
                raise InputError(f"motion: chain {c.name!r}: home frame differs from the reference pose {ref.tolist()}")

    @property
    def n(self) -> int:
        return len(self.independent)

    @cached_property
    def index_independent(self) -> list[int]:
        return [self.description.coordinates.index(c) for c in self.independent]

    @cached_property
    def index_dependent(self) -> list[int]:
        return [i for i in range(6) if i not in self.index_independent]

    @property
    def dependent(self) -> tuple[str, ...]:
        return tuple(self.description.coordinates[i] for i in self.index_dependent)

    def _assemble(self, p, y):
        x = np.empty(p.shape[:-1] + (6,))
        x[..., self.index_independent] = p
        x[..., self.index_dependent] = y
        return x

    def _split(self, u):
        d = 6 - self.n
        out, start = [], d
        for c in self.chains:
            out.append(u[..., start : start + c.n_coords])
            start += c.n_coords
        return u[..., :d], out

    def closure(self, p, u):
        """F (..., 6 L) and F_u (..., 6 L, K), F_p (..., 6 L, n) at p (..., n), u (..., K)."""
        y, thetas = self._split(u)
        x = self._assemble(p, y)
        r, R, J_r6, J_w6 = self.description.frames(x)
        pose_rows = -np.concatenate((J_w6, J_r6), axis=-2)  # d e_l / dx, (..., 6, 6)
        d = 6 - self.n
        K = u.shape[-1]
        L = len(self.chains)
        F = np.empty(u.shape[:-1] + (6 * L,))
        F_u = np.zeros(u.shape[:-1] + (6 * L, K))
        start = d
        for l, (c, th) in enumerate(zip(self.chains, thetas)):
            e, J = closure_residual(c, th, R, r)
            rows = slice(6 * l, 6 * l + 6)
            F[..., rows] = e
            F_u[..., rows, :d] = pose_rows[..., self.index_dependent]
            F_u[..., rows, start : start + c.n_coords] = J
            start += c.n_coords
        F_p = np.tile(pose_rows[..., self.index_independent], (L, 1)) if L else np.zeros(u.shape[:-1] + (0, self.n))
        return F, F_u, F_p

    def _poses(self, p) -> tuple[tuple, np.ndarray]:
        """Batch shape and the flat (N, n) independent coordinates, validated."""
        p = np.asarray(p, dtype=float)
        if p.shape[-1:] != (self.n,):
            raise InputError(f"motion: p: expected (..., {self.n}) values of {list(self.independent)}, got shape {p.shape}")
        return p.shape[:-1], p.reshape(-1, self.n)

    @property
    def reducible(self) -> bool:
        """True when every constraining leg has a closed form that states its pose constraints."""
        return bool(self.chains) and all(hasattr(c.closed_form, "pose_constraints") for c in self.chains)

    @property
    def fast(self) -> bool:
        """True when :meth:`solve_T` and the reduced method take the pose-last Newton path: every
        constraining leg is a rail-link (PRS) leg (:class:`~redkin.chains.closed_forms.RailLinkIK`,
        one hinge-plane constraint on the pose each), as many as the dependent coordinates (6 - n)."""
        return bool(self.chains) and all(isinstance(c.closed_form, RailLinkIK) for c in self.chains) and len(self.chains) == 6 - self.n

    @cached_property
    def _stack(self) -> RailLinkStack:
        return RailLinkStack.of([c.closed_form for c in self.chains])

    def pose_constraints_T(self, p_T, y_T):
        """Pose-last :meth:`pose_constraints` (requires :attr:`fast`): p_T (n, N), y_T (6 - n, N) ->
        G (c, N), G_y (c, 6 - n, N), G_p (c, n, N) and the frames (x (6, N), r, R, J_r6, J_w6)
        of :meth:`PoseDescription.frames_T`."""
        x = np.empty((6,) + p_T.shape[1:])
        x[self.index_independent] = p_T
        x[self.index_dependent] = y_T
        r, R, J_r6, J_w6 = self.description.frames_T(x)
        G, dG = self._stack.pose_constraints_T(r, R, J_r6, J_w6)
        return G, dG[:, self.index_dependent], dG[:, self.index_independent], (x, r, R, J_r6, J_w6)

    def solve_T(self, p_T, tol: float = 1e-13, max_iter: int = 60, method: str = "auto", block: int = 4096) -> PoseLastMotion:
        """The derived motion pose-last: p_T (n, N) -> :class:`PoseLastMotion` (no joint values).

        The entry point of the analyses (LFNI over a workspace grid). With :attr:`fast` (and method
        "auto" or "reduced"): a batched Newton on the c = 6 - n pose constraints G(p, y) = 0 from the
        reference (c x c adjugate solves, pose-last arrays); a pose is converged where
        max |G| <= tol [m] and the Newton step there (its error estimate) is <= 1e-14; then
        dy/dp = -G_y^{-1} G_p, and status unreachable where a link cannot reach its rail, singular
        where G_y is. Poses that Newton does not settle in 12 steps (singular step, non-finite,
        running away, slow) go to the damped Gauss-Newton of :meth:`solve`, which names their
        status. Otherwise :meth:`solve` with its axes moved. Actuator values and J_b rows then
        follow per leg from :func:`actuation_T`; a test holds all of it equal to the general path.
        block : poses per pass of the fast path (the working set of a few thousand poses stays in
            cache: 3-5 times faster per pose than one pass over 10^5).
        """
        if method not in ("auto", "general", "reduced"):
            raise InputError(f"motion: method: expected 'auto', 'general' or 'reduced', got {method!r}")
        p_T = np.asarray(p_T, dtype=float)
        if p_T.ndim != 2 or p_T.shape[0] != self.n:
            raise InputError(f"motion: p_T: expected ({self.n}, N) values of {list(self.independent)}, got shape {p_T.shape}")
        if method == "general" or not self.fast:
            sol = self.solve(p_T.T, tol=tol, max_iter=max_iter, method=method, joint_rates=False)
            return PoseLastMotion(
                x=np.ascontiguousarray(sol.x.T), r=np.ascontiguousarray(sol.r.T), R=np.moveaxis(sol.R, 0, -1).copy(),
                J_r=np.moveaxis(sol.J_r, 0, -1).copy(), J_w=np.moveaxis(sol.J_w, 0, -1).copy(),
                status=sol.status, iterations=sol.iterations, residual=sol.residual,
            )
        return self._solve_fast_blocks_T(p_T, tol, max_iter, validate.count(block, "motion: block", 1, None))

    def _solve_fast_blocks_T(self, p_T, tol, max_iter, block: int = 4096) -> PoseLastMotion:
        N = p_T.shape[1]
        if N <= block:
            return self._solve_fast_T(p_T, tol, max_iter)
        parts = [self._solve_fast_T(p_T[:, i : i + block], tol, max_iter) for i in range(0, N, block)]
        return PoseLastMotion(**{f: np.concatenate([getattr(q, f) for q in parts], axis=-1) for f in PoseLastMotion.__dataclass_fields__})

    def _solve_fast_T(self, p_T, tol, max_iter, newton_steps: int = 12, step_tol: float = 1e-14, y_max: float = 1e3) -> PoseLastMotion:
        """The pose-last Newton of :meth:`solve_T` (requires :attr:`fast`): per pose, the solved x and
        dy/dp are kept from the Newton evaluation that decides it; the frames and J_r, J_w follow
        once for the whole block."""
        n, N = p_T.shape
        d = 6 - n
        if d <= 3 and type(self.description) is XYZRxRyRz and _compiled(N):
            return self._solve_fast_compiled_T(p_T, tol, max_iter, newton_steps, step_tol, y_max)
        x = np.empty((6, N))
        dy_dp = np.empty((d, n, N))
        residual = np.full(N, np.inf)
        status = np.full(N, MAX_ITERATIONS, dtype=np.int8)
        iterations = np.zeros(N, dtype=np.int32)
        active = np.arange(N)
        y = np.repeat(self.reference[self.index_dependent][:, None], N, axis=1)
        rest = []
        steps = min(newton_steps, max_iter)
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            for it in range(steps + 1):
                G, G_y, G_p, (x_a, *_) = self.pose_constraints_T(p_T[:, active], y)
                res = np.max(np.abs(G), axis=0)
                inv, singular = inverse_or_singular_T(G_y)
                step = -_matvec_T(inv, G)
                size = np.max(np.abs(step), axis=0)
                ok = np.isfinite(res) & ~singular & np.isfinite(size) & (np.max(np.abs(y), axis=0) <= y_max)
                done = ok & (res <= tol) & (size <= step_tol)
                if done.any():
                    idx = active[done]
                    x[:, idx] = x_a[:, done]
                    dy_dp[..., idx] = -_matmul_T(inv[..., done], G_p[..., done])
                    residual[idx], status[idx], iterations[idx] = res[done], CONVERGED, it
                go = ok & ~done
                rest.append(active[~ok])
                if it == steps or not go.any():
                    rest.append(active[go])
                    break
                active, y = active[go], y[:, go] + step[:, go]
            rest = np.concatenate(rest)
            if rest.size:  # the damped Gauss-Newton decides these (and names their status)
                self._fallback_T(p_T, rest, tol, max_iter, x, dy_dp, residual, status, iterations)
            r, R, J_r6, J_w6 = self.description.frames_T(x)
        dx_dp = np.zeros((6, n, N))
        dx_dp[self.index_independent, np.arange(n)] = 1.0
        dx_dp[self.index_dependent] = dy_dp
        status[(status == CONVERGED) & ~self._stack.reaches_T(r, R)] = UNREACHABLE
        dx_dp[..., status != CONVERGED] = np.nan
        return PoseLastMotion(
            x=x, r=r, R=R, J_r=_matmul_T(J_r6, dx_dp), J_w=_matmul_T(J_w6, dx_dp),
            status=status, iterations=iterations, residual=residual,
        )

    def _solve_fast_compiled_T(self, p_T, tol, max_iter, newton_steps, step_tol, y_max) -> PoseLastMotion:
        """:meth:`_solve_fast_T` by the compiled kernel :func:`redkin.kernels.motion.rail_link_motion` (the same
        Newton and tail); the poses it leaves go to the damped Gauss-Newton here, as in the reference."""
        from ..core.linalg import SINGULAR_RTOL
        from ..kernels import fk as _fk
        from ..kernels.backend import readonly
        from ..kernels.motion import rail_link_motion

        st = self._stack
        n, N = p_T.shape
        _fk.use_threads(N)
        x, r, R, J_r, J_w, status, iterations, residual, rest = rail_link_motion(*readonly(
            np.ascontiguousarray(p_T, dtype=float), np.array(self.index_independent, np.int64), np.array(self.index_dependent, np.int64),
            np.ascontiguousarray(self.reference[self.index_dependent]), st.base, st.hinge, st.platform, st.rail, st.length,
            np.sum(st.hinge * st.base, axis=1), float(tol), int(min(newton_steps, max_iter)), float(step_tol), float(y_max), SINGULAR_RTOL))
        rest = np.flatnonzero(rest)
        if rest.size:  # the damped Gauss-Newton decides these (and names their status), then the reference's tail
            d = 6 - n
            xr, dy, res_r, st_r, it_r = np.empty((6, rest.size)), np.empty((d, n, rest.size)), np.full(rest.size, np.inf), np.full(rest.size, MAX_ITERATIONS, np.int8), np.zeros(rest.size, np.int32)
            with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
                self._fallback_T(p_T[:, rest], np.arange(rest.size), tol, max_iter, xr, dy, res_r, st_r, it_r)
                r_r, R_r, J_r6, J_w6 = self.description.frames_T(xr)
            dx_dp = np.zeros((6, n, rest.size))
            dx_dp[self.index_independent, np.arange(n)] = 1.0
            dx_dp[self.index_dependent] = dy
            with np.errstate(invalid="ignore"):
                st_r[(st_r == CONVERGED) & ~self._stack.reaches_T(r_r, R_r)] = UNREACHABLE
            dx_dp[..., st_r != CONVERGED] = np.nan
            x[:, rest], r[:, rest], R[..., rest] = xr, r_r, R_r
            J_r[..., rest], J_w[..., rest] = _matmul_T(J_r6, dx_dp), _matmul_T(J_w6, dx_dp)
            status[rest], iterations[rest], residual[rest] = st_r, it_r, res_r
        return PoseLastMotion(x=x, r=r, R=R, J_r=J_r, J_w=J_w, status=status, iterations=iterations, residual=residual)

    def _fallback_T(self, p_T, rest, tol, max_iter, x, dy_dp, residual, status, iterations) -> None:
        """The damped Gauss-Newton (leading batch, from the reference) on the poses ``rest``; writes
        their x, dy/dp, residual, status and iterations into the pose-last arrays given."""
        pf = p_T[:, rest].T

        def residual_and_jacobian(yy, index):
            G, G_y, _, _ = self.pose_constraints(pf[index], yy)
            return G, G_y

        y0 = np.broadcast_to(self.reference[self.index_dependent], (rest.size, 6 - self.n)).copy()
        sol = gauss_newton(residual_and_jacobian, y0, tol=tol, max_iter=max_iter)
        y_r = np.ascontiguousarray(_polished(residual_and_jacobian, sol, 3).T)
        G, G_y, G_p, (x_r, *_) = self.pose_constraints_T(p_T[:, rest], y_r)
        inv, singular = inverse_or_singular_T(G_y)
        x[:, rest] = x_r
        dy_dp[..., rest] = -_matmul_T(inv, G_p)
        residual[rest] = np.where(np.isfinite(sol.residual), np.max(np.abs(G), axis=0), sol.residual)
        st = sol.status.copy()
        st[(st == CONVERGED) & singular] = SINGULAR
        status[rest], iterations[rest] = st, sol.iterations

    def pose_constraints(self, p, y):
        """G (..., c), G_y (..., c, 6 - n), G_p (..., c, n) and the frames: the legs' constraints on the pose alone."""
        x = self._assemble(p, y)
        r, R, J_r6, J_w6 = self.description.frames(x)
        parts = [c.closed_form.pose_constraints(r, R, J_r6, J_w6) for c in self.chains]
        G = np.concatenate([g for g, _ in parts], axis=-1)
        dG = np.concatenate([d for _, d in parts], axis=-2)
        return G, dG[..., self.index_dependent], dG[..., self.index_independent], (x, r, R, J_r6, J_w6)

    def solve(
        self, p, start=None, tol: float = 1e-13, max_iter: int = 60, polish: int = 3, method: str = "auto", joint_rates: bool = True
    ) -> MotionSolution:
        """Derived motion at p (..., n) (order of ``independent``, SI units).

        start : (..., K) or (K,) start of u = (dependent coordinates, the legs' theta), default the
            reference configuration; Gauss-Newton finds the branch nearest to it.
        polish : extra damped steps after convergence (taken only where they lower |F|): near a
            constraint singularity |F| <= tol still leaves an error ~ tol / sigma_min in u.
        method : "general" (the closure of every joint, above), "reduced" (the accelerator: the
            legs' closed-form constraints on the pose alone, then each leg's closed-form IK), or
            "auto" (reduced when :attr:`reducible`). A test holds the two equal. With
            :attr:`fast` the reduced pose comes from the Newton of :meth:`solve_T` (its own
            convergence test replaces ``polish``; poses it leaves get the damped solver).
        joint_rates : False leaves ``joint_rates`` empty on the reduced path (faster).
        """
        if method not in ("auto", "general", "reduced"):
            raise InputError(f"motion: method: expected 'auto', 'general' or 'reduced', got {method!r}")
        if method == "reduced" and not self.reducible:
            raise InputError("motion: method: 'reduced' needs a closed-form pose constraint for every constraining leg")
        if method == "reduced" and start is not None:
            raise InputError("motion: start: only the 'general' method takes a start (the reduced one starts at the reference)")
        if method != "general" and self.reducible and start is None:
            return self._solve_reduced(p, tol, max_iter, polish, joint_rates)
        batch, pf = self._poses(p)
        K = 6 - self.n + sum(c.n_coords for c in self.chains)
        if start is None:
            u0 = np.zeros((pf.shape[0], K))
            u0[:, : 6 - self.n] = self.reference[self.index_dependent]
        else:
            u0 = start_values(start, batch, K, "motion: start")

        def residual_and_jacobian(u, index):
            F, F_u, _ = self.closure(pf[index], u)
            return F, F_u

        if K:
            sol = gauss_newton(residual_and_jacobian, u0, tol=tol, max_iter=max_iter)
            u = _polished(residual_and_jacobian, sol, polish)
            F, F_u, F_p = self.closure(pf, u)
            residual = np.where(np.isfinite(sol.residual), np.max(np.abs(F), axis=-1, initial=0.0), sol.residual)
            du_dp, singular = _implicit_derivative(F_u, F_p)
            status, iterations = sol.status.copy(), sol.iterations
        else:  # no unknowns (a 6-DOF platform and no constraining leg): x = p, converged at once, nothing to differentiate
            u, residual, iterations = u0, np.zeros(pf.shape[0]), np.zeros(pf.shape[0], np.int32)
            du_dp, singular = np.zeros((pf.shape[0], 0, self.n)), np.zeros(pf.shape[0], bool)
            status = np.full(pf.shape[0], CONVERGED, np.int8)
        status[(status == CONVERGED) & singular] = SINGULAR
        status[~np.isfinite(pf).all(axis=-1)] = NON_FINITE
        du_dp[status != CONVERGED] = np.nan
        y, thetas = self._split(u)
        x = self._assemble(pf, y)
        r, R, J_r6, J_w6 = self.description.frames(x)
        dx_dp = np.zeros((pf.shape[0], 6, self.n))
        dx_dp[:, self.index_independent, np.arange(self.n)] = 1.0
        dx_dp[:, self.index_dependent] = du_dp[:, : 6 - self.n]
        rates, start_k = [], 6 - self.n
        for c in self.chains:
            rates.append(du_dp[:, start_k : start_k + c.n_coords].reshape(batch + (c.n_coords, self.n)))
            start_k += c.n_coords
        return MotionSolution(
            x=x.reshape(batch + (6,)),
            r=r.reshape(batch + (3,)),
            R=R.reshape(batch + (3, 3)),
            theta=tuple(t.reshape(batch + (t.shape[-1],)) for t in thetas),
            status=status.reshape(batch),
            iterations=iterations.reshape(batch),
            residual=residual.reshape(batch),
            J_r=(J_r6 @ dx_dp).reshape(batch + (3, self.n)),
            J_w=(J_w6 @ dx_dp).reshape(batch + (3, self.n)),
            joint_rates=tuple(rates),
        )

    def _solve_reduced(self, p, tol, max_iter, polish, joint_rates=True):
        """The accelerator of :meth:`DerivedMotion.solve`: the c pose constraints G(p, y) = 0 in the
        6 - n dependent coordinates (pose-last Newton of :meth:`solve_T` when :attr:`fast`, else the
        damped Gauss-Newton), then each leg's closed-form IK; dy/dp = -G_y^+ G_p and, per leg,
        d theta / dp = J_geo^+ [J_w; J_r] (the leg's point Jacobian against the platform's motion)."""
        batch, pf = self._poses(p)
        if self.fast:
            st = self._solve_fast_blocks_T(np.ascontiguousarray(pf.T), tol, max_iter)
            x, r, R = st.x.T, st.r.T, np.moveaxis(st.R, -1, 0)
            J_r, J_w = np.moveaxis(st.J_r, -1, 0), np.moveaxis(st.J_w, -1, 0)
            status, iterations, residual = st.status.copy(), st.iterations, st.residual
        else:
            x, r, R, J_r, J_w, status, iterations, residual = self._reduced_gauss_newton(pf, tol, max_iter, polish)
        thetas = []
        for c in self.chains:
            ik = c.closed_form.solve(c, R, r, tol=tol)
            status[(status == CONVERGED) & ~ik.success] = UNREACHABLE
            residual = np.maximum(residual, ik.residual)
            thetas.append(ik.theta)
        J_r[status != CONVERGED] = np.nan
        J_w[status != CONVERGED] = np.nan
        rates = []
        for c, th in zip(self.chains, thetas) if joint_rates else ():
            _, r_l, J_s = c.forward_with_jacobian(th)
            J_geo = point_jacobian(J_s, r_l)
            rate, _ = _implicit_derivative(J_geo, -np.concatenate((J_w, J_r), axis=-2))
            rates.append(rate.reshape(batch + rate.shape[-2:]))
        return MotionSolution(
            x=x.reshape(batch + (6,)), r=r.reshape(batch + (3,)), R=R.reshape(batch + (3, 3)),
            theta=tuple(t.reshape(batch + t.shape[-1:]) for t in thetas),
            status=status.reshape(batch), iterations=iterations.reshape(batch), residual=residual.reshape(batch),
            J_r=J_r.reshape(batch + (3, self.n)), J_w=J_w.reshape(batch + (3, self.n)), joint_rates=tuple(rates),
        )

    def _reduced_gauss_newton(self, pf, tol, max_iter, polish):
        """Damped Gauss-Newton on the pose constraints for (N, n) poses (any constraint count)."""
        d = 6 - self.n
        y0 = np.broadcast_to(self.reference[self.index_dependent], (pf.shape[0], d)).copy()

        def residual_and_jacobian(y, index):
            G, G_y, _, _ = self.pose_constraints(pf[index], y)
            return G, G_y

        sol = gauss_newton(residual_and_jacobian, y0, tol=tol, max_iter=max_iter)
        y = _polished(residual_and_jacobian, sol, polish)
        G, G_y, G_p, (x, r, R, J_r6, J_w6) = self.pose_constraints(pf, y)
        dy_dp, singular = _square_implicit_derivative(G_y, G_p) if G_y.shape[-2] == d else _implicit_derivative(G_y, G_p)
        status = sol.status.copy()
        status[(status == CONVERGED) & singular] = SINGULAR
        residual = np.where(np.isfinite(sol.residual), np.max(np.abs(G), axis=-1), sol.residual)
        dy_dp[status != CONVERGED] = np.nan
        dx_dp = np.zeros((pf.shape[0], 6, self.n))
        dx_dp[:, self.index_independent, np.arange(self.n)] = 1.0
        dx_dp[:, self.index_dependent] = dy_dp
        return x, r, R, J_r6 @ dx_dp, J_w6 @ dx_dp, status, sol.iterations, residual


def actuation_T(chain: Chain, r, R, J_r, J_w, tol: float = 1e-12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Actuator value (N,) [m or rad], J_b row (n, N) and status (N,) of one leg, pose-last.

    r (3, N) [m], R (3, 3, N), J_r, J_w (3, n, N) of the platform motion (e.g. a
    :class:`PoseLastMotion`). The leg's closed form computes them when it ``actuates`` the chain
    (the PRS slider: force along the link; a U-P-S leg: force along the leg, Eq. 14); any other
    leg by its inverse kinematics (:func:`~redkin.chains.ik.leg_ik`) and the Joshi-Tsai row of
    :func:`~redkin.chains.actuation.actuated_joint_jacobian`. A test holds the two equal.
    Status: converged, singular (row NaN), unreachable or non_finite (value and row NaN).
    """
    if chain.actuated is None:
        raise InputError(f"chain {chain.name!r}: actuated: a passive leg has no actuator row")
    cf = chain.closed_form
    if type(cf) is RailLinkIK and cf.actuates(chain) and _compiled(r.shape[-1]):  # the compiled closed form (equal, tested)
        from ..kernels import fk as _fk
        from ..kernels.backend import readonly
        from ..kernels.rail_link import rail_link_actuation

        _fk.use_threads(r.shape[-1])
        f = lambda v: np.ascontiguousarray(v, dtype=float)  # noqa: E731
        return rail_link_actuation(*readonly(f(r), f(R), f(J_r), f(J_w), f(cf.base_point), f(cf.rail), f(cf.hinge),
                                             f(cf.platform_point)), float(cf.length), float(cf.length**2), float(cf.mode),
                                   float(chain.home_values[0]), float(cf.slider0), float(tol), RANK_RTOL)
    if cf is not None and hasattr(cf, "actuates") and cf.actuates(chain):
        return cf.actuation_T(chain, r, R, J_r, J_w, tol=tol)
    R_l, r_l = np.moveaxis(R, (0, 1), (-2, -1)), np.moveaxis(r, 0, -1)
    ik = leg_ik(chain, R_l, r_l)
    row = actuated_joint_jacobian(chain, np.nan_to_num(ik.theta), r_l, np.moveaxis(J_r, (0, 1), (-2, -1)), np.moveaxis(J_w, (0, 1), (-2, -1)))
    value = chain.values(ik.theta)[..., chain.actuated]
    status = ik.status.copy()
    singular = ik.success & ~np.isfinite(row).all(axis=-1)
    status[singular] = SINGULAR
    value = np.where(ik.success, value, np.nan)
    row[~ik.success] = np.nan
    return value, np.moveaxis(row, -1, 0), status


def _polished(residual_and_jacobian, sol, steps: int) -> np.ndarray:
    """The converged rows of ``sol.x`` after up to ``steps`` further decreasing steps (tol 0)."""
    u = sol.x
    done = np.flatnonzero(sol.status == CONVERGED)
    if steps and done.size:
        more = gauss_newton(lambda x, i: residual_and_jacobian(x, done[i]), u[done], tol=0.0, max_iter=steps, classify=False)
        u = u.copy()
        u[done] = more.x
    return u


def _square_implicit_derivative(G_y, G_p):
    """du/dp = -G_y^{-1} G_p for square G_y (N, d, d) by the pose-last adjugate kernel of core.linalg."""
    inv, singular = inverse_or_singular_T(np.moveaxis(G_y, 0, -1))
    du = -np.einsum("ijn,njk->nik", inv, G_p)
    return du, singular


def _implicit_derivative(F_u, F_p):
    """du/dp = -F_u^+ F_p (..., K, n) by the SVD of F_u (..., M, K), and a rank-deficiency mask (...).

    The least-squares solution of F_u du = -F_p dp, exact for the consistent closure system.
    """
    finite = np.isfinite(F_u).all(axis=(-2, -1)) & np.isfinite(F_p).all(axis=(-2, -1))
    F_u = np.where(finite[..., None, None], F_u, 0.0)  # LAPACK refuses NaN: such rows come out NaN
    U, s, Vh = np.linalg.svd(F_u, full_matrices=False)
    singular = ~(s[..., -1] > RANK_RTOL * s[..., 0]) | ~finite
    with np.errstate(divide="ignore", invalid="ignore"):
        coeff = np.einsum("...mi,...mj->...ij", U, F_p) / s[..., :, None]
    du = -np.einsum("...ki,...kj->...ij", Vh, coeff)
    du[singular] = np.nan
    return du, singular
