"""CasADi expressions of KUAVO's kinematics and centroidal momentum, built from the Pinocchio model tree.

The ``pin`` wheel has no ``pinocchio.casadi``, so this module walks the
Pinocchio model (joint placements, joint types and axes, link inertias) once and
builds the same quantities as CasADi SX expressions for the planner of Eq. (4)-(7):

* F_r(q): whole-body CoM r (Eq. 5b);
* F_ρ^i(q): the contact points ρ^i (Eq. 5c) and any other frame's position;
* H = A(q) q̇: centroidal momentum [h; m ṙ] about the CoM, world-aligned (Eq. 2, 5a);
* τ = ID(q, q̇, q̈, f): inverse dynamics (Eq. 1, M q̈ + b − Σ J_iᵀ f^i) with point forces
  at the contact points, by the recursive Newton-Euler algorithm, for the planner's
  torque limits.

Conventions are Pinocchio's: q = [p_W_base, quat_WB (x, y, z, w), joints] (the
quaternion is used as given: callers keep it unit-norm), v = [v_B, ω_B, joint
rates] with the base twist in the base frame. A test checks every function
against Pinocchio at 100 random states to 1e-9.

ROS-free.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from kuavo_description.model import KuavoModel, load_kuavo


class UnsupportedJoint(TypeError):
    """The model has a joint type the symbolic builder does not know."""


_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}


def _joint_axis(joint: pin.JointModel) -> np.ndarray:
    name = joint.shortname()
    if name in _AXES:
        return np.array(_AXES[name])
    if name == "JointModelRevoluteUnaligned":
        return np.asarray(joint.extract().axis, dtype=float)
    raise UnsupportedJoint(f"joint type {name} is not supported (free flyer + revolute joints only)")


def _skew(w: ca.SX) -> ca.SX:
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]),
        ca.horzcat(w[2], 0, -w[0]),
        ca.horzcat(-w[1], w[0], 0),
    )


def _axis_angle(axis: np.ndarray, angle: ca.SX) -> ca.SX:
    """Rodrigues: R = I + sin θ [a]× + (1 − cos θ) [a]×² for a unit axis a."""
    K = ca.DM(np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]))
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def quat_to_rotation(quat_xyzw: ca.SX) -> ca.SX:
    """Rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = quat_xyzw[0], quat_xyzw[1], quat_xyzw[2], quat_xyzw[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


@dataclass(frozen=True)
class SymbolicKinematics:
    """Expressions in the symbols ``q`` (nq) and ``v`` (nv), plus compiled CasADi functions.

    Attributes:
        q, v: the symbols.
        p_W_com: CoM expression (3,).
        p_W_frames: frame name -> position expression (3,).
        h_G: centroidal momentum [linear (3); angular about the CoM (3)], Pinocchio's order.
        A: the centroidal momentum matrix (6 × nv) with rows [linear; angular].
        com, frame_positions, momentum, cmm: ``ca.Function`` of the above.
    """

    q: ca.SX
    v: ca.SX
    p_W_com: ca.SX
    p_W_frames: dict[str, ca.SX]
    h_G: ca.SX
    A: ca.SX
    com: ca.Function
    frame_positions: ca.Function
    momentum: ca.Function
    cmm: ca.Function
    inverse_dynamics: ca.Function


def build_symbolic_kinematics(
    kuavo: KuavoModel | None = None, frames: tuple[str, ...] | None = None
) -> SymbolicKinematics:
    """Walk the Pinocchio model tree and build the CasADi expressions.

    Args:
        kuavo: the model (default: :func:`load_kuavo`).
        frames: frames whose positions to expose (default: the four contact points).
    """
    kuavo = kuavo or load_kuavo()
    model = kuavo.pin_model
    frames = frames or kuavo.contact_frames
    q = ca.SX.sym("q", model.nq)
    v = ca.SX.sym("v", model.nv)

    R = [None] * model.njoints  # world rotation of each joint frame
    p = [None] * model.njoints  # world position of each joint frame origin
    w = [None] * model.njoints  # world angular velocity
    vel = [None] * model.njoints  # world linear velocity of the joint frame origin
    for i in range(1, model.njoints):
        joint = model.joints[i]
        parent = model.parents[i]
        M = model.jointPlacements[i]
        if joint.shortname() == "JointModelFreeFlyer":
            if parent != 0:
                raise UnsupportedJoint("a free flyer must be the root joint")
            iq, iv = joint.idx_q, joint.idx_v
            R_base = quat_to_rotation(q[iq + 3 : iq + 7])
            R[i] = ca.DM(M.rotation) @ R_base
            p[i] = ca.DM(M.translation) + ca.DM(M.rotation) @ q[iq : iq + 3]
            w[i] = R[i] @ v[iv + 3 : iv + 6]
            vel[i] = R[i] @ v[iv : iv + 3]
            continue
        axis = _joint_axis(joint)
        angle = q[joint.idx_q]
        R_parent_joint = ca.DM(M.rotation)
        R[i] = R[parent] @ R_parent_joint @ _axis_angle(axis, angle)
        p[i] = p[parent] + R[parent] @ ca.DM(M.translation)
        axis_W = R[parent] @ R_parent_joint @ ca.DM(axis)
        w[i] = w[parent] + axis_W * v[joint.idx_v]
        vel[i] = vel[parent] + ca.cross(w[parent], p[i] - p[parent])

    total_mass = sum(model.inertias[i].mass for i in range(1, model.njoints))
    c = [None] * model.njoints  # world CoM of each body
    p_W_com = ca.SX.zeros(3)
    for i in range(1, model.njoints):
        c[i] = p[i] + R[i] @ ca.DM(model.inertias[i].lever)
        p_W_com += model.inertias[i].mass * c[i]
    p_W_com /= total_mass

    linear = ca.SX.zeros(3)
    angular = ca.SX.zeros(3)
    for i in range(1, model.njoints):
        inertia = model.inertias[i]
        v_c = vel[i] + ca.cross(w[i], c[i] - p[i])
        linear += inertia.mass * v_c
        angular += R[i] @ ca.DM(inertia.inertia) @ R[i].T @ w[i] + inertia.mass * ca.cross(c[i] - p_W_com, v_c)
    h_G = ca.vertcat(linear, angular)

    p_W_frames = {}
    for name in frames:
        if not model.existFrame(name):
            raise KeyError(f"frame {name!r} not in the model; frames: {[f.name for f in model.frames]}")
        frame = model.frames[model.getFrameId(name)]
        j = frame.parentJoint
        p_W_frames[name] = p[j] + R[j] @ ca.DM(frame.placement.translation)
    A = ca.jacobian(h_G, v)
    a = ca.SX.sym("a", model.nv)
    f_ext = ca.SX.sym("f", 3, len(frames))
    tau = _recursive_newton_euler(model, frames, a, f_ext, q, v, R, p, w, vel, c)
    return SymbolicKinematics(
        q=q,
        v=v,
        p_W_com=p_W_com,
        p_W_frames=p_W_frames,
        h_G=h_G,
        A=A,
        com=ca.Function("com", [q], [p_W_com], ["q"], ["p_W_com"]),
        frame_positions=ca.Function(
            "frame_positions", [q], [ca.horzcat(*p_W_frames.values()).T], ["q"], ["p_W_frames"]
        ),
        momentum=ca.Function("momentum", [q, v], [h_G], ["q", "v"], ["h_G"]),
        cmm=ca.Function("cmm", [q], [A], ["q"], ["A"]),
        inverse_dynamics=ca.Function("inverse_dynamics", [q, v, a, f_ext], [tau], ["q", "v", "a", "f"], ["tau"]),
    )


def _recursive_newton_euler(model, frames, a, f_ext, q, v, R, p, w, vel, c) -> ca.SX:
    """RNEA in world-aligned vectors: forward pass for accelerations, backward pass for wrenches.

    Per body i (joint frame origin p_i, CoM c_i, e_i = c_i − p_i, s_i the world joint axis):

        α_i = α_λ + ω_λ × s_i q̇_i + s_i q̈_i,
        a_i = a_λ + α_λ × (p_i − p_λ) + ω_λ × (ω_λ × (p_i − p_λ)),
        F_i = m_i (a_i + α_i × e_i + ω_i × (ω_i × e_i) − g) − Σ f_ext,
        n_i = I_i α_i + ω_i × I_i ω_i + e_i × F_i − Σ (ρ − p_i) × f_ext   (about p_i),

    children's (F, n) added to the parent about its origin; τ_i = s_iᵀ n_i (+ armature q̈_i).
    The free flyer's a holds the derivative of the base-frame twist, so its origin
    acceleration is R_B (v̇_B + ω_B × v_B).
    """
    n = model.njoints
    gravity = ca.DM(model.gravity.linear)
    alpha, acc, axis_W = [None] * n, [None] * n, [None] * n
    for i in range(1, n):
        joint, parent = model.joints[i], model.parents[i]
        iv = joint.idx_v
        if joint.shortname() == "JointModelFreeFlyer":
            v_lin, v_ang = v[iv : iv + 3], v[iv + 3 : iv + 6]
            alpha[i] = R[i] @ a[iv + 3 : iv + 6]
            acc[i] = R[i] @ (a[iv : iv + 3] + ca.cross(v_ang, v_lin))
            continue
        axis_W[i] = R[parent] @ ca.DM(model.jointPlacements[i].rotation) @ ca.DM(_joint_axis(joint))
        d = p[i] - p[parent]
        alpha[i] = alpha[parent] + ca.cross(w[parent], axis_W[i]) * v[iv] + axis_W[i] * a[iv]
        acc[i] = acc[parent] + ca.cross(alpha[parent], d) + ca.cross(w[parent], ca.cross(w[parent], d))

    force, moment = [None] * n, [None] * n
    for i in range(1, n):
        inertia = model.inertias[i]
        e = c[i] - p[i]
        a_com = acc[i] + ca.cross(alpha[i], e) + ca.cross(w[i], ca.cross(w[i], e))
        I_W = R[i] @ ca.DM(inertia.inertia) @ R[i].T
        force[i] = inertia.mass * (a_com - gravity)
        moment[i] = I_W @ alpha[i] + ca.cross(w[i], I_W @ w[i]) + ca.cross(e, force[i])
    for k, name in enumerate(frames):
        frame = model.frames[model.getFrameId(name)]
        j = frame.parentJoint
        point = p[j] + R[j] @ ca.DM(frame.placement.translation)
        force[j] -= f_ext[:, k]
        moment[j] -= ca.cross(point - p[j], f_ext[:, k])

    tau = ca.SX.zeros(model.nv)
    for i in range(n - 1, 0, -1):
        joint, parent = model.joints[i], model.parents[i]
        iv = joint.idx_v
        if joint.shortname() == "JointModelFreeFlyer":
            tau[iv : iv + 3] = R[i].T @ force[i]
            tau[iv + 3 : iv + 6] = R[i].T @ moment[i]
        else:
            tau[iv] = ca.dot(axis_W[i], moment[i])
        if parent > 0:
            force[parent] += force[i]
            moment[parent] += moment[i] + ca.cross(p[i] - p[parent], force[i])
    return tau + ca.DM(np.asarray(model.armature)) * a
