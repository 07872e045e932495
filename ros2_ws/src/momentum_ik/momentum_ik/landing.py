"""Landing heuristic controller, Eq. (22) (ROS-free).

In flight the CoM cannot be steered, so the feet are: per contact point i, with the leg
vector of Eq. (11), ξ = r − ρ, and the landing direction θ = −ξ/‖ξ‖ (the unit vector from
the CoM to the contact point, the direction Eq. (22)'s last line places the foot along)::

    ξ^des = ξ^mpc + k_p^ξ (ξ^mpc − ξ^est) + k_d^ξ (ξ̇^mpc − ξ̇^est)
    θ^des = θ^mpc + k_p^θ (θ^mpc − θ^est) + k_d^θ (θ̇^mpc − θ̇^est)          (22)
    ρ^des = r^est + ‖ξ^des‖ θ^des / ‖θ^des‖

with θ̇ = −(I − θθᵀ) ξ̇ / ‖ξ‖. The caller chooses ξ^mpc and ξ̇^est
(:class:`~momentum_ik.config.LandingGains` ``leg_vector``, ``foot_rate``): by default ξ^mpc is
the MPC's leg vector at the foot's planned touchdown, and ξ̇^est = ṙ^est − ρ̇^mpc, so the
derivative terms act on the CoM-velocity error, not on the feet's own motion. Our addition:
the feedback's correction is bounded, the
direction θ^des/‖θ^des‖ to within ``max_direction_correction`` of θ^mpc and the length
‖ξ^des‖ to within ``max_length_correction`` of ‖ξ^mpc‖ (:class:`~momentum_ik.config.LandingGains`
says why). The paper names θ an Euler-angle vector in Eq. (11)'s text but
uses it as a direction in Eq. (22); the direction reading is the one that makes ρ^des a
point. The law does not define ρ̇^des; we feed forward ṙ^est − ξ̇^mpc (the foot moves with
the CoM plus the planned leg motion), and Eq. (20) corrects the remaining position error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from momentum_ik.config import LandingGains


@dataclass(frozen=True)
class LandingTargets:
    """ρ^des and ρ̇^des of the four contact points, world frame, (4, 3) each."""

    p_W_contacts: np.ndarray
    v_W_contacts: np.ndarray


def leg_direction(xi: np.ndarray, xi_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """θ = −ξ/‖ξ‖ and θ̇ for rows of leg vectors ξ (…, 3)."""
    norm = np.linalg.norm(xi, axis=-1, keepdims=True)
    theta = -xi / norm
    theta_dot = -(xi_dot - theta * np.sum(theta * xi_dot, axis=-1, keepdims=True)) / norm
    return theta, theta_dot


_SHAPES = [(3,), (3,), (4, 3), (4, 3)] * 2


class LandingController:
    """Eq. (22) with per-axis gains (Table II: the same value on x, y, z)."""

    def __init__(self, gains: LandingGains | None = None) -> None:
        g = gains or LandingGains()
        self.gains = g
        self.kp_xi = np.full(3, g.kp_xi)
        self.kd_xi = np.full(3, g.kd_xi)
        self.kp_theta = np.full(3, g.kp_theta)
        self.kd_theta = np.full(3, g.kd_theta)

    def targets(
        self,
        p_W_com_est: np.ndarray,
        v_W_com_est: np.ndarray,
        p_W_contacts_est: np.ndarray,
        v_W_contacts_est: np.ndarray,
        p_W_com_mpc: np.ndarray,
        v_W_com_mpc: np.ndarray,
        p_W_contacts_mpc: np.ndarray,
        v_W_contacts_mpc: np.ndarray,
    ) -> LandingTargets:
        """ρ^des, ρ̇^des from the estimated and the MPC's CoM and contact points (Eq. 22).

        Shapes: CoM (3,), contact points (4, 3); positions [m], velocities [m/s].
        """
        arrays = [
            np.asarray(a, dtype=float)
            for a in (p_W_com_est, v_W_com_est, p_W_contacts_est, v_W_contacts_est,
                      p_W_com_mpc, v_W_com_mpc, p_W_contacts_mpc, v_W_contacts_mpc)
        ]  # fmt: skip
        if [a.shape for a in arrays] != _SHAPES:
            raise ValueError(f"landing inputs must have shapes {_SHAPES}, got {[a.shape for a in arrays]}")
        r_est, rd_est, rho_est, rhod_est, r_mpc, rd_mpc, rho_mpc, rhod_mpc = arrays
        # Eq. (11) for the estimate (rows 0–3) and the plan (rows 4–7) at once.
        xi = np.concatenate([r_est - rho_est, r_mpc - rho_mpc])
        xid = np.concatenate([rd_est - rhod_est, rd_mpc - rhod_mpc])
        if not (np.isfinite(xi).all() and np.isfinite(xid).all() and np.isfinite(r_est).all()):
            raise ValueError("landing inputs must be finite")
        if np.einsum("ij,ij->i", xi, xi).min() < 1e-6:
            raise ValueError("leg vector shorter than 1 mm: CoM on a contact point")
        theta, thetad = leg_direction(xi, xid)
        xi_est, xi_mpc, xid_est, xid_mpc = xi[:4], xi[4:], xid[:4], xid[4:]
        theta_est, theta_mpc, thetad_est, thetad_mpc = theta[:4], theta[4:], thetad[:4], thetad[4:]
        xi_des = xi_mpc + self.kp_xi * (xi_mpc - xi_est) + self.kd_xi * (xid_mpc - xid_est)
        theta_des = theta_mpc + self.kp_theta * (theta_mpc - theta_est) + self.kd_theta * (thetad_mpc - thetad_est)
        length = np.linalg.norm(xi_des, axis=1, keepdims=True)
        direction = theta_des / np.linalg.norm(theta_des, axis=1, keepdims=True)
        g = self.gains
        if g.max_direction_correction > 0:
            turn = direction - theta_mpc
            size = np.linalg.norm(turn, axis=1, keepdims=True)
            turn *= np.minimum(1.0, g.max_direction_correction / np.maximum(size, 1e-12))
            direction = theta_mpc + turn
            direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        if g.max_length_correction > 0:
            nominal = np.linalg.norm(xi_mpc, axis=1, keepdims=True)
            length = np.clip(length, nominal - g.max_length_correction, nominal + g.max_length_correction)
        rho_des = r_est + length * direction
        return LandingTargets(p_W_contacts=rho_des, v_W_contacts=rd_est - xid_mpc)


def ground_speed_matching(
    p_W_contacts: np.ndarray, v_W_contacts: np.ndarray, v_W_com: np.ndarray, time_to_touchdown: np.ndarray, T: float
) -> tuple[np.ndarray, np.ndarray]:
    """Swing-foot targets (4, 3) shifted so each foot meets the floor with no horizontal speed
    (:class:`~momentum_ik.config.LandingGains` ``retraction_time`` T > 0 [s]).

    With Δt the time to the point's planned touchdown (NaN: none planned, left as is), the
    horizontal target moves ahead by ṙ T (1 − e^(−Δt/T)) and its rate by −ṙ e^(−Δt/T); past
    the touchdown (Δt ≤ 0) by ṙ Δt and −ṙ. For a target that flies with the CoM (rate ṙ) the
    foot's rate falls to 0 at Δt = 0, and the shift is continuous with its time derivative.
    """
    p, v = np.array(p_W_contacts, dtype=float), np.array(v_W_contacts, dtype=float)
    dt = np.asarray(time_to_touchdown, dtype=float)
    planned = np.isfinite(dt)
    dt = np.where(planned, dt, 0.0)
    decay = np.exp(-np.maximum(dt, 0.0) / T)
    shift = np.where(dt > 0.0, T * (1.0 - decay), dt)
    v_xy = np.asarray(v_W_com, dtype=float)[:2]
    p[planned, :2] += shift[planned, None] * v_xy
    v[planned, :2] -= decay[planned, None] * v_xy
    return p, v
