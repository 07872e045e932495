"""Joint torques a planned jump needs: Pinocchio inverse dynamics with the planned contact forces.

ROS-free. This is the "within the hardware capabilities" check of Sec. III-A:
the planner's NLP (Eq. 7) bounds the torques with a linear model of the same
quantity (see :mod:`cdm_planner.kinodynamic`), and this module recomputes them
exactly, with Pinocchio, on the solution:

    τ_k = M(q_k) a_k + b(q_k, v_k) − Σ_i J_i(q_k)ᵀ f^i_k,     a_k = (v_{k+1} − v_k) / Δt,

with J_i the world-aligned linear Jacobian of contact point i and a_N = 0 (the
plan ends at rest). The six floating-base rows of τ are the wrench the plan's
centroidal dynamics leave unexplained on the whole body (zero for an exact plan;
here O(Δt) from the explicit-Euler integration); the ten joint rows are the
motor torques, compared with Table I's peak torques.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from kuavo_description.model import KuavoModel


@dataclass(frozen=True)
class TorqueReport:
    """Inverse-dynamics torques of a trajectory.

    Attributes:
        tau: joint torques (N+1, 10) [N·m], columns in ``joint_names`` order.
        base_wrench: floating-base rows of τ (N+1, 6) [N, N·m] (base frame): what the plan leaves unexplained.
        joint_names: the ten joints.
        torque_limits: Table I peak torques (10,) [N·m].
    """

    tau: np.ndarray
    base_wrench: np.ndarray
    joint_names: tuple[str, ...]
    torque_limits: np.ndarray

    @property
    def peak_ratio(self) -> np.ndarray:
        """max_k |τ_j| / τ_max,j per joint (≤ 1: within Table I)."""
        return np.abs(self.tau).max(axis=0) / self.torque_limits

    def summary(self) -> dict[str, float]:
        """Peak ratio by joint name (for the library index and diagnostics)."""
        return {name: round(float(r), 4) for name, r in zip(self.joint_names, self.peak_ratio, strict=True)}


def inverse_dynamics_torques(kuavo: KuavoModel, q: np.ndarray, v: np.ndarray, f: np.ndarray, dt: float) -> TorqueReport:
    """τ of every knot of a plan (the formula in the module docstring).

    Args:
        kuavo: the model.
        q: configurations (N+1, nq) in Pinocchio's convention.
        v: velocities (N+1, nv).
        f: world-frame forces at the contact points (N+1, 4, 3) [N], ordered as ``kuavo.contact_frames``.
        dt: knot spacing [s].
    """
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    n = q.shape[0]
    a = np.zeros_like(v)
    a[:-1] = np.diff(v, axis=0) / dt
    tau = np.empty((n, model.nv))
    for k in range(n):
        tau_k = pin.rnea(model, data, q[k], v[k], a[k]).copy()
        pin.computeJointJacobians(model, data, q[k])
        pin.updateFramePlacements(model, data)
        for i, frame_id in enumerate(kuavo.contact_frame_ids):
            J = pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
            tau_k -= J.T @ f[k, i]
        tau[k] = tau_k
    return TorqueReport(
        tau=tau[:, kuavo.pin_v_index],
        base_wrench=tau[:, :6],
        joint_names=tuple(kuavo.joint_names),
        torque_limits=np.asarray(kuavo.torque_limits, dtype=float),
    )
