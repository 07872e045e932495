"""Centroidal composite rigid-body inertia (CCRBI) and its leg-length model.

ROS-free. Implements the decomposition of paper Eq. (9) with Pinocchio and the
approximation of Eq. (11)-(13); the MPC package builds on these functions.

All inertias here are rotational 3×3 parts about the whole-body CoM r, with axes
parallel to the world frame (the centroidal frame of Orin et al.).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class CcrbiDecomposition:
    """Eq. (9): ^ω̄I_h(q) = ^ω̄I_h^f + ^ω̄I_h^a(q).

    Attributes:
        p_W_com: whole-body CoM r [m].
        I_total: rotational CCRBI about r [kg·m²].
        I_floating: the base link's share (floating-base part ^ω̄I_h^f).
        I_actuated: the leg links' share (actuated part ^ω̄I_h^a(q)).
    """

    p_W_com: np.ndarray
    I_total: np.ndarray
    I_floating: np.ndarray
    I_actuated: np.ndarray


def body_rotational_inertia_about(inertia_W: pin.Inertia, p_W_point: np.ndarray) -> np.ndarray:
    """Rotational inertia of one body about a point: I_c + m(‖d‖²E − d dᵀ), d = c − p."""
    d = inertia_W.lever - p_W_point
    return inertia_W.inertia + inertia_W.mass * (d @ d * np.eye(3) - np.outer(d, d))


def ccrbi_decomposition(model: pin.Model, data: pin.Data, q: np.ndarray) -> CcrbiDecomposition:
    """Eq. (9): split the rotational CCRBI at q into floating-base and actuated parts.

    Each link's spatial inertia I_i is moved to the whole-body CoM (the X_hᵀ I_i X_h
    projection of Eq. 9); the body attached to the free-flyer joint (i = 1,
    ``base_link``: torso with the arms lumped in) forms ^ω̄I_h^f, the leg links
    form ^ω̄I_h^a(q).
    """
    pin.forwardKinematics(model, data, q)
    p_W_com = pin.centerOfMass(model, data, q, False).copy()
    I_floating = np.zeros((3, 3))
    I_actuated = np.zeros((3, 3))
    for joint_id in range(1, model.njoints):
        inertia_W = data.oMi[joint_id].act(model.inertias[joint_id])
        contribution = body_rotational_inertia_about(inertia_W, p_W_com)
        if model.parents[joint_id] == 0:
            I_floating += contribution
        else:
            I_actuated += contribution
    return CcrbiDecomposition(p_W_com, I_floating + I_actuated, I_floating, I_actuated)


def leg_frame_rotation(xi: np.ndarray) -> np.ndarray:
    """R_CL: rotation from the leg frame L to the centroidal frame C for Eq. (12).

    The leg frame's z axis is ξ/‖ξ‖ (Eq. 11, ξ = r − ρ, pointing from the
    contact to the CoM). θ are X-Y Euler angles (roll θx about x, then pitch θy
    about the new y; no yaw, a vector fixes only two angles):
    R_CL = R_x(θx) R_y(θy) with R_CL e_z = ξ/‖ξ‖. The paper's R(θ) is R_CLᵀ.
    """
    theta = leg_angles(xi)
    return _rot_x(theta[0]) @ _rot_y(theta[1])


def leg_angles(xi: np.ndarray) -> np.ndarray:
    """θ = (θx, θy, 0) of ξ (see :func:`leg_frame_rotation`) [rad]."""
    xi = np.asarray(xi, dtype=float)
    n = np.linalg.norm(xi)
    if not np.isfinite(n) or n <= 0.0:
        raise ValueError(f"leg length vector must be finite and non-zero, got {xi}")
    u = xi / n
    # R_x(a) R_y(b) e_z = (sin b, −sin a cos b, cos a cos b)
    theta_y = np.arcsin(np.clip(u[0], -1.0, 1.0))
    theta_x = np.arctan2(-u[1], u[2])
    return np.array([theta_x, theta_y, 0.0])


def leg_length_inertia(k_xi: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """Eq. (12)-(13): the actuated CCRBI approximated from the leg length vector.

    ^ω̄I_h^a ≈ R_CL Ī_ξ R_CLᵀ,  Ī_ξ = diag(k_ξ1‖ξ‖², k_ξ2‖ξ‖², k_ξ3)
    (R_CL = R(θ)ᵀ in the paper's notation).
    """
    k_xi = np.asarray(k_xi, dtype=float)
    xi = np.asarray(xi, dtype=float)
    n2 = float(xi @ xi)
    I_leg = np.diag([k_xi[0] * n2, k_xi[1] * n2, k_xi[2]])
    R_CL = leg_frame_rotation(xi)
    return R_CL @ I_leg @ R_CL.T


def _rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
