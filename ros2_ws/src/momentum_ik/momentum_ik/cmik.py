"""Centroidal-momentum-based IK, Eq. (18)–(21) (ROS-free).

Both forms map the MPC's centroidal plan to a whole-body reference (q, q̇) each control
tick. The IK owns its configuration: it integrates q̇ from its own previous q on the
configuration manifold (``pin.integrate``), and ``fk`` quantities are forward kinematics
of that configuration; the MPC, replanned from the estimated state every 10 ms, keeps it
close to the robot.

Simplified mapping, Eq. (19)–(21) (:class:`SimplifiedCmik`), q̇ the only variable::

    min_q̇ ‖H^mpc + H^aug − A(q) q̇‖²_Wcm + ‖q̇‖²_Wq̇
    s.t.  J q̇ = ρ̇^des + ρ̇^aug,     ρ̇^aug = k_ρ (ρ^mpc − ρ^fk)                    (20)
          H^aug = [m k_r (r^mpc − r^fk);  k_R R^fk (R^fkᵀ R* − R*ᵀ R^fk)∨]        (21)

Instantaneous mapping, Eq. (18) (:class:`InstantaneousCmik`), q and q̇ with q = q^pre ⊕ q̇ Δt::

    min_q̇ ‖H^mpc − A(q) q̇‖²_Wcm + ‖q̇‖²_Wq̇ + ‖q ⊖ q*‖²_Wq
    s.t.  r^mpc = F_r(q),   ρ^mpc = F_ρ(q)

solved by Gauss–Newton on q̇: the constraints are linearised exactly (d q/d q̇ =
Δt·dIntegrate), A(q) is frozen at the iterate (its derivative times q̇ Δt is O(Δt)).

Choices the paper leaves open, written here once:

* H is ordered [m ṙ; h] (Pinocchio); the paper's Eq. (2) puts h first.
* The paper's norms are squared (a least-squares QP, solved by one KKT system).
* Eq. (21)'s linear block is scaled by the mass, m k_r (r^mpc − r^fk), so k_r = 10 is a
  CoM-velocity gain in 1/s; its angular block (a torso-frame vector) is rotated into the
  world frame, where h lives. In flight (no contact point in stance) the angular augment
  uses ``k_R_flight`` (default 1): the angular momentum is conserved then, and an augment
  asks for momentum the robot does not have. In the landing phase (``landing``, set by the
  jump stage) it uses ``k_R_landing`` (default 3; Table II: 1).
* The foot constraint keeps the 5 independent rows per foot
  (:func:`momentum_ik.kinematics.independent_point_rows`); the 12 heel/toe rows have rank 10.
* ρ^mpc is the MPC's contact points in stance and the landing controller's ρ^des in flight;
  ρ̇^des likewise.
* q* of Eq. (18) takes its torso orientation from R* (so the posture term never fights the
  plan's heading) and weighs only torso roll/pitch and the joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from kuavo_description.model import KuavoModel
from momentum_ik.config import CmikConfig
from momentum_ik.kinematics import WholeBodyKinematics, independent_point_rows, vee_skew

KKT_REGULARISATION = 1e-10
"""−εI in the KKT's constraint block, used only when the exact KKT system is singular (a leg
through a singularity); it then relaxes the constraints by ε·λ."""

_EYE3 = np.eye(3)


class CmikFailed(RuntimeError):
    """The IK could not produce a finite reference (singular KKT, non-finite result)."""


class TargetRejected(ValueError):
    """A centroidal target is non-finite or has the wrong shape."""


@dataclass(frozen=True)
class CentroidalTarget:
    """What the IK tracks at one control tick, world frame.

    Attributes:
        p_W_com: r^mpc [m] (3,).
        v_W_com: ṙ^mpc [m/s] (3,).
        h: centroidal angular momentum [N·m·s] (3,).
        p_W_contacts: ρ^mpc (stance) or ρ^des (flight, Eq. 22) [m] (4, 3).
        v_W_contacts: ρ̇^des [m/s] (4, 3).
        R_W_torso_nominal: R*, the nominal torso orientation (3, 3).
    """

    p_W_com: np.ndarray
    v_W_com: np.ndarray
    h: np.ndarray
    p_W_contacts: np.ndarray
    v_W_contacts: np.ndarray
    R_W_torso_nominal: np.ndarray

    def validate(self) -> None:
        shapes = {
            "p_W_com": (3,),
            "v_W_com": (3,),
            "h": (3,),
            "p_W_contacts": (4, 3),
            "v_W_contacts": (4, 3),
            "R_W_torso_nominal": (3, 3),
        }
        for name, shape in shapes.items():
            value = np.asarray(getattr(self, name))
            if value.shape != shape:
                raise TargetRejected(f"{name} must have shape {shape}, got {value.shape}")
            if not np.isfinite(value).all():
                raise TargetRejected(f"{name} has non-finite values")
        R = np.asarray(self.R_W_torso_nominal)
        if np.abs(R.T @ R - _EYE3).max() > 1e-6:
            raise TargetRejected("R_W_torso_nominal is not a rotation matrix")


@dataclass(frozen=True)
class IkReference:
    """The IK's output: the whole-body reference for the WBC (Pinocchio q (17), v (16))."""

    q: np.ndarray
    v: np.ndarray


