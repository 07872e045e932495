"""Whole-body kinematic quantities shared by the IK and the WBC, from Pinocchio (ROS-free).

Conventions (Pinocchio's, see :mod:`kuavo_description.model`): ``q`` (17) is
``[p_W_base, quat_WB (x, y, z, w), joints]``, ``v`` (16) is ``[v_B_base, ω_B, joint
rates]``. The centroidal momentum is ordered ``[m ṙ; h]`` (Pinocchio's ``Ag``), i.e. the
paper's H of Eq. (2) with its two blocks swapped; every module here uses this order.

Contact points: the four heel/toe points of ``kuavo.contact_frames`` (l_heel, l_toe,
r_heel, r_toe). Heel and toe of one foot lie on one rigid body, so their 6 velocity rows
are linearly dependent: the toe's velocity along the heel→toe axis relative to the heel is
always zero. :func:`independent_point_rows` keeps the 5 independent rows per foot (the
heel's 3 and the toe's 2 across the axis), so equality constraints on contact-point
velocities and accelerations have full row rank.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from kuavo_description.model import KuavoModel

FEET = ((0, 1), (2, 3))
"""(heel, toe) indices of each foot in the contact-point order."""

ROWS_PER_FOOT = 5


def independent_point_rows(p_W_contacts: np.ndarray) -> np.ndarray:
    """Selection P (10, 12) of the independent rows of stacked heel/toe vectors, per foot.

    For a foot with heel h and toe t, a = (p_t − p_h)/‖p_t − p_h‖ and n₁, n₂ ⊥ a:
    ``P_foot = [[I₃, 0], [0, n₁ᵀ], [0, n₂ᵀ]]`` acting on ``[ṗ_h; ṗ_t]``.
    """
    P = _POINT_ROWS_TEMPLATE.copy()
    for foot, (heel, toe) in enumerate(FEET):
        ax, ay, az = (p_W_contacts[toe] - p_W_contacts[heel]).tolist()
        norm = math.sqrt(ax * ax + ay * ay + az * az)
        ax, ay, az = ax / norm, ay / norm, az / norm
        lx, ly = -ay, ax  # lateral = e_z × axis (written out: np.cross costs ~10 µs a call)
        lnorm = math.sqrt(lx * lx + ly * ly)
        lx, ly = (lx / lnorm, ly / lnorm) if lnorm > 1e-6 else (0.0, 1.0)
        r0 = foot * ROWS_PER_FOOT
        c = 3 * toe
        P[r0 + 3, c : c + 3] = (lx, ly, 0.0)
        P[r0 + 4, c : c + 3] = (-az * ly, az * lx, ax * ly - ay * lx)  # axis × lateral
    return P


def _point_rows_template() -> np.ndarray:
    """The constant part of :func:`independent_point_rows`: each heel's identity block."""
    P = np.zeros((2 * ROWS_PER_FOOT, 12))
    for foot, (heel, _) in enumerate(FEET):
        P[foot * ROWS_PER_FOOT : foot * ROWS_PER_FOOT + 3, 3 * heel : 3 * heel + 3] = np.eye(3)
    return P


_POINT_ROWS_TEMPLATE = _point_rows_template()


def vee_skew(M: np.ndarray) -> np.ndarray:
    """(M)∨ of a skew-symmetric 3×3 matrix: [M₃₂, M₁₃, M₂₁]."""
    return np.array([M[2, 1], M[0, 2], M[1, 0]])


class WholeBodyKinematics:
    """Pinocchio model + one data object; :meth:`update` evaluates everything at (q, v).

    Attributes after :meth:`update`:
        A_G: centroidal momentum matrix (6, 16), rows [linear; angular], world-aligned at the CoM.
        p_W_com: CoM position (3,) [m].
        R_WB: torso (base_link) orientation (3, 3).
        p_W_contacts: heel/toe positions (4, 3) [m].
        J_W_contacts: their stacked linear Jacobians (12, 16), world-aligned.
    """

    def __init__(self, kuavo: KuavoModel) -> None:
        self.kuavo = kuavo
        self.model = kuavo.pin_model
        self.data = self.model.createData()
        self.mass = kuavo.total_mass
        self.contact_frame_ids = kuavo.contact_frame_ids
        self.nq, self.nv = self.model.nq, self.model.nv
        self.J_W_contacts = np.zeros((12, self.nv))
        self.p_W_contacts = np.zeros((4, 3))
        self.q: np.ndarray | None = None  # the configuration of the attributes

    def update(self, q: np.ndarray) -> None:
        """Kinematics, contact Jacobians and the centroidal map at configuration q (nothing
        to do if q is the configuration of the last update: the IK and the WBC of one loop
        share these objects, and both evaluate the measured and the IK's configuration)."""
        if self.q is not None and np.array_equal(q, self.q):
            return
        self.q = None  # until every attribute is at q
        model, data = self.model, self.data
        self.A_G = pin.computeCentroidalMap(model, data, q)
        self.p_W_com = data.com[0].copy()
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for i, fid in enumerate(self.contact_frame_ids):
            self.p_W_contacts[i] = data.oMf[fid].translation
            self.J_W_contacts[3 * i : 3 * i + 3] = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        self.R_WB = data.oMi[1].rotation.copy()
        self.q = np.array(q, dtype=float)

    def contact_drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """J̇ v of the four contact points (4, 3): their classical acceleration at zero q̈."""
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q, v, np.zeros(self.nv))
        return np.array(
            [
                pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
                for fid in self.contact_frame_ids
            ]
        )
