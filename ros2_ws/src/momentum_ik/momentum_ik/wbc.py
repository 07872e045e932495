"""Whole-body controller: a weighted QP over accelerations and contact forces (Sec. III-E).

ROS-free. In the style of Feng et al. [35]. Decision variables x = [q̈ (16); f (12)], the
generalised acceleration and the world-frame forces at the four heel/toe points; the joint
torques are eliminated through the actuated rows of Eq. (1) and recovered afterwards::

    min_x  w_torso ‖q̈_base − a_torso‖² + w_joint ‖q̈_joints − a_joints‖²
           + Σ_swing feet w_foot ‖P (J q̈ + J̇ q̇) − P a_foot‖² + w_f ‖f − f_ref‖²
           + w_k ‖Σ_i (p_i − c) × f_i − k̇_des‖²                 (when a momentum reference is given)
    s.t.   M_b q̈ + b_b = J_bᵀ f                       floating-base rows of Eq. (1)
           P (J q̈ + J̇ q̇) = 0                          stance feet (heel and toe)
           −τ_max ≤ M_a q̈ + b_a − J_aᵀ f ≤ τ_max       actuated rows, Table I limits
           |f_x|, |f_y| ≤ μ f_z,  0 ≤ f_z ≤ f_max      stance points;  f = 0 otherwise

with f_ref the MPC's forces when the reference carries them (w_f = ``w_force_plan``: the
feedforward of launch and landing), else the previous tick's (w_f = ``w_force``). With the
MPC's forces the stance is force-led: the torso and joint tasks weigh ``w_torso_plan`` and
``w_joint_plan`` instead, so that the launch delivers the planned momentum rather than the
IK's kinematics, and in the landing (``WbcReference.landing``) the torso weighs
``w_torso_landing``, to stop its rotation; in flight they weigh ``w_torso_flight`` and
``w_joint_flight``, below the swing feet's ``w_foot``, and in an in-place flight (horizontal CoM speed below
``in_place_speed``) the torso weighs ``w_torso_flight_in_place`` (see
:class:`~momentum_ik.config.WbcConfig`). M and
b = C(q, q̇) from Pinocchio (``crba``, ``nonLinearEffects``); P the independent heel/toe rows
of :mod:`momentum_ik.kinematics`; task accelerations ``a = a_ref + k_p e + k_d ė`` toward
the IK reference (a_ref: the difference of consecutive reference velocities). The torso task is written in base_link
coordinates, like Pinocchio's free-flyer q̈.

Centroidal angular momentum (``h_ref``, e.g. the MPC's): in stance its rate is the moment of
the contact forces about the CoM, k̇ = Σ (p_i − c) × f_i, linear in f; the task asks for
k̇_des = A_k f_plan + k_p^k (h_ref − k) with k = A_G,ang q̇ measured (momentum-based balance in
the style of Lee & Goswami): the moment of the MPC's forces ``f_W`` about the measured CoM
when the reference carries them, plus feedback. Without that feed-forward the task pulled the
moment toward k_p^k (h_ref − k) alone, against the forces the MPC had planned. Without the task
(weight 0) only the planned forces and the torso orientation steer the whole body's rotation,
and what the launch's 2 m g push does to the momentum beyond the plan stays (``WbcConfig``).

Momentum conservation in flight ([36]): with no contact force, the floating-base rows read
M_b q̈ + b_b = 0, which *is* ḣ_G = 0 (and ṗ_G = m g): the centroidal momentum's rate is the
floating-base wrench. The constraint is therefore imposed exactly by the dynamics rows
rather than added as linearly dependent rows; the tests check ḣ_G = 0 with Pinocchio's
``computeCentroidalMomentumTimeVariation``.

Each contact mode (both feet, one, none) has its own dense QP, with variables for the
stance points' forces only; ProxQP (proxsuite, dense backend) sets it up once and
warm-starts it from its previous solution every tick. The commanded torque is the QP's τ plus a low-gain
joint PD around the IK reference (gains by joint type), clipped to Table I's limits.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from kuavo_description.model import KuavoModel
from kuavo_description.proxqp_portable import proxsuite  # the portable build: traces independent of the heap
from momentum_ik.config import WbcConfig
from momentum_ik.kinematics import FEET, ROWS_PER_FOOT, WholeBodyKinematics, independent_point_rows

NC = 4  # contact points
INF = np.inf


class WbcFailed(RuntimeError):
    """The QP did not solve; ``status`` is ProxQP's status (e.g. ``PROXQP_PRIMAL_INFEASIBLE``)."""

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
        f_W: the MPC's contact forces (4, 3) [N] to regularise toward (weight
            ``w_force_plan``), or None: regularise toward the previous tick's forces.
        h_ref: centroidal angular momentum to track in stance (3,) [N·m·s] (weight
            ``w_angular_momentum``), or None: no momentum task.
        landing: the reference is the landing phase's: a force-led stance then weighs the
            torso task ``w_torso_landing`` rather than ``w_torso_plan``.
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    stance: np.ndarray
    f_W: np.ndarray | None = None
    h_ref: np.ndarray | None = None
    landing: bool = False


