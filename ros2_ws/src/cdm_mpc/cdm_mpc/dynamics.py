"""Discrete centroidal dynamics and least-squares cost terms of the MPC (module :mod:`cdm_mpc.problem`).

ROS-free. Written once over an array library (NumPy or CasADi), so the IPOPT
reference, the fast solver and the tests evaluate the very same expressions.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from cdm_mpc.inertia_model import CentroidalInertiaModel
from cdm_mpc.problem import GRAVITY, NU, NX, MpcConfig
from cdm_planner.kinodynamic import pyramid_edges
from kuavo_description.model import KuavoModel


class CentroidalDynamics:
    """x_{k+1} = F(x_k, u_k) and the residual vectors whose squared norms make the cost."""

    def __init__(self, config: MpcConfig, kuavo: KuavoModel) -> None:
        self.config = config
        self.mass = kuavo.total_mass
        self.edges = pyramid_edges(config.friction)  # (3, 4) unit edges v^{ij}
        self.inertia = CentroidalInertiaModel(kuavo, config.inertia)
        x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
        self.step_function = ca.Function("F", [x, u], [self._step(x, u)], ["x", "u"], ["x_next"])
        self._rollouts: dict[int, ca.Function] = {}

    # -- building blocks (symbolic) ----------------------------------------------------
    def forces(self, u) -> list:
        """f^i = Σ_j β^{ij} v^{ij} (6c), one 3-vector per contact point."""
        E = ca.DM(self.edges)
        return [E @ u[4 * i : 4 * i + 4] for i in range(4)]

    def com_acceleration(self, u):
        """(6b): r̈ = Σ f / m + g."""
        return sum(self.forces(u)) / self.mass + ca.DM([0.0, 0.0, -GRAVITY])

    def momentum_rate(self, x, u):
        """(6a): ḣ = Σ (ρ^i − r) × f^i."""
        r = x[0:3]
        return sum(ca.cross(x[12 + 3 * i : 15 + 3 * i] - r, f) for i, f in enumerate(self.forces(u)))

    def leg_length(self, x):
        """ξ = r − ρ̄ (Eq. 11), ρ̄ the centroid of the four points."""
        rho_bar = sum(x[12 + 3 * i : 15 + 3 * i] for i in range(4)) / 4
        return x[0:3] - rho_bar

    def _step(self, x, u):
        dt = self.config.dt
        r, rd, h, L, rho = x[0:3], x[3:6], x[6:9], x[9:12], x[12:24]
        inertia = self.inertia.inertia_symbolic(self.leg_length(x))
        return ca.vertcat(
            r + rd * dt,
            rd + self.com_acceleration(u) * dt,
            h + self.momentum_rate(x, u) * dt,
            L + ca.solve(inertia, h) * dt,  # Eq. (15)
            rho + u[16:28],
        )

    def stage_residual(self, x, u, r_ref, rd_ref, h_ref, rho_ref, ground_mask):
        """Residual e_k with stage cost ‖e_k‖² (module :mod:`cdm_mpc.problem`); ground_mask (4,) ∈ {0, 1}."""
        c = self.config
        forces = self.forces(u)
        parts = [math.sqrt(c.w_force) * f for f in forces]
        parts += [math.sqrt(c.w_acc) * self.com_acceleration(u), math.sqrt(c.w_hdot) * self.momentum_rate(x, u)]
        parts += [math.sqrt(c.w_beta) * u[0:16], math.sqrt(c.w_step) * u[16:28]]
        parts += self.state_residual(x, r_ref, rd_ref, h_ref, rho_ref, ground_mask)
        return ca.vertcat(*parts)

    def state_residual(self, x, r_ref, rd_ref, h_ref, rho_ref, ground_mask) -> list:
        c = self.config
        parts = [
            math.sqrt(c.w_com) * (x[0:3] - r_ref),
            math.sqrt(c.w_com_velocity) * (x[3:6] - rd_ref),
            math.sqrt(c.w_momentum) * (x[6:9] - h_ref),
            math.sqrt(c.w_contact) * (x[12:24] - rho_ref),
        ]
        for i in range(4):
            rho = x[12 + 3 * i : 15 + 3 * i]
            parts.append(math.sqrt(c.w_ground) * ground_mask[i] * rho[2])
            gap = c.xi_min**2 - ca.sumsqr(x[0:3] - rho)
            parts.append(math.sqrt(c.w_xi) * ca.fmax(gap, 0.0))
        return parts

    def terminal_residual(self, x, r_ref, rd_ref, h_ref, rho_ref, ground_mask, L_final):
        parts = self.state_residual(x, r_ref, rd_ref, h_ref, rho_ref, ground_mask)
        parts.append(math.sqrt(self.config.w_orientation) * (x[9:12] - L_final))
        return ca.vertcat(*parts)

    # -- numeric helpers ---------------------------------------------------------------
    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.asarray(self.step_function(x, u)).ravel()

    def rollout(self, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """States x_0 … x_N from inputs u_0 … u_{N−1} (one CasADi call over the horizon)."""
        n = len(u)
        if n not in self._rollouts:
            self._rollouts[n] = self.step_function.mapaccum(n)
        xs = self._rollouts[n](np.asarray(x0, dtype=float), np.asarray(u, dtype=float).T).full().T
        return np.vstack([np.asarray(x0, dtype=float)[None, :], xs])
