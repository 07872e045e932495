"""Independent checks of a planned jump against Eq. (5)-(6), the limits and its targets.

ROS-free. Kinematics are recomputed with Pinocchio (not the planner's CasADi
expressions), torques with Pinocchio's RNEA (:mod:`cdm_planner.joint_torques`),
so a wrong symbolic model or a wrong NLP shows up here. The library
generator stores the result in ``index.yaml``; the tests assert bounds on it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pinocchio as pin

from cdm_planner.joint_torques import inverse_dynamics_torques
from cdm_planner.kinodynamic import GRAVITY, PlannerConfig, Trajectory, pyramid_edges, quat_mul_xyzw
from kuavo_description.model import KuavoModel


@dataclass(frozen=True)
class Verification:
    """Worst violations over the knots (0 or negative: satisfied), SI units.

    Attributes:
        linear_dynamics: max |m r̈ − Σ f − m g| (6b) [N].
        angular_dynamics: max |ḣ − Σ (ρ − r) × f| (6a) [N·m].
        integration: max residual of ṙ_{k+1} = ṙ_k + r̈ Δt and h_{k+1} = h_k + ḣ Δt.
        configuration: max residual of the configuration update q_{k+1} = q_k ⊕ q̇ Δt with the
            planner's ``position_integration`` (joints [rad], base position [m], quaternion).
        momentum: max |A(q) q̇ − [m ṙ; h]| with Pinocchio's A (5a).
        com: max |com(q) − r| with Pinocchio (5b) [m].
        contact_points: max |p_frame(q) − ρ| with Pinocchio (5c) [m].
        stance_slip: max motion of a stance point between stance knots, and its height (5d) [m].
        flight_force: max |f| where no force may act (flight, the takeoff knot) [N].
        pyramid: max |f − Σ_j β^j v^j| (6c) [N].
        friction: max (|f_x| + |f_y| − μ f_z) (inside the pyramid ≤ 0) [N].
        beta_negative: max (−β) (6d) [N].
        force_limit: max |f| − f_max (6e) [N].
        xi_margin: ξ_min − min ‖r − ρ‖ (5e) [m].
        joint_limit: worst violation of the joint range less the spec's ``joint_margin`` [rad].
        torque_ratio: max |τ| / τ_max over joints and knots (Pinocchio inverse dynamics).
        quaternion_norm: max | ‖quat‖ − 1 |.
        tilt: the torso's largest tilt from vertical, acos R_zz with Pinocchio's rotation [deg]
            (bounded by :attr:`JumpSpec.max_tilt_deg` where the jump sets one).
        takeoff_velocity_error: |ṙ_x(takeoff) − target| [m/s].
        apex_rise_error: |apex rise − target| [m] (0 when the jump has no apex target).
    """

    linear_dynamics: float
    angular_dynamics: float
    integration: float
    configuration: float
    momentum: float
    com: float
    contact_points: float
    stance_slip: float
    flight_force: float
    pyramid: float
    friction: float
    beta_negative: float
    force_limit: float
    xi_margin: float
    joint_limit: float
    torque_ratio: float
    quaternion_norm: float
    tilt: float
    takeoff_velocity_error: float
    apex_rise_error: float

    def as_dict(self) -> dict[str, float]:
        return {k: float(f"{v:.3g}") for k, v in asdict(self).items()}


def verify(trajectory: Trajectory, kuavo: KuavoModel, config: PlannerConfig) -> Verification:
    """Check ``trajectory`` (in the jump frame) against every constraint of the planner."""
    tr, spec = trajectory, trajectory.spec
    m, dt, S = kuavo.total_mass, spec.dt, tr.stance
    gravity = np.array([0.0, 0.0, -GRAVITY])
    moment = np.cross(tr.rho - tr.r[:, None, :], tr.f).sum(axis=1)
    integration = max(
        np.abs(tr.rd[1:] - tr.rd[:-1] - tr.rdd[:-1] * dt).max(),
        np.abs(tr.h[1:] - tr.h[:-1] - tr.hd[:-1] * dt).max(),
    )

    configuration = _configuration_residual(tr, kuavo, config.position_integration, dt)

    model, data = kuavo.pin_model, kuavo.create_pin_data()
    momentum = com = points = 0.0
    for k in range(len(tr.t)):
        hg = pin.computeCentroidalMomentum(model, data, tr.q[k], tr.v[k])
        momentum = max(momentum, np.abs(hg.linear - m * tr.rd[k]).max(), np.abs(hg.angular - tr.h[k]).max())
        com = max(com, np.abs(data.com[0] - tr.r[k]).max())
        pin.framesForwardKinematics(model, data, tr.q[k])
        rho = np.array([data.oMf[i].translation for i in kuavo.contact_frame_ids])
        points = max(points, np.abs(rho - tr.rho[k]).max())

    both = S[1:] & S[:-1]
    slip = np.abs(tr.rho[1:][both] - tr.rho[:-1][both]).max(initial=0.0)
    slip = max(slip, np.abs(tr.rho[S][..., 2]).max(initial=0.0))
    norms = np.linalg.norm(tr.f, axis=2)
    edges = pyramid_edges(config.friction)
    pyramid = np.abs(tr.f - np.einsum("ij,kpj->kpi", edges, tr.beta)).max()
    friction = (np.abs(tr.f[..., 0]) + np.abs(tr.f[..., 1]) - config.friction * tr.f[..., 2]).max()
    xi = np.linalg.norm(tr.r[:, None, :] - tr.rho, axis=2)
    joints = tr.q[:, kuavo.pin_q_index]
    lower, upper = kuavo.position_lower + tr.spec.joint_margin, kuavo.position_upper - tr.spec.joint_margin
    joint_limit = max((lower - joints).max(), (joints - upper).max())
    torques = inverse_dynamics_torques(kuavo, tr.q, tr.v, tr.f, dt)

    k = spec.takeoff_knot
    apex_error = 0.0
    if spec.apex_rise is not None:
        apex = tr.r[k, 2] - tr.r[0, 2] + tr.rd[k, 2] ** 2 / (2 * GRAVITY)
        apex_error = abs(apex - spec.apex_rise)
    return Verification(
        linear_dynamics=float(np.abs(m * tr.rdd - tr.f.sum(axis=1) - m * gravity).max()),
        angular_dynamics=float(np.abs(tr.hd - moment).max()),
        integration=float(integration),
        configuration=float(configuration),
        momentum=float(momentum),
        com=float(com),
        contact_points=float(points),
        stance_slip=float(slip),
        flight_force=float(norms[~spec.pushing()].max(initial=0.0)),
        pyramid=float(pyramid),
        friction=float(friction),
        beta_negative=float((-tr.beta).max()),
        force_limit=float(norms.max() - config.f_max),
        xi_margin=float(config.xi_min - xi.min()),
        joint_limit=float(joint_limit),
        torque_ratio=float(torques.peak_ratio.max()),
        quaternion_norm=float(np.abs(np.linalg.norm(tr.q[:, 3:7], axis=1) - 1.0).max()),
        tilt=float(np.degrees(np.arccos(np.clip(_rotations(tr.q)[:, 2, 2], -1.0, 1.0))).max()),
        takeoff_velocity_error=float(abs(tr.rd[k, 0] - spec.takeoff_velocity_x)),
        apex_rise_error=float(apex_error),
    )


def _configuration_residual(tr: Trajectory, kuavo: KuavoModel, scheme: str, dt: float) -> float:
    """The planner's configuration update, evaluated with numpy on the solution."""
    q, v = tr.q, tr.v
    R = _rotations(q)
    v_W = np.einsum("kij,kj->ki", R, v[:, 0:3])
    omega, rates = v[:, 3:6], v[:, kuavo.pin_v_index]
    if scheme == "trapezoidal":
        v_W, omega, rates = (0.5 * (x[:-1] + x[1:]) for x in (v_W, omega, rates))
    else:
        v_W, omega, rates = v_W[:-1], omega[:-1], rates[:-1]
    joints = kuavo.pin_q_index
    worst = max(
        np.abs(q[1:, joints] - q[:-1, joints] - rates * dt).max(),
        np.abs(q[1:, 0:3] - q[:-1, 0:3] - v_W * dt).max(),
    )
    step = np.concatenate([0.5 * omega * dt, np.ones((len(omega), 1))], axis=1)
    nxt = quat_mul_xyzw(q[:-1, 3:7], step)
    nxt /= np.linalg.norm(nxt, axis=1, keepdims=True)
    return float(max(worst, np.abs(q[1:, 3:7] - nxt).max()))


def _rotations(q: np.ndarray) -> np.ndarray:
    """R_WB per knot from the (x, y, z, w) quaternions, with Pinocchio."""
    return np.array([pin.Quaternion(qk[6], *qk[3:6]).toRotationMatrix() for qk in q])