@dataclass(frozen=True)
class WbcOutput:
    """Result of one tick.

    Attributes:
        tau: commanded joint torques, order of ``kuavo.joint_names`` [N·m] (10,).
        tau_qp: the QP's torques before the PD term, same order (10,).
        qdd: the QP's generalised acceleration (16,).
        f_W: contact forces (4, 3) [N].
        solve_time: wall time of the ProxQP update + solve [s].
        iterations: ProxQP iterations.
        soft_contact: the hard QP was infeasible and the stance rows were solved as a cost.
    """

    tau: np.ndarray
    tau_qp: np.ndarray
    qdd: np.ndarray
    f_W: np.ndarray
    solve_time: float
    iterations: int
    soft_contact: bool = False


@dataclass(frozen=True)
class WbcQp:
    """One tick's QP, ½ xᵀHx + gᵀx s.t. A x = b, lower ≤ C x ≤ upper, and what recovers τ."""

    mode: _ModeQp
    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    M: np.ndarray  # mass matrix (16, 16)
    bias: np.ndarray  # C(q, q̇) q̇ + g(q) (16,)
    Jc: np.ndarray  # stance points' Jacobian rows (3·n, 16)


def _rotation_error_W(R_WB: np.ndarray, R_WB_ref: np.ndarray) -> np.ndarray:
    """World-frame rotation vector taking R_WB to R_WB_ref: log(R_ref R^T)."""
    return pin.log3(R_WB_ref @ R_WB.T)


class _ModeQp:
    """The dense QP of one contact mode (which feet stand), set up once and warm-started."""

    def __init__(self, nv: int, feet: tuple[bool, bool], n_tau: int, config: WbcConfig, soft: bool = False) -> None:
        self.feet = feet
        self.points = [i for f, pts in enumerate(FEET) if feet[f] for i in pts]
        self.n_f = 3 * len(self.points)
        self.n = nv + self.n_f
        self.n_eq = 6 + (0 if soft else ROWS_PER_FOOT * sum(feet))
        self.n_in = n_tau + 5 * len(self.points)  # torques; 4 pyramid edges + f_z ≤ f_max per point
        self.qp = proxsuite.proxqp.dense.QP(self.n, self.n_eq, self.n_in)
        self.qp.settings.eps_abs = config.eps
        self.qp.settings.eps_rel = 0.0
        self.qp.settings.max_iter = config.max_iter
        # ProxQP's default 1e-4 certificate threshold declared feasible QPs with large task
        # terms (‖g‖ ~ 1e4) infeasible; HiGHS confirmed them feasible.
        self.qp.settings.eps_primal_inf = 1e-8
        self.qp.settings.eps_dual_inf = 1e-8
        # The previous primal-dual solution with the penalties reset: WARM_START_WITH_PREVIOUS_RESULT
        # (penalties kept too) misreported feasible QPs as infeasible after large changes.
        self.qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.COLD_START_WITH_PREVIOUS_RESULT
        self.initialised = False
        self.retries = 0
        self.f_previous: np.ndarray | None = None
        # Constant friction rows: ±f_x − μ f_z ≤ 0, ±f_y − μ f_z ≤ 0, 0 ≤ f_z ≤ f_max.
        mu = config.friction
        self.cone = np.zeros((5 * len(self.points), self.n))
        for k in range(len(self.points)):
            fx, fy, fz = nv + 3 * k, nv + 3 * k + 1, nv + 3 * k + 2
            rows = self.cone[5 * k : 5 * k + 5]
            rows[0, fx], rows[1, fx], rows[2, fy], rows[3, fy] = 1.0, -1.0, 1.0, -1.0
            rows[0:4, fz] = -mu
            rows[4, fz] = 1.0
        self.cone_lower = np.tile([-INF, -INF, -INF, -INF, 0.0], len(self.points))
        self.cone_upper = np.tile([0.0, 0.0, 0.0, 0.0, config.f_max], len(self.points))

    def solve(self, H, g, A, b, C, lower, upper):
        """Solve from the previous solution; if that fails, once more from scratch."""
        if self.initialised:
            self.qp.update(H, g, A, b, C, lower, upper, update_preconditioner=True)
            self.qp.solve()
            if self.qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
                return self.qp.results
            self.retries += 1
        # A fresh start for the first solve (and the retry): "previous result" would otherwise be
        # whatever memory the new QP holds, which made two runs of one jump differ at takeoff.
        self.qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.NO_INITIAL_GUESS
        self.qp.init(H, g, A, b, C, lower, upper)
        self.initialised = True
        self.qp.solve()
        self.qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.COLD_START_WITH_PREVIOUS_RESULT
        return self.qp.results


