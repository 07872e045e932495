"""Whole-body controller: a weighted QP over accelerations and contact forces (Sec. III-E).

ROS-free. In the style of Feng et al. [35]. Decision variables x = [q̈ (16); f (12)], the
generalised acceleration and the world-frame forces at the four heel/toe points; the joint
torques are eliminated through the actuated rows of Eq. (1) and recovered afterwards::

    min_x  w_torso ‖q̈_base − a_torso‖² + w_joint ‖q̈_joints − a_joints‖²
           + Σ_swing feet w_foot ‖P (J q̈ + J̇ q̇) − P a_foot‖² + w_force ‖f‖²
    s.t.   M_b q̈ + b_b = J_bᵀ f                       floating-base rows of Eq. (1)
           P (J q̈ + J̇ q̇) = 0                          stance feet (heel and toe)
           −τ_max ≤ M_a q̈ + b_a − J_aᵀ f ≤ τ_max       actuated rows, Table I limits
           |f_x|, |f_y| ≤ μ f_z,  0 ≤ f_z ≤ f_max      stance points;  f = 0 otherwise

with M, b = C(q, q̇) from Pinocchio (``crba``, ``nonLinearEffects``), P the independent
heel/toe rows of :mod:`momentum_ik.kinematics`, and task accelerations
``a = a_ref + k_p e + k_d ė`` toward the IK reference (the reference acceleration is the
difference of consecutive reference velocities). The torso task is written in base_link
coordinates, like Pinocchio's free-flyer q̈.

Momentum conservation in flight ([36]): with no contact force, the floating-base rows read
M_b q̈ + b_b = 0, which *is* ḣ_G = 0 (and ṗ_G = m g): the centroidal momentum's rate is the
floating-base wrench. The constraint is therefore imposed exactly by the dynamics rows
rather than added as linearly dependent rows; the tests check ḣ_G = 0 with Pinocchio's
``computeCentroidalMomentumTimeVariation``.

The QP keeps one sparsity pattern (dense blocks; swing rows relaxed to ±∞) so OSQP is set
up once and warm-started every tick. The commanded torque is the QP's τ plus a low-gain
joint PD around the IK reference (gains by joint type), clipped to Table I's limits.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import osqp
import pinocchio as pin
from scipy import sparse

from kuavo_description.model import KuavoModel
from momentum_ik.config import WbcConfig
from momentum_ik.kinematics import FEET, ROWS_PER_FOOT, WholeBodyKinematics, independent_point_rows

NC = 4  # contact points
INF = np.inf


class WbcFailed(RuntimeError):
    """The QP did not solve; ``status`` is OSQP's status text."""

    def __init__(self, status: str, message: str = "") -> None:
        super().__init__(message or f"WBC QP not solved: {status}")
        self.status = status


