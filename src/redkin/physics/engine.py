"""A redkin model running in MuJoCo: servo / force modes, settling, readings."""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from ..core.linalg import null_space
from ..core.screws import screw_rank
from ..model import Manipulator
from .mjcf import ExportSettings, to_mjcf


@dataclass
class Settle:
    """Outcome of :meth:`PhysicsModel.settle`: steps taken, whether rest was reached, wall time."""

    steps: int
    at_rest: bool
    seconds: float


class PhysicsModel:
    """MuJoCo model and data of a redkin manipulator, exported at ``pose``.

    Leg modes: "position" (servo on, motor off) or "force" (servo gain 0, motor applies a
    constant force [N] along the leg).
    """

    def __init__(self, model: Manipulator, pose=None, settings: ExportSettings = ExportSettings()):
        self.model, self.settings = model, settings
        self.xml = to_mjcf(model, pose, settings)
        self.mj = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.mj)
        m = model.m
        self.slide_qpos = np.array([self.mj.jnt_qposadr[self.mj.joint(f"leg{i}_slide").id] for i in range(m)])
        self.servo = np.array([self.mj.actuator(f"servo{i}").id for i in range(m)])
        self.motor = np.array([self.mj.actuator(f"force{i}").id for i in range(m)])
        self.platform = self.mj.body("platform").id
        self.tcp_site = self.mj.site("tcp").id
        self._kp = settings.kp
        self.reset()

    # ------------------------------------------------------------ state and modes

    def reset(self) -> None:
        mujoco.mj_resetData(self.mj, self.data)
        self.data.ctrl[self.servo] = self.data.qpos[self.slide_qpos]
        self.set_modes(["position"] * self.model.m)
        mujoco.mj_forward(self.mj, self.data)

    def gravity(self, on: bool) -> None:
        self.mj.opt.gravity[:] = (0.0, 0.0, -9.81) if on else (0.0, 0.0, 0.0)

    def set_modes(self, modes, forces=None) -> None:
        """modes[i] in ("position", "force"); forces[i] [N] for the force legs (default 0)."""
        forces = np.zeros(self.model.m) if forces is None else np.asarray(forces, float)
        for i, mode in enumerate(modes):
            if mode not in ("position", "force"):
                raise ValueError(f"modes[{i}]: expected 'position' or 'force', got {mode!r}")
            a = self.servo[i]
            kp = self._kp if mode == "position" else 0.0
            self.mj.actuator_gainprm[a, 0] = kp
            self.mj.actuator_biasprm[a, 1] = -kp
            self.data.ctrl[self.motor[i]] = forces[i] if mode == "force" else 0.0

    def command(self, q) -> None:
        """Servo targets [m] for every leg (force legs ignore theirs)."""
        self.data.ctrl[self.servo] = np.asarray(q, float)

    def settle(self, max_steps: int = 20_000, vel_tol: float = 1e-13, min_steps: int = 20) -> Settle:
        """Step until every joint speed is below vel_tol (rest) or max_steps."""
        t0 = time.perf_counter()
        for k in range(1, max_steps + 1):
            mujoco.mj_step(self.mj, self.data)
            if k >= min_steps and np.max(np.abs(self.data.qvel)) < vel_tol:
                mujoco.mj_forward(self.mj, self.data)
                return Settle(k, True, time.perf_counter() - t0)
        mujoco.mj_forward(self.mj, self.data)
        return Settle(max_steps, False, time.perf_counter() - t0)

    def move(self, q_path, steps_per_sample: int = 5) -> None:
        """Track a path of servo targets (K, m) [m], a few steps per sample, without waiting for
        rest: large moves go through the workspace in small steps instead of one jump."""
        for q in np.asarray(q_path, float):
            self.command(q)
            for _ in range(steps_per_sample):
                mujoco.mj_step(self.mj, self.data)

    # ------------------------------------------------------------ readings

    def lengths(self) -> np.ndarray:
        """Slide joint positions = leg lengths q (m,) [m]."""
        return self.data.qpos[self.slide_qpos].copy()

    def platform_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """Platform position r (3,) [m] and rotation R (3, 3) in the base frame."""
        return self.data.xpos[self.platform].copy(), self.data.xmat[self.platform].reshape(3, 3).copy()

    def tcp(self) -> np.ndarray:
        return self.data.site_xpos[self.tcp_site].copy()

    def actuator_forces(self) -> np.ndarray:
        """Force [N] each leg's actuators apply along it (servo + motor)."""
        f = self.data.actuator_force
        return f[self.servo] + f[self.motor]

    def _equality_rows(self) -> np.ndarray:
        """Forward at the current state; mask (nefc,) of the closure (equality) constraint rows."""
        mujoco.mj_forward(self.mj, self.data)
        return self.data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY

    def closure_violation(self) -> float:
        """Largest equality-constraint residual [m] at the current state."""
        eq = self._equality_rows()
        return float(np.max(np.abs(self.data.efc_pos[eq]))) if eq.any() else 0.0

    # ------------------------------------------------------------ mobility

    def mobility(self, rtol: float = 1e-9) -> tuple[int, np.ndarray]:
        """Free DOF = nv - rank(equality Jacobian), and the platform twists (omega, v_O) of a basis
        of the free motions, (dof, 6)."""
        eq = self._equality_rows()
        nv = self.mj.nv
        if mujoco.mj_isSparse(self.mj):
            J = np.zeros((self.data.nefc, nv))
            mujoco.mju_sparse2dense(J, self.data.efc_J, self.data.efc_J_rownnz, self.data.efc_J_rowadr, self.data.efc_J_colind)
        else:
            J = self.data.efc_J[: self.data.nefc * nv].reshape(self.data.nefc, nv)
        J = J[eq]
        free = null_space(J, rtol)  # (dof, nv) joint-velocity basis
        jacp, jacr = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jacBody(self.mj, self.data, jacp, jacr, self.platform)
        r = self.data.xpos[self.platform]
        omega = free @ jacr.T
        v_O = free @ jacp.T - np.cross(omega, r)  # velocity of the body point at O
        twists = np.hstack((omega, v_O))
        return screw_rank(twists), twists
