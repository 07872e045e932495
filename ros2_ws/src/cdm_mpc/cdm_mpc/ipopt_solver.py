"""The reference solver of the MPC: CasADi + IPOPT on the problem of :mod:`cdm_mpc.problem`, solved to convergence.

ROS-free. Slow and obvious on purpose: the fast solver is tested against it. The NLP
is built once; the initial state, the reference, the contact schedule (as input
bounds and ground masks) are parameters, so re-solving costs only IPOPT's iterations.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from cdm_mpc.dynamics import CentroidalDynamics
from cdm_mpc.problem import NU, NX, MpcConfig, MpcReference, MpcSolution, MpcState, initial_inputs, input_bounds
from kuavo_description.model import KuavoModel, load_kuavo


class MpcSolveFailed(RuntimeError):
    """The solver did not converge; the message carries its status."""


class IpoptMpc:
    """Eq. (17) with IPOPT (exact Hessian, MUMPS), tolerance 1e-9."""

    def __init__(self, config: MpcConfig | None = None, kuavo: KuavoModel | None = None, tol: float = 1e-9) -> None:
        self.config = config or MpcConfig()
        self.dynamics = CentroidalDynamics(self.config, kuavo or load_kuavo())
        N, dyn = self.config.knots, self.dynamics
        opti = ca.Opti()
        X, U = opti.variable(NX, N + 1), opti.variable(NU, N)
        self.p_x0 = opti.parameter(NX)
        self.p_r, self.p_rd, self.p_h = (opti.parameter(3, N + 1) for _ in range(3))
        self.p_rho = opti.parameter(12, N + 1)
        self.p_ground = opti.parameter(4, N + 1)
        self.p_L = opti.parameter(3)
        self.p_lb, self.p_ub = opti.parameter(NU, N), opti.parameter(NU, N)
        cost = 0
        opti.subject_to(X[:, 0] == self.p_x0)
        refs = (self.p_r, self.p_rd, self.p_h, self.p_rho, self.p_ground)
        for k in range(N):
            e = dyn.stage_residual(X[:, k], U[:, k], *(p[:, k] for p in refs))
            cost += ca.sumsqr(e)
            opti.subject_to(X[:, k + 1] == dyn.step_function(X[:, k], U[:, k]))
            opti.subject_to(opti.bounded(self.p_lb[:, k], U[:, k], self.p_ub[:, k]))
        cost += ca.sumsqr(dyn.terminal_residual(X[:, N], *(p[:, N] for p in refs), self.p_L))
        opti.minimize(cost)
        opti.solver(
            "ipopt",
            {"print_time": False, "expand": True},
            {"tol": tol, "print_level": 0, "sb": "yes", "max_iter": 500, "mu_strategy": "adaptive"},
        )
        self.opti, self.X, self.U, self.cost = opti, X, U, cost

    def solve(self, state: MpcState, reference: MpcReference, initial: MpcSolution | None = None) -> MpcSolution:
        """Solve from ``state`` tracking ``reference``; ``initial`` seeds IPOPT (default: hold still).

        Raises:
            MpcInputError: bad state or reference. MpcSolveFailed: IPOPT did not converge.
        """
        N = self.config.knots
        x0 = state.vector()
        reference.validate(N)
        opti = self.opti
        lb, ub = input_bounds(self.config, reference.contact)
        opti.set_value(self.p_x0, x0)
        opti.set_value(self.p_r, reference.r.T)
        opti.set_value(self.p_rd, reference.rd.T)
        opti.set_value(self.p_h, reference.h.T)
        opti.set_value(self.p_rho, reference.rho.reshape(N + 1, 12).T)
        opti.set_value(self.p_ground, reference.contact.T.astype(float))
        opti.set_value(self.p_L, reference.L_final)
        opti.set_value(self.p_lb, lb.T)
        opti.set_value(self.p_ub, ub.T)
        if initial is not None:
            opti.set_initial(self.X, initial.x.T)
            opti.set_initial(self.U, initial.u.T)
        else:
            u = initial_inputs(reference, self.dynamics.edges, self.dynamics.mass)
            opti.set_initial(self.U, u.T)
            opti.set_initial(self.X, self.dynamics.rollout(x0, u).T)
        started = time.perf_counter()
        try:
            sol = opti.solve()
        except RuntimeError as exc:
            stats = opti.stats()
            raise MpcSolveFailed(
                f"IPOPT {stats.get('return_status')} after {stats.get('iter_count')} iterations"
            ) from exc
        stats = sol.stats()
        return MpcSolution(
            x=np.asarray(sol.value(self.X)).T,
            u=np.asarray(sol.value(self.U)).T,
            cost=float(sol.value(self.cost)),
            stats={
                "solver": "ipopt",
                "status": stats["return_status"],
                "iterations": stats["iter_count"],
                "wall_time_s": time.perf_counter() - started,
            },
        )