class _CmikBase:
    """Shared state: model, weights, the IK's own configuration."""

    def __init__(self, kuavo: KuavoModel, config: CmikConfig | None = None) -> None:
        self.config = config or CmikConfig()
        self.kuavo = kuavo
        self.model = kuavo.pin_model
        self.kin = WholeBodyKinematics(kuavo)
        c = self.config
        self.W_cm = np.array([c.w_linear_momentum] * 3 + [c.w_angular_momentum] * 3)
        self.W_qdot = np.array([c.w_qdot_base] * 6 + [c.w_qdot_joint] * (self.model.nv - 6))
        self.max_joint_rates = np.empty(self.model.nv - 6)  # v order, from the joint velocity limits
        self.max_joint_rates[np.asarray(kuavo.pin_v_index) - 6] = c.joint_rate_fraction * kuavo.velocity_limits
        self.q: np.ndarray | None = None
        self.v = np.zeros(self.model.nv)
        self.in_flight = False  # no contact point in stance: Eq. (21)'s orientation augment uses k_R_flight
        self.landing = False  # the supervisor's landing phase: it uses k_R_landing
        self.softened = 0  # ticks where Eq. (19)'s foot constraint was softened near a singularity

    def reset(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Start from configuration q (e.g. the estimated robot state)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.model.nq,) or not np.isfinite(q).all():
            raise ValueError(f"q must be {self.model.nq} finite values, got shape {q.shape}")
        self.q = q.copy()
        self.q[3:7] /= np.linalg.norm(self.q[3:7])
        self.v = np.zeros(self.model.nv) if v is None else np.asarray(v, dtype=float).copy()

    def _check(self, target: CentroidalTarget, dt: float) -> None:
        if self.q is None:
            raise CmikFailed("IK not initialised: call reset(q) with the robot's configuration first")
        target.validate()
        if not (np.isfinite(dt) and dt > 0.0):
            raise TargetRejected(f"dt must be positive, got {dt}")

    def _finish(self, q: np.ndarray, v: np.ndarray) -> IkReference:
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            raise CmikFailed("IK produced non-finite values")
        self.q, self.v = q, v
        return IkReference(q=q.copy(), v=v.copy())


def _solve_kkt(Q: np.ndarray, g: np.ndarray, C: np.ndarray, d: np.ndarray) -> np.ndarray:
    """argmin ½ xᵀQx − gᵀx s.t. Cx = d, through the (regularised) KKT system."""
    n, m = Q.shape[0], C.shape[0]
    K = np.zeros((n + m, n + m))
    K[:n, :n] = Q
    K[:n, n:] = C.T
    K[n:, :n] = C
    rhs = np.concatenate([g, d])
    try:
        x = np.linalg.solve(K, rhs)
        if np.isfinite(x).all():
            return x[:n]
    except np.linalg.LinAlgError:
        pass
    K[n:, n:] = -KKT_REGULARISATION * np.eye(m)
    try:
        x = np.linalg.solve(K, rhs)
    except np.linalg.LinAlgError as exc:
        raise CmikFailed(f"singular KKT system: {exc}") from exc
    return x[:n]


class SimplifiedCmik(_CmikBase):
    """Eq. (19) with the feedback augments (20) and (21); one KKT solve per tick."""

    def momentum_target(self, target: CentroidalTarget) -> np.ndarray:
        """H^mpc + H^aug of Eq. (19)/(21) at the current kinematics, [m ṙ; h]."""
        c, kin = self.config, self.kin
        R_fk, R_star = kin.R_WB, target.R_W_torso_nominal
        H = np.empty(6)
        H[:3] = kin.mass * (target.v_W_com + c.k_r * (target.p_W_com - kin.p_W_com))
        k_R = c.k_R_flight if self.in_flight else c.k_R_landing if self.landing else c.k_R
        H[3:] = target.h + k_R * (R_fk @ vee_skew(R_fk.T @ R_star - R_star.T @ R_fk))
        return H

    def foot_constraint(self, target: CentroidalTarget) -> tuple[np.ndarray, np.ndarray]:
        """(C, d) of J q̇ = ρ̇^des + k_ρ (ρ^mpc − ρ^fk), Eq. (19)–(20), on the independent rows."""
        kin = self.kin
        P = independent_point_rows(kin.p_W_contacts)
        rhs = target.v_W_contacts + self.config.k_rho * (target.p_W_contacts - kin.p_W_contacts)
        return P @ kin.J_W_contacts, P @ rhs.reshape(12)

    def velocity(self, target: CentroidalTarget) -> np.ndarray:
        """q̇ of Eq. (19) at the IK's current configuration.

        Near a leg singularity (a straight knee) the hard foot constraint asks for unbounded
        joint rates; when the exact solution has a joint beyond its velocity limit (scaled by
        ``joint_rate_fraction``), the constraint becomes a weighted term (``w_foot_soft``) with
        damping, which stays bounded.
        """
        self.kin.update(self.q)
        A = self.kin.A_G
        H = self.momentum_target(target)
        AtW = A.T * self.W_cm
        C, d = self.foot_constraint(target)
        Q, g = AtW @ A + np.diag(self.W_qdot), AtW @ H
        v = _solve_kkt(Q, g, C, d)
        c = self.config
        if np.all(np.abs(v[6:]) <= self.max_joint_rates):
            return v
        self.softened += 1
        w = c.w_foot_soft
        damping = np.diag(np.full(v.size, c.singular_damping))
        return np.linalg.solve(Q + w * C.T @ C + damping, g + w * C.T @ d)

    def step(self, target: CentroidalTarget, dt: float) -> IkReference:
        """Solve Eq. (19) and integrate: q ← q ⊕ q̇ Δt."""
        self._check(target, dt)
        v = self.velocity(target)
        return self._finish(pin.integrate(self.model, self.q, v * dt), v)


