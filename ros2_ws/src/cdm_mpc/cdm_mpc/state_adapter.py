"""The MPC's initial state x_0 from the estimated base state and the joint encoders.

ROS-free. With q = (p_W_base, quat_WB, joints) and q̇ = (v_B, ω_B, joint rates) from the
state estimator and the encoders, Pinocchio gives

* r = com(q), m ṙ and h = the centroidal momentum A(q) q̇ (Eq. 2);
* ρ^i = the four contact points by forward kinematics;
* L_0 = log(R_WB), the torso orientation as a rotation vector. L is the integral of the
  average angular velocity (Eq. 14), defined up to a constant; the MPC's reference starts
  at L = 0 with a level torso (``cdm_mpc.reference``), so the torso's rotation vector is
  the consistent anchor.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from cdm_mpc.problem import MpcInputError, MpcState
from kuavo_description.model import KuavoModel


class StateAdapter:
    """Holds the Pinocchio data; :meth:`state` maps one estimate to :class:`MpcState`."""

    def __init__(self, kuavo: KuavoModel) -> None:
        self.kuavo = kuavo
        self.data = kuavo.create_pin_data()

    def state(self, q: np.ndarray, v: np.ndarray) -> MpcState:
        """x_0 from a Pinocchio configuration (nq) and velocity (nv).

        Raises:
            MpcInputError: wrong sizes, non-finite values or a non-unit quaternion.
        """
        model = self.kuavo.pin_model
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        if q.shape != (model.nq,) or v.shape != (model.nv,):
            raise MpcInputError(f"q has {q.size} values and v {v.size}; expected {model.nq} and {model.nv}")
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            raise MpcInputError("non-finite configuration or velocity")
        if abs(np.linalg.norm(q[3:7]) - 1.0) > 1e-6:
            raise MpcInputError(f"base quaternion norm {np.linalg.norm(q[3:7]):.6f}, expected 1")
        hg = pin.computeCentroidalMomentum(model, self.data, q, v)
        r = self.data.com[0].copy()
        pin.framesForwardKinematics(model, self.data, q)
        rho = np.array([self.data.oMf[i].translation for i in self.kuavo.contact_frame_ids])
        R_WB = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        return MpcState(
            r=r,
            rd=hg.linear / self.kuavo.total_mass,
            h=hg.angular.copy(),
            L=pin.log3(R_WB),
            rho=rho,
        )