def com_velocity_W(R_WB: np.ndarray, M: np.ndarray, v: np.ndarray, mass: float) -> np.ndarray:
    """The CoM velocity in the world from the joint-space inertia M (16, 16) at (q, v): the first
    rows of M q̇ are the linear momentum in base_link axes (Pinocchio's free flyer)."""
    return R_WB @ (M[:3] @ v) / mass


class WholeBodyController:
    """The QP of each contact mode and its solver; :meth:`solve` runs one tick."""

    def __init__(
        self,
        kuavo: KuavoModel,
        config: WbcConfig | None = None,
        kinematics: tuple[WholeBodyKinematics, WholeBodyKinematics] | None = None,
    ) -> None:
        """``kinematics``: the (measured, reference) kinematics objects, shared with the IK of the
        same loop (its ``measured`` and its own), so that each configuration of a tick is
        evaluated once; by default the WBC's own."""
        self.config = c = config or WbcConfig()
        self.kuavo = kuavo
        self.model = kuavo.pin_model
        self.kin, self.ref_kin = kinematics or (WholeBodyKinematics(kuavo), WholeBodyKinematics(kuavo))
        self.nv = self.model.nv
        self.actuated = np.asarray(kuavo.pin_v_index)  # v indices in joint_names order
        self.tau_max = kuavo.torque_limits * c.torque_margin
        self.pd_kp = c.pd_kp.for_joints(kuavo.joint_names)
        self.pd_kd = c.pd_kd.for_joints(kuavo.joint_names)
        self._modes: dict[tuple, _ModeQp] = {}  # (left, right) stance, and ((left, right), "soft")
        self.weight = kuavo.total_mass * 9.81
        self._lower = np.tril_indices(self.nv, -1)

    # -- one tick ----------------------------------------------------------------------
    def task_accelerations(self, q: np.ndarray, v: np.ndarray, ref: WbcReference) -> dict[str, np.ndarray]:
        """Desired torso (base_link coordinates, 6), joint (10) and contact-point (4, 3) accelerations."""
        c, kin, rk = self.config, self.kin, self.ref_kin
        R, R_ref = kin.R_WB, rk.R_WB
        v_W, v_W_ref = R @ v[0:3], R_ref @ ref.v[0:3]
        w_W, w_W_ref = R @ v[3:6], R_ref @ ref.v[3:6]
        a_lin_W = (
            R_ref @ ref.a[0:3] + c.kp_torso_position * (ref.q[0:3] - q[0:3]) + c.kd_torso_position * (v_W_ref - v_W)
        )
        a_ang_W = (
            R_ref @ ref.a[3:6]
            + c.kp_torso_orientation * _rotation_error_W(R, R_ref)
            + c.kd_torso_orientation * (w_W_ref - w_W)
        )
        w, u = v[3:6], v[0:3]
        w_cross_u = np.array([w[1] * u[2] - w[2] * u[1], w[2] * u[0] - w[0] * u[2], w[0] * u[1] - w[1] * u[0]])
        torso = np.concatenate([R.T @ a_lin_W - w_cross_u, R.T @ a_ang_W])
        dq = pin.difference(self.model, q, ref.q)[6:]
        joints = ref.a[6:] + c.kp_joint * dq + c.kd_joint * (ref.v[6:] - v[6:])
        v_feet, v_feet_ref = (kin.J_W_contacts @ v).reshape(NC, 3), (rk.J_W_contacts @ ref.v).reshape(NC, 3)
        feet = c.kp_foot * (rk.p_W_contacts - kin.p_W_contacts) + c.kd_foot * (v_feet_ref - v_feet)
        return {"torso": torso, "joints": joints, "feet": feet}

    def solve(self, q: np.ndarray, v: np.ndarray, ref: WbcReference) -> WbcOutput:
        """Joint torques for the measured state (q, v) tracking ``ref``; raises :class:`WbcFailed`."""
        qp = self.build(q, v, ref)
        mode, nv, act = qp.mode, self.nv, self.actuated
        started = time.perf_counter()
        results = mode.solve(qp.H, qp.g, qp.A, qp.b, qp.C, qp.lower, qp.upper)
        status = results.info.status
        soft = False
        if status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED and self.config.w_contact_soft > 0 and mode.points:
            results, soft = self._solve_soft(qp), True
            status = results.info.status
        elapsed = time.perf_counter() - started
        x = np.asarray(results.x)
        if status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED or not np.isfinite(x).all():
            raise WbcFailed(str(status).rsplit(".", 1)[-1])
        qdd = x[:nv]
        mode.f_previous = x[nv:].copy()
        f_W = np.zeros((NC, 3))
        f_W[mode.points] = x[nv:].reshape(-1, 3)
        tau_pin = qp.M[act] @ qdd + qp.bias[act] - qp.Jc[:, act].T @ x[nv:]
        tau_qp = np.minimum(np.maximum(tau_pin, -self.tau_max), self.tau_max)  # np.clip, at half the cost
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        pd = self.pd_kp * pin.difference(self.model, q, ref.q)[act] + self.pd_kd * (ref.v[act] - v[act])
        tau = np.minimum(np.maximum(tau_qp + pd, -self.tau_max), self.tau_max)
        return WbcOutput(tau, tau_qp, qdd, f_W, elapsed, int(results.info.iter), soft)

    def _solve_soft(self, qp: WbcQp):
        """The same QP with the stance rows as a cost (weight ``w_contact_soft``) instead of equalities.

        With the feet free to accelerate the QP is always feasible (f = 0 and the passive
        dynamics satisfy every constraint). It answers the ticks where the hard QP is infeasible:
        feet already leaving the ground at takeoff (0.2–0.9 m/s, joints at 15–33 rad/s) while the
        measured-contact debounce still counts them as stance.
        """
        mode = qp.mode
        key = (mode.feet, "soft")
        soft = self._modes.get(key)
        if soft is None:
            soft = self._modes[key] = _ModeQp(self.nv, mode.feet, len(self.actuated), self.config, soft=True)
        w = self.config.w_contact_soft
        rows_A, rows_b = qp.A[6:], qp.b[6:]
        H = qp.H + w * rows_A.T @ rows_A
        g = qp.g - w * rows_A.T @ rows_b
        soft.f_previous = mode.f_previous
        return soft.solve(H, g, qp.A[:6], qp.b[:6], qp.C, qp.lower, qp.upper)

    def build(self, q: np.ndarray, v: np.ndarray, ref: WbcReference) -> WbcQp:
        """The QP of this tick (validated inputs; nothing solved)."""
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        self._validate(q, v, ref)
        c, model, kin, nv, act = self.config, self.model, self.kin, self.nv, self.actuated
        stance = np.asarray(ref.stance, dtype=bool)
        feet = tuple(bool(stance[h] or stance[t]) for h, t in FEET)
        mode = self._modes.get(feet)
        if mode is None:
            mode = self._modes[feet] = _ModeQp(nv, feet, len(act), c)

        kin.update(q)
        self.ref_kin.update(ref.q)
        M = pin.crba(model, kin.data, q)  # upper triangle only
        M[self._lower] = M.T[self._lower]
        b = pin.nonLinearEffects(model, kin.data, q, v)
        drift = kin.contact_drift(q, v).reshape(12)
        Psel = independent_point_rows(kin.p_W_contacts)
        PJ, Pdrift = Psel @ kin.J_W_contacts, Psel @ drift
        tasks = self.task_accelerations(q, v, ref)
        # Stance points' Jacobian columns of Jᵀ f.
        point_rows = np.concatenate([np.arange(3 * i, 3 * i + 3) for i in mode.points]) if mode.points else []
        Jc = kin.J_W_contacts[point_rows]  # (n_f, nv)

        # Equalities: floating-base rows of Eq. (1); stance feet's independent heel/toe rows.
        n = mode.n
        A = np.zeros((mode.n_eq, n))
        beq = np.zeros(mode.n_eq)
        A[:6, :nv], A[:6, nv:], beq[:6] = M[:6], -Jc[:, :6].T, -b[:6]
        row = 6
        for f in range(2):
            if feet[f]:
                rows = slice(ROWS_PER_FOOT * f, ROWS_PER_FOOT * (f + 1))
                A[row : row + ROWS_PER_FOOT, :nv] = PJ[rows]
                beq[row : row + ROWS_PER_FOOT] = -Pdrift[rows]
                row += ROWS_PER_FOOT
        # Inequalities: Table I torques through the actuated rows; friction pyramids.
        C = np.zeros((mode.n_in, n))
        lower, upper = np.empty(mode.n_in), np.empty(mode.n_in)
        nt = len(act)
        C[:nt, :nv], C[:nt, nv:] = M[act], -Jc[:, act].T
        lower[:nt], upper[:nt] = -self.tau_max - b[act], self.tau_max - b[act]
        C[nt:], lower[nt:], upper[nt:] = mode.cone, mode.cone_lower, mode.cone_upper

        # Cost ½ xᵀ H x + gᵀ x of the weighted tasks.
        H = np.zeros((n, n))
        g = np.zeros(n)
        # Force-led stance: with the MPC's forces to follow, the kinematic tasks weigh less (the
        # landing's torso excepted); in flight, less than the swing feet, unless the jump is in
        # place (M's first rows times q̇: the linear momentum in base_link axes).
        force_led = bool(mode.points) and ref.f_W is not None
        if not mode.points:
            v_com = com_velocity_W(kin.R_WB, M, v, self.kuavo.total_mass)
            in_place = math.hypot(v_com[0], v_com[1]) < c.in_place_speed
            w_torso, w_joint = (c.w_torso_flight_in_place if in_place else c.w_torso_flight), c.w_joint_flight
        elif force_led:
            w_torso, w_joint = (c.w_torso_landing if ref.landing else c.w_torso_plan), c.w_joint_plan
        else:
            w_torso, w_joint = c.w_torso, c.w_joint
        H[range(6), range(6)] = w_torso
        g[:6] = -w_torso * tasks["torso"]
        H[range(6, nv), range(6, nv)] = w_joint
        g[6:nv] = -w_joint * tasks["joints"]
        # Force regularisation around the previous tick's forces (first tick: the static share
        # m g per stance point): it fixes the distribution the tasks leave free and, unlike a
        # pull toward zero or any fixed split, biases no steady state.
        if force_led:  # the MPC's forces: the feedforward of the launch and the landing
            H[range(nv, n), range(nv, n)] = c.w_force_plan
            g[nv:] = -c.w_force_plan * np.asarray(ref.f_W, dtype=float)[mode.points].reshape(-1)
        elif mode.points:
            H[range(nv, n), range(nv, n)] = c.w_force
            if mode.f_previous is None:
                mode.f_previous = np.tile([0.0, 0.0, self.weight / len(mode.points)], len(mode.points))
            g[nv:] = -c.w_force * mode.f_previous
        if mode.points and ref.h_ref is not None and c.w_angular_momentum > 0:
            # k̇ = Σ (p_i − c) × f_i = A_k f, with A_k = [skew(p_i − c) ...] (3 × n_f).
            k_meas = kin.A_G[3:] @ v
            A_k = np.zeros((3, mode.n_f))
            for m, i in enumerate(mode.points):
                x, y, z = kin.p_W_contacts[i] - kin.p_W_com
                A_k[:, 3 * m : 3 * m + 3] = [[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]]
            kdot_des = c.kp_angular_momentum * (np.asarray(ref.h_ref, dtype=float) - k_meas)
            if ref.f_W is not None:  # feed-forward: the planned forces' moment about the measured CoM
                kdot_des = kdot_des + A_k @ np.asarray(ref.f_W, dtype=float)[mode.points].reshape(-1)
            H[nv:, nv:] += c.w_angular_momentum * A_k.T @ A_k
            g[nv:] -= c.w_angular_momentum * A_k.T @ kdot_des
        for f in range(2):
            if not feet[f]:
                rows = slice(ROWS_PER_FOOT * f, ROWS_PER_FOOT * (f + 1))
                err = (Psel @ tasks["feet"].reshape(12))[rows] - Pdrift[rows]
                H[:nv, :nv] += c.w_foot * PJ[rows].T @ PJ[rows]
                g[:nv] -= c.w_foot * PJ[rows].T @ err

        return WbcQp(mode, H, g, A, beq, C, lower, upper, M, b, Jc)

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
        if ref.f_W is not None:
            checks["reference f_W"] = (np.asarray(ref.f_W, dtype=float), (NC, 3))
        if ref.h_ref is not None:
            checks["reference h_ref"] = (np.asarray(ref.h_ref, dtype=float), (3,))
        for name, (value, shape) in checks.items():
            if value.shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {value.shape}")
            if not np.isfinite(value).all():
                raise ValueError(f"{name} has non-finite values")