class InstantaneousCmik(_CmikBase):
    """Eq. (18): q and q̇ together, by Gauss–Newton on q̇ with q = q^pre ⊕ q̇ Δt."""

    def __init__(self, kuavo: KuavoModel, config: CmikConfig | None = None) -> None:
        super().__init__(kuavo, config)
        c = self.config
        nj = self.model.nv - 6
        # Rows of q ⊖ q* that are weighed: torso roll and pitch (tangent 3, 4), the joints.
        self.posture_rows = np.r_[3, 4, 6 : 6 + nj]
        self.W_q = np.array([c.w_posture_tilt] * 2 + [c.w_posture_joint] * nj)
        self.iterations = 0
        self.residual = np.inf

    def q_star(self, target: CentroidalTarget) -> np.ndarray:
        """Nominal posture q* with the torso orientation R*."""
        q_star = self.kuavo.q_nominal.copy()
        q_star[3:7] = pin.Quaternion(target.R_W_torso_nominal).coeffs()
        return q_star

    def constraints(
        self, v: np.ndarray, q_pre: np.ndarray, target: CentroidalTarget, dt: float, P: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """c(q̇) = [F_r(q) − r^mpc; P(F_ρ(q) − ρ^mpc)] and dc/dq̇ at q = q^pre ⊕ q̇ Δt.

        Returns (c, dc/dq̇, q, dq/dq̇); the kinematics are left updated at q.
        """
        kin = self.kin
        q = pin.integrate(self.model, q_pre, v * dt)
        kin.update(q)
        dq_dv = pin.dIntegrate(self.model, q_pre, v * dt, pin.ARG1) * dt
        c = np.concatenate([kin.p_W_com - target.p_W_com, P @ (kin.p_W_contacts - target.p_W_contacts).reshape(12)])
        J = np.vstack([kin.A_G[:3] / kin.mass, P @ kin.J_W_contacts]) @ dq_dv
        return c, J, q, dq_dv

    def step(self, target: CentroidalTarget, dt: float) -> IkReference:
        """Solve Eq. (18) from the IK's configuration q^pre; returns (q, q̇)."""
        self._check(target, dt)
        model, kin = self.model, self.kin
        q_pre, q_star = self.q, self.q_star(target)
        P = independent_point_rows(np.asarray(target.p_W_contacts, dtype=float))
        H = np.concatenate([kin.mass * target.v_W_com, target.h])
        v = self.v.copy()
        for iteration in range(1, self.config.instantaneous_iterations + 1):
            self.iterations = iteration
            c, Jc, q, dq_dv = self.constraints(v, q_pre, target, dt, P)
            e = pin.difference(model, q_star, q)[self.posture_rows]
            G = pin.dDifference(model, q_star, q, pin.ARG1)[self.posture_rows] @ dq_dv
            A = kin.A_G
            AtW, GtW = A.T * self.W_cm, G.T * self.W_q
            Q = AtW @ A + np.diag(self.W_qdot) + GtW @ G
            g = AtW @ H - GtW @ (e - G @ v)
            v = _solve_kkt(Q, g, Jc, Jc @ v - c)
            self.residual = float(np.abs(c).max())
            if self.residual < self.config.instantaneous_tolerance:
                break
        q = pin.integrate(model, q_pre, v * dt)
        kin.update(q)
        self.residual = float(
            max(
                np.abs(kin.p_W_com - target.p_W_com).max(),
                np.abs(P @ (kin.p_W_contacts - target.p_W_contacts).reshape(12)).max(),
            )
        )
        return self._finish(q, v)