@dataclass(frozen=True)
class WbcReference:
    """The IK reference for one control tick.

    Attributes:
        q: reference configuration, Pinocchio order (17,).
        v: reference velocity (16,).
        a: reference acceleration (16,), e.g. (v_k − v_{k−1})/Δt.
        stance: which heel/toe points are in stance (4,) bool; a foot counts as in stance
            when either of its points is.
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    stance: np.ndarray


@dataclass(frozen=True)
class WbcOutput:
    """Result of one tick.

    Attributes:
        tau: commanded joint torques, order of ``kuavo.joint_names`` [N·m] (10,).
        tau_qp: the QP's torques before the PD term, same order (10,).
        qdd: the QP's generalised acceleration (16,).
        f_W: contact forces (4, 3) [N].
        solve_time: OSQP's solve time [s].
        iterations: OSQP iterations.
    """

    tau: np.ndarray
    tau_qp: np.ndarray
    qdd: np.ndarray
    f_W: np.ndarray
    solve_time: float
    iterations: int


def _rotation_error_W(R_WB: np.ndarray, R_WB_ref: np.ndarray) -> np.ndarray:
    """World-frame rotation vector taking R_WB to R_WB_ref: log(R_ref R^T)."""
    return pin.log3(R_WB_ref @ R_WB.T)


class WholeBodyController:
    """The QP and its warm-started OSQP instance; :meth:`solve` runs one tick."""

    def __init__(self, kuavo: KuavoModel, config: WbcConfig | None = None) -> None:
        self.config = c = config or WbcConfig()
        self.kuavo = kuavo
        self.model = kuavo.pin_model
        self.kin = WholeBodyKinematics(kuavo)
        self.ref_kin = WholeBodyKinematics(kuavo)
        nv = self.model.nv
        self.nv, self.nx = nv, nv + 3 * NC
        self.actuated = np.asarray(kuavo.pin_v_index)  # v indices in joint_names order
        self.tau_max = kuavo.torque_limits * c.torque_margin
        self.pd_kp = c.pd_kp.for_joints(kuavo.joint_names)
        self.pd_kd = c.pd_kd.for_joints(kuavo.joint_names)
        # Constraint rows: dynamics (6), stance feet (10), torques (10), friction (16), force box (12).
        self.rows = {"dyn": 6, "contact": 2 * ROWS_PER_FOOT, "tau": len(self.actuated), "cone": 4 * NC, "box": 3 * NC}
        self.m = sum(self.rows.values())
        self._offsets = dict(zip(self.rows, np.cumsum([0, *self.rows.values()])[:-1].tolist(), strict=True))
        self.A = np.zeros((self.m, self.nx))
        self.lower = np.zeros(self.m)
        self.upper = np.zeros(self.m)
        self._fill_constant_rows()
        self._triu = np.triu_indices(self.nx)
        order = np.lexsort((self._triu[0], self._triu[1]))  # CSC order: by column, then row
        self._P_rows, self._P_cols = self._triu[0][order], self._triu[1][order]
        self.solver: osqp.OSQP | None = None

    # -- structure -----------------------------------------------------------------
    def _fill_constant_rows(self) -> None:
        mu, nv = self.config.friction, self.nv
        o = self._offsets["cone"]
        for i in range(NC):
            fx, fy, fz = nv + 3 * i, nv + 3 * i + 1, nv + 3 * i + 2
            for k, (col, sign) in enumerate(((fx, 1.0), (fx, -1.0), (fy, 1.0), (fy, -1.0))):
                self.A[o + 4 * i + k, col] = sign
                self.A[o + 4 * i + k, fz] = -mu
        o = self._offsets["box"]
        self.A[o : o + 3 * NC, nv:] = np.eye(3 * NC)

    def _setup(self, P: np.ndarray, g: np.ndarray) -> None:
        c = self.config
        # Every upper-triangular entry structurally present, so the pattern never changes.
        indptr = np.concatenate([[0], np.cumsum(np.arange(1, self.nx + 1))])
        P_pattern = sparse.csc_matrix((P[self._P_rows, self._P_cols], self._P_rows, indptr), (self.nx,) * 2)
        A_pattern = sparse.csc_matrix(np.ones_like(self.A))
        A_pattern.data[:] = self.A.ravel(order="F")
        self.solver = osqp.OSQP()
        self.solver.setup(
            P_pattern,
            g,
            A_pattern,
            self.lower,
            self.upper,
            verbose=False,
            eps_abs=c.eps,
            eps_rel=c.eps,
            max_iter=c.max_iter,
            polishing=True,
            warm_starting=True,
        )

    # -- one tick ----------------------------------------------------------------------
    def task_accelerations(self, q: np.ndarray, v: np.ndarray, ref: WbcReference) -> dict[str, np.ndarray]:
        """Desired torso (base_link coordinates, 6), joint (10) and contact-point (4, 3) accelerations."""
        c, kin, rk = self.config, self.kin, self.ref_kin
        R, R_ref = kin.R_WB, rk.R_WB
        v_W, v_W_ref = R @ v[0:3], R_ref @ ref.v[0:3]
        w_W, w_W_ref = R @ v[3:6], R_ref @ ref.v[3:6]
        a_lin_W = (
            R_ref @ ref.a[0:3]
            + c.kp_torso_position * (ref.q[0:3] - q[0:3])
            + c.kd_torso_position * (v_W_ref - v_W)
        )
        a_ang_W = (
            R_ref @ ref.a[3:6]
            + c.kp_torso_orientation * _rotation_error_W(R, R_ref)
            + c.kd_torso_orientation * (w_W_ref - w_W)
        )
        torso = np.concatenate([R.T @ a_lin_W - np.cross(v[3:6], v[0:3]), R.T @ a_ang_W])
        dq = pin.difference(self.model, q, ref.q)[6:]
        joints = ref.a[6:] + c.kp_joint * dq + c.kd_joint * (ref.v[6:] - v[6:])
        v_feet, v_feet_ref = (kin.J_W_contacts @ v).reshape(NC, 3), (rk.J_W_contacts @ ref.v).reshape(NC, 3)
        feet = c.kp_foot * (rk.p_W_contacts - kin.p_W_contacts) + c.kd_foot * (v_feet_ref - v_feet)
        return {"torso": torso, "joints": joints, "feet": feet}

    def solve(self, q: np.ndarray, v: np.ndarray, ref: WbcReference) -> WbcOutput:
        """Joint torques for the measured state (q, v) tracking ``ref``; raises :class:`WbcFailed`."""
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        self._validate(q, v, ref)
        c, model, kin, nv = self.config, self.model, self.kin, self.nv
        stance = np.asarray(ref.stance, dtype=bool).copy()
        foot_stance = [bool(stance[h] or stance[t]) for h, t in FEET]
        for f, (h, t) in enumerate(FEET):
            stance[[h, t]] = foot_stance[f]

        kin.update(q)
        self.ref_kin.update(ref.q)
        data = kin.data
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        b = pin.nonLinearEffects(model, data, q, v)
        J = kin.J_W_contacts
        drift = kin.contact_drift(q, v).reshape(12)
        Psel = independent_point_rows(kin.p_W_contacts)
        tasks = self.task_accelerations(q, v, ref)

        # Constraints.
        A, lo, up, o = self.A, self.lower, self.upper, self._offsets
        A[0:6, :nv], A[0:6, nv:], lo[0:6], up[0:6] = M[:6], -J[:, :6].T, -b[:6], -b[:6]
        r0 = o["contact"]
        A[r0 : r0 + 10, :nv] = Psel @ J
        rhs = -Psel @ drift
        for f in range(2):
            rows = slice(r0 + ROWS_PER_FOOT * f, r0 + ROWS_PER_FOOT * (f + 1))
            lo[rows], up[rows] = (rhs[rows.start - r0 : rows.stop - r0],) * 2 if foot_stance[f] else (-INF, INF)
        r0, act = o["tau"], self.actuated
        A[r0 : r0 + len(act), :nv], A[r0 : r0 + len(act), nv:] = M[act], -J[:, act].T
        lo[r0 : r0 + len(act)], up[r0 : r0 + len(act)] = -self.tau_max - b[act], self.tau_max - b[act]
        r0 = o["cone"]
        lo[r0 : r0 + 4 * NC], up[r0 : r0 + 4 * NC] = -INF, 0.0
        r0 = o["box"]
        for i in range(NC):
            on = stance[i]
            lo[r0 + 3 * i : r0 + 3 * i + 3] = (-c.f_max, -c.f_max, 0.0) if on else 0.0
            up[r0 + 3 * i : r0 + 3 * i + 3] = c.f_max if on else 0.0

        # Cost ½ xᵀ P x + gᵀ x from the weighted tasks.
        P = np.zeros((self.nx, self.nx))
        g = np.zeros(self.nx)
        P[range(6), range(6)] = c.w_torso
        g[:6] = -c.w_torso * tasks["torso"]
        P[range(6, nv), range(6, nv)] = c.w_joint
        g[6:nv] = -c.w_joint * tasks["joints"]
        P[range(nv, self.nx), range(nv, self.nx)] = c.w_force
        for f, (h, t) in enumerate(FEET):
            if foot_stance[f]:
                continue
            rows = slice(ROWS_PER_FOOT * f, ROWS_PER_FOOT * (f + 1))
            Jf = Psel[rows] @ J
            err = Psel[rows] @ (tasks["feet"].reshape(12) - drift)
            P[:nv, :nv] += c.w_foot * Jf.T @ Jf
            g[:nv] -= c.w_foot * Jf.T @ err

        if self.solver is None:
            self._setup(P, g)
        else:
            self.solver.update(Px=P[self._P_rows, self._P_cols], Ax=A.ravel(order="F"), q=g, l=lo, u=up)
        started = time.perf_counter()
        result = self.solver.solve()
        elapsed = time.perf_counter() - started
        status = result.info.status
        if status != "solved" or result.x is None or not np.all(np.isfinite(result.x)):
            raise WbcFailed(str(status))
        x = np.asarray(result.x)
        qdd, f = x[:nv], x[nv:]
        tau_pin = M[act] @ qdd + b[act] - J[:, act].T @ f
        tau_qp = np.clip(tau_pin, -self.tau_max, self.tau_max)
        pd = self.pd_kp * pin.difference(model, q, ref.q)[act] + self.pd_kd * (ref.v[act] - v[act])
        tau = np.clip(tau_qp + pd, -self.tau_max, self.tau_max)
        return WbcOutput(tau, tau_qp, qdd, f.reshape(NC, 3), elapsed, int(result.info.iter))

    def damping_torques(self, v: np.ndarray) -> np.ndarray:
        """The safe mode: τ = −d q̇ on every joint (order of ``kuavo.joint_names``), clipped."""
        v = np.asarray(v, dtype=float)
        tau = -self.config.damping * np.nan_to_num(v[self.actuated])
        return np.clip(tau, -self.tau_max, self.tau_max)

    def _validate(self, q: np.ndarray, v: np.ndarray, ref: WbcReference) -> None:
        checks = {
            "q": (q, (self.model.nq,)),
            "v": (v, (self.nv,)),
            "reference q": (np.asarray(ref.q), (self.model.nq,)),
            "reference v": (np.asarray(ref.v), (self.nv,)),
            "reference a": (np.asarray(ref.a), (self.nv,)),
            "stance": (np.asarray(ref.stance, dtype=float), (NC,)),
        }
        for name, (value, shape) in checks.items():
            if value.shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {value.shape}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{name} has non-finite values")
