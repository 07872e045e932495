"""The fast MPC solver: Gauss-Newton SQP whose QPs are solved by a box-constrained Riccati recursion.

ROS-free. Same problem as :class:`cdm_mpc.ipopt_solver.IpoptMpc` (module :mod:`cdm_mpc.problem`).
One SQP iteration around the current guess (x̄, ū):

1. linearise all knots in one vectorised CasADi call: A_k = ∂F/∂x, B_k = ∂F/∂u, the
   defects d_k = F(x̄_k, ū_k) − x̄_{k+1}, and the cost residuals e_k with their Jacobians
   E_x, E_u (Gauss-Newton: the cost Σ‖e‖² is approximated by Σ‖e + E_x δx + E_u δu‖²);
2. the LQ problem in (δx, δu),

       min Σ_k ½ δxᵀQδx + ½ δuᵀRδu + δxᵀNδu + qᵀδx + rᵀδu,   Q = 2E_xᵀE_x, R = 2E_uᵀE_u,
       N = 2E_xᵀE_u, q = 2E_xᵀe, r = 2E_uᵀe,   δx_{k+1} = A δx + B δu + d_k,
       δx_0 = x_0 − x̄_0,   lb − ū ≤ δu ≤ ub − ū,

   solved by a box-constrained Riccati recursion over the horizon: by default the compiled,
   sparsity-exploiting kernel of :mod:`cdm_mpc.box_riccati` (``lq_solver="riccati"``), or
   one crocoddyl ``ActionModelLQR`` per knot solved by ``SolverBoxFDDP``
   (``lq_solver="boxfddp"``, the same algorithm, kept as its reference);
3. x̄ += δx, ū += δu.

Real-time use (:meth:`FastMpc.solve` with ``max_iterations=1`` and the previous solution
shifted by one knot) is the real-time iteration scheme; tests iterate to convergence and
compare with IPOPT.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import casadi as ca
import crocoddyl
import numpy as np

from cdm_mpc.box_riccati import BoxRiccati
from cdm_mpc.compiled import CompilerUnavailable, compile_function
from cdm_mpc.dynamics import CentroidalDynamics
from cdm_mpc.problem import NU, NX, MpcConfig, MpcReference, MpcSolution, MpcState, initial_inputs, input_bounds
from kuavo_description.model import KuavoModel, load_kuavo

LINE_SEARCH = (1.0, 0.5, 0.25, 0.125, 0.0625)
LQ_ITERATIONS = 20  # BoxFDDP iterations per LQ subproblem (1-2 near the solution)
REGULARISATION = 1e-9  # added to R: β of an unloaded edge has no cost curvature of its own


@dataclass
class LqProblem:
    """min Σ ½δxᵀQδx + ½δuᵀRδu + δxᵀNδu + qᵀδx + rᵀδu + ½δx_NᵀQ_Nδx_N + q_Nᵀδx_N,
    δx_{k+1} = A δx + B δu + defect, δx_0 = dx0, du_lb ≤ δu ≤ du_ub (per knot arrays)."""

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    N: np.ndarray
    q: np.ndarray
    r: np.ndarray
    defect: np.ndarray
    Q_N: np.ndarray
    q_N: np.ndarray
    dx0: np.ndarray
    du_lb: np.ndarray
    du_ub: np.ndarray


class FastMpc:
    """Gauss-Newton SQP + BoxFDDP (module docstring)."""

    def __init__(
        self,
        config: MpcConfig | None = None,
        kuavo: KuavoModel | None = None,
        compiled: bool = True,
        lq_solver: str = "riccati",
    ) -> None:
        """``compiled``: evaluate the linearisation as C code (:mod:`cdm_mpc.compiled`) when a compiler exists;
        ``lq_solver``: "riccati" (compiled kernel; BoxFDDP when there is no C compiler) or "boxfddp"."""
        if lq_solver not in ("riccati", "boxfddp"):
            raise ValueError(f"lq_solver must be 'riccati' or 'boxfddp', got {lq_solver!r}")
        self.config = config or MpcConfig()
        self.dynamics = dyn = CentroidalDynamics(self.config, kuavo or load_kuavo())
        N = self.config.knots
        x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
        r_ref, rd_ref, h_ref, mask = (ca.SX.sym(n, s) for n, s in (("r", 3), ("rd", 3), ("h", 3), ("m", 4)))
        rho_ref, L_final = ca.SX.sym("rho", 12), ca.SX.sym("L", 3)
        x_next = dyn.step_function(x, u)
        e = dyn.stage_residual(x, u, r_ref, rd_ref, h_ref, rho_ref, mask)
        Ex, Eu = ca.jacobian(e, x), ca.jacobian(e, u)
        # The Gauss-Newton blocks are formed inside CasADi: fewer numbers cross into NumPy.
        stage = ca.Function(
            "stage",
            [x, u, r_ref, rd_ref, h_ref, rho_ref, mask],
            [
                ca.densify(x_next),
                ca.densify(ca.jacobian(x_next, x)),
                ca.densify(ca.jacobian(x_next, u)),
                ca.densify(2 * Ex.T @ Ex),
                ca.densify(2 * Eu.T @ Eu),
                ca.densify(2 * Ex.T @ Eu),
                ca.densify(2 * Ex.T @ e),
                ca.densify(2 * Eu.T @ e),
            ],
        )
        self.stage = stage.map(N)
        self.stage_compiled = None
        if compiled:
            try:
                self.stage_compiled = compile_function(self.stage)
            except CompilerUnavailable as exc:
                warnings.warn(f"fast MPC falls back to CasADi's evaluator: {exc}", stacklevel=2)
        e_N = dyn.terminal_residual(x, r_ref, rd_ref, h_ref, rho_ref, mask, L_final)
        self.terminal = ca.Function(
            "terminal", [x, r_ref, rd_ref, h_ref, rho_ref, mask, L_final], [e_N, ca.jacobian(e_N, x)]
        )
        self.cost_function = ca.Function("cost", [x, u, r_ref, rd_ref, h_ref, rho_ref, mask], [ca.sumsqr(e)]).map(N)
        # One line-search trial: the rollout from x_0 and its cost, in one (compiled) call.
        x0_s, U_s = ca.MX.sym("x0", NX), ca.MX.sym("U", NU, N)
        refs = [ca.MX.sym(n, m, N + 1) for n, m in (("r", 3), ("rd", 3), ("h", 3), ("rho", 12), ("m", 4))]
        L_s = ca.MX.sym("L", 3)
        X_s = ca.horzcat(x0_s, dyn.step_function.mapaccum(N)(x0_s, U_s))
        e_N_fn = ca.Function("e_N", [x, r_ref, rd_ref, h_ref, rho_ref, mask, L_final], [e_N])
        J_s = ca.sum2(self.cost_function(X_s[:, :N], U_s, *(a[:, :N] for a in refs))) + ca.sumsqr(
            e_N_fn(X_s[:, N], *(a[:, N] for a in refs), L_s)
        )
        self.trial_function = ca.Function("rollout_cost", [x0_s, U_s, *refs, L_s], [X_s, J_s])
        self.trial_compiled = None
        if compiled:
            try:
                self.trial_compiled = compile_function(self.trial_function)
            except CompilerUnavailable:
                pass  # warned above
        self.models = [crocoddyl.ActionModelLQR(NX, NU) for _ in range(N)]
        self.terminal_model = crocoddyl.ActionModelLQR(NX, 1)
        self.problem = crocoddyl.ShootingProblem(np.zeros(NX), self.models, self.terminal_model)
        # One thread: crocoddyl's default (2 here) sums the knots' costs in thread order, which
        # made two runs of the same jump differ from takeoff on (2.5e-11, then chaotically).
        self.problem.nthreads = 1
        self.solver = crocoddyl.SolverBoxFDDP(self.problem)
        self.riccati = None
        if lq_solver == "riccati":
            try:
                self.riccati = BoxRiccati(max_iterations=LQ_ITERATIONS)
            except CompilerUnavailable as exc:
                warnings.warn(f"fast MPC falls back to BoxFDDP for its LQ subproblems: {exc}", stacklevel=2)
        self.lq_solver = "riccati" if self.riccati is not None else "boxfddp"

    def _reference_args(self, reference: MpcReference):
        N = self.config.knots
        rho = reference.rho.reshape(N + 1, 12)
        mask = reference.contact.astype(float)
        return (reference.r.T, reference.rd.T, reference.h.T, rho.T, mask.T)

    def cost(self, x: np.ndarray, u: np.ndarray, reference: MpcReference) -> float:
        """Σ_k ‖e_k‖² + ‖e_N‖² of a trajectory (the objective both solvers minimise)."""
        N = self.config.knots
        args = self._reference_args(reference)
        stage = float(self.cost_function(x[:N].T, u.T, *(a[:, :N] for a in args)).full().sum())
        e_N, _ = self.terminal(x[N], *(a[:, N] for a in args), reference.L_final)
        return stage + float(np.sum(e_N.full() ** 2))

    def rollout_cost(self, x0: np.ndarray, u: np.ndarray, reference: MpcReference) -> tuple[np.ndarray, float]:
        """The states rolled out from x0 under u, and their cost (= :meth:`cost`), in one call."""
        args = (*self._reference_args(reference), reference.L_final)
        if self.trial_compiled is not None:
            X, J = self.trial_compiled(x0, u.T, *args)
            return X.T.copy(), float(J[0, 0])
        X, J = self.trial_function(x0, u.T, *args)
        return X.full().T, float(J)

    def initial_guess(self, state: MpcState, reference: MpcReference) -> tuple[np.ndarray, np.ndarray]:
        """:func:`cdm_mpc.problem.initial_inputs` rolled out from the state."""
        u = initial_inputs(reference, self.dynamics.edges, self.dynamics.mass)
        return self.dynamics.rollout(state.vector(), u), u

    def linearise(
        self, x0: np.ndarray, x_bar: np.ndarray, u_bar: np.ndarray, reference: MpcReference, lb, ub
    ) -> LqProblem:
        """The Gauss-Newton LQ subproblem around (x̄, ū) (module docstring, step 1)."""
        N = self.config.knots
        args = self._reference_args(reference)
        inputs = (x_bar[:N].T, u_bar.T, *(a[:, :N] for a in args))
        if self.stage_compiled is not None:
            # Copies of the reused output buffers, keeping their column-major layout (one memcpy each).
            x_next, A, B, Q, R, Nxu, q, r = (np.array(v, order="F") for v in self.stage_compiled(*inputs))
        else:
            x_next, A, B, Q, R, Nxu, q, r = (np.asfortranarray(v.full()) for v in self.stage(*inputs))
        e_N, Ex_N = (v.full() for v in self.terminal(x_bar[N], *(a[:, N] for a in args), reference.L_final))

        def per_knot(M: np.ndarray, cols: int) -> np.ndarray:
            """(rows, N·cols) column-major → (N, rows, cols), a view: knot k's block is column-major."""
            return M.T.reshape(N, cols, M.shape[0]).transpose(0, 2, 1)

        return LqProblem(
            A=per_knot(A, NX),
            B=per_knot(B, NU),
            Q=per_knot(Q, NX),
            R=per_knot(R, NU) + REGULARISATION * np.eye(NU),
            N=per_knot(Nxu, NU),
            q=q.T,
            r=r.T,
            defect=x_next.T - x_bar[1:],
            Q_N=2 * Ex_N.T @ Ex_N,
            q_N=2 * Ex_N.T @ e_N.ravel(),
            dx0=x0 - x_bar[0],
            du_lb=lb - u_bar,
            du_ub=ub - u_bar,
        )

    def solve_lq(self, lq: LqProblem) -> np.ndarray:
        """δu of the LQ subproblem (the compiled Riccati kernel, or BoxFDDP)."""
        if self.riccati is not None:
            return self.riccati.solve(lq).du
        return self.solve_lq_boxfddp(lq)

    def solve_lq_boxfddp(self, lq: LqProblem) -> np.ndarray:
        """δu of the LQ subproblem by crocoddyl's BoxFDDP (Riccati recursion with box-QPs)."""
        no_constraints, none = np.zeros((0, NX + NU)), np.zeros(0)
        for k, model in enumerate(self.models):
            model.setLQR(
                lq.A[k], lq.B[k], lq.Q[k], lq.R[k], lq.N[k], no_constraints, no_constraints,
                lq.defect[k], lq.q[k], lq.r[k], none, none,
            )  # fmt: skip
            model.u_lb = lq.du_lb[k]
            model.u_ub = lq.du_ub[k]
        self.terminal_model.setLQR(
            np.eye(NX), np.zeros((NX, 1)), lq.Q_N, np.eye(1), np.zeros((NX, 1)),
            np.zeros((0, NX + 1)), np.zeros((0, NX + 1)), np.zeros(NX), lq.q_N, np.zeros(1), none, none,
        )  # fmt: skip
        self.problem.x0 = lq.dx0
        N = self.config.knots
        feasible = not np.any(lq.defect) and not np.any(lq.dx0)
        self.solver.solve([np.zeros(NX)] * (N + 1), [np.zeros(NU)] * N, LQ_ITERATIONS, feasible)
        return np.array(self.solver.us)

    def solve(
        self,
        state: MpcState,
        reference: MpcReference,
        initial: MpcSolution | None = None,
        max_iterations: int = 10,
        tolerance: float = 1e-7,
    ) -> MpcSolution:
        """SQP iterations until the step is below ``tolerance`` (relative cost change) or the limit.

        Raises:
            MpcInputError: bad state or reference.
        """
        c, N = self.config, self.config.knots
        x0 = state.vector()
        reference.validate(N)
        started = time.perf_counter()
        # Only the inputs of a warm start matter: the states are rolled out from x_0 below.
        u_bar = (
            initial.u.copy()
            if initial is not None
            else initial_inputs(reference, self.dynamics.edges, self.dynamics.mass)
        )
        lb, ub = input_bounds(c, reference.contact)
        u_bar = np.clip(u_bar, lb, ub)
        # Every iterate is a rollout from x_0: the LQ subproblems have no defects and
        # BoxFDDP starts feasible (an infeasible start made its line search crawl).
        x_bar, previous = self.rollout_cost(x0, u_bar, reference)
        iterations, status = 0, "iteration limit"
        while iterations < max_iterations:
            iterations += 1
            du = self.solve_lq(self.linearise(x0, x_bar, u_bar, reference, lb, ub))
            # Backtracking on the true cost, each trial rolled out through the nonlinear dynamics
            # (so the iterate is always dynamically feasible).
            for alpha in LINE_SEARCH:
                u_try = np.clip(u_bar + alpha * du, lb, ub)
                x_try, current = self.rollout_cost(x0, u_try, reference)
                if current < previous:
                    break
            else:
                status = "no descent"  # the Gauss-Newton step does not lower the cost: stuck or stationary
                break
            x_bar, u_bar = x_try, u_try
            improvement, previous = previous - current, current
            if improvement <= tolerance * max(1.0, abs(current)):
                status = "converged"
                break
        return MpcSolution(
            x=x_bar,
            u=u_bar,
            cost=previous,
            stats={
                "solver": f"gauss-newton sqp + {self.lq_solver}",
                "status": status,
                "iterations": iterations,
                "wall_time_s": time.perf_counter() - started,
            },
        )
