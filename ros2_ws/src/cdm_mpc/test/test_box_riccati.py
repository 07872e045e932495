"""The compiled box-constrained Riccati kernel against a dense QP (ProxQP) and crocoddyl's BoxFDDP."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from cdm_mpc.box_riccati import BoxRiccati
from kuavo_description.proxqp_portable import proxsuite  # the build the WBC uses, in one pytest process


def random_lq(rng, N=8, nx=5, nu=4, box=0.3, pinned=()):
    """A convex LQ problem with A = I + sparse, sparse B, a cross term, some inputs pinned (lb = ub)."""
    A = np.tile(np.eye(nx), (N, 1, 1)) + rng.normal(0, 0.3, (N, nx, nx)) * (rng.random((N, nx, nx)) < 0.3)
    B = rng.normal(0, 1.0, (N, nx, nu)) * (rng.random((N, nx, nu)) < 0.5)
    Q, R, S = np.zeros((N, nx, nx)), np.zeros((N, nu, nu)), np.zeros((N, nx, nu))
    for k in range(N):
        M = rng.normal(size=(nx + nu, nx + nu))
        H = M @ M.T + 0.5 * np.eye(nx + nu)
        Q[k], R[k], S[k] = H[:nx, :nx], H[nx:, nx:], H[:nx, nx:]
    M = rng.normal(size=(nx, nx))
    lb, ub = -box * np.ones((N, nu)), box * np.ones((N, nu))
    for k, a in pinned:
        lb[k, a] = ub[k, a] = 0.1
    return SimpleNamespace(
        A=A, B=B, Q=Q, R=R, N=S, q=rng.normal(size=(N, nx)), r=rng.normal(size=(N, nu)),
        defect=rng.normal(0, 0.1, (N, nx)), Q_N=M @ M.T + np.eye(nx), q_N=rng.normal(size=nx),
        dx0=rng.normal(size=nx), du_lb=lb, du_ub=ub,
    )  # fmt: skip


def cost(lq, dx, du):
    J = sum(
        0.5 * dx[k] @ lq.Q[k] @ dx[k] + 0.5 * du[k] @ lq.R[k] @ du[k] + dx[k] @ lq.N[k] @ du[k]
        + lq.q[k] @ dx[k] + lq.r[k] @ du[k]
        for k in range(len(du))
    )  # fmt: skip
    return J + 0.5 * dx[-1] @ lq.Q_N @ dx[-1] + lq.q_N @ dx[-1]


def rollout(lq, du):
    dx = [lq.dx0]
    for k in range(len(du)):
        dx.append(lq.A[k] @ dx[-1] + lq.B[k] @ du[k] + lq.defect[k])
    return np.array(dx)


def dense_qp(lq):
    """The same problem as one dense QP over z = (x_1 … x_N, u_0 … u_{N−1}), solved by ProxQP to 1e-12."""
    N, nx, nu = lq.B.shape
    n = N * (nx + nu)
    xi = lambda k: slice((k - 1) * nx, k * nx)  # x_k, k = 1 … N  # noqa: E731
    ui = lambda k: slice(N * nx + k * nu, N * nx + (k + 1) * nu)  # noqa: E731
    H, g = np.zeros((n, n)), np.zeros(n)
    c0 = 0.0
    for k in range(N):
        H[ui(k), ui(k)] += lq.R[k]
        g[ui(k)] += lq.r[k]
        if k == 0:  # x_0 is fixed: its terms are constants or linear in u_0
            g[ui(0)] += lq.N[0].T @ lq.dx0
            c0 += 0.5 * lq.dx0 @ lq.Q[0] @ lq.dx0 + lq.q[0] @ lq.dx0
        else:
            H[xi(k), xi(k)] += lq.Q[k]
            H[xi(k), ui(k)] += lq.N[k]
            H[ui(k), xi(k)] += lq.N[k].T
            g[xi(k)] += lq.q[k]
    H[xi(N), xi(N)] += lq.Q_N
    g[xi(N)] += lq.q_N
    A, b = np.zeros((N * nx, n)), np.zeros(N * nx)
    for k in range(N):  # x_{k+1} − A x_k − B u_k = d_k
        rows = slice(k * nx, (k + 1) * nx)
        A[rows, xi(k + 1)] = np.eye(nx)
        A[rows, ui(k)] = -lq.B[k]
        if k == 0:
            b[rows] = lq.defect[0] + lq.A[0] @ lq.dx0
        else:
            A[rows, xi(k)] = -lq.A[k]
            b[rows] = lq.defect[k]
    C = np.zeros((N * nu, n))
    C[:, N * nx :] = np.eye(N * nu)
    qp = proxsuite.proxqp.dense.QP(n, N * nx, N * nu)
    qp.settings.eps_abs, qp.settings.eps_rel, qp.settings.max_iter = 1e-12, 0.0, 10_000
    qp.init(H, g, A, b, C, lq.du_lb.ravel(), lq.du_ub.ravel())
    qp.solve()
    assert qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
    z = qp.results.x
    return np.vstack([lq.dx0, z[: N * nx].reshape(N, nx)]), z[N * nx :].reshape(N, nu)


@pytest.fixture(scope="module")
def kernel():
    return BoxRiccati(max_iterations=50, tolerance=1e-14)


def test_without_active_bounds_one_pass_is_the_exact_lqr_solution(kernel):
    lq = random_lq(np.random.default_rng(1), box=1e3)
    dx_ref, du_ref = dense_qp(lq)
    sol = kernel.solve(lq)
    assert sol.converged and sol.iterations == 1  # the KKT check ends it without a second pass
    np.testing.assert_allclose(sol.du, du_ref, atol=1e-8)
    np.testing.assert_allclose(sol.dx, dx_ref, atol=1e-8)
    np.testing.assert_allclose(sol.dx, rollout(lq, sol.du), atol=1e-12)  # dx is the rollout of du
    assert abs(sol.cost - cost(lq, sol.dx, sol.du)) < 1e-9


@pytest.mark.parametrize("seed", range(6))
def test_box_constrained_solution_equals_the_dense_qp(kernel, seed):
    rng = np.random.default_rng(10 + seed)
    lq = random_lq(rng, N=10, nx=6, nu=5, box=0.2, pinned=[(0, 1), (3, 0), (3, 4), (9, 2)])
    dx_ref, du_ref = dense_qp(lq)
    sol = kernel.solve(lq)
    assert sol.converged
    active = np.isclose(du_ref, lq.du_lb, atol=1e-9) | np.isclose(du_ref, lq.du_ub, atol=1e-9)
    assert active.sum() >= 3, "the bounds must matter for this test to mean anything"
    assert np.all(sol.du >= lq.du_lb) and np.all(sol.du <= lq.du_ub)
    np.testing.assert_array_equal(sol.du[3, [0, 4]], [0.1, 0.1])  # pinned inputs stay pinned
    J_ref = cost(lq, dx_ref, du_ref)
    assert abs(cost(lq, sol.dx, sol.du) - J_ref) <= 1e-9 * max(1.0, abs(J_ref))
    np.testing.assert_allclose(sol.du, du_ref, atol=1e-6)


def test_the_mpc_subproblem_matches_boxfddp():
    """On the MPC's own LQ subproblems (stance, flight, landing knots of the in-place plan)."""
    from cdm_mpc.fast_solver import FastMpc
    from cdm_mpc.problem import MpcConfig, MpcState, input_bounds
    from cdm_mpc.reference import PlanReference
    from cdm_planner.library import TrajectoryLibrary

    config = MpcConfig()
    fast = FastMpc(config, lq_solver="boxfddp")
    kernel = BoxRiccati()
    windows = PlanReference(TrajectoryLibrary.load().trajectory("in_place"), 0.0, config, fast.dynamics.inertia)
    compared = 0
    for t in (0.3, 1.0, 1.2, 1.35):
        ref = windows.window(t)
        state = MpcState(r=ref.r[0], rd=ref.rd[0], h=ref.h[0], L=ref.L[0], rho=ref.rho[0])
        x0 = state.vector()
        lb, ub = input_bounds(config, ref.contact)
        x_bar, u_bar = fast.initial_guess(state, ref)
        u_bar = np.clip(u_bar, lb, ub)
        x_bar = fast.dynamics.rollout(x0, u_bar)
        lq = fast.linearise(x0, x_bar, u_bar, ref, lb, ub)
        du_ddp = fast.solve_lq_boxfddp(lq)
        sol = kernel.solve(lq)
        J_ddp, J = cost(lq, rollout(lq, du_ddp), du_ddp), cost(lq, sol.dx, sol.du)
        assert sol.converged and J <= J_ddp + 1e-9 * abs(J_ddp), (t, J, J_ddp)
        assert abs(J - J_ddp) <= 1e-7 * abs(J_ddp), (t, J, J_ddp)
        # δu is compared where BoxFDDP converged. At t = 1.0 (the touchdown) it stops after 3
        # iterations at 4e-5 of its stopping criterion, at a cost above the kernel's (asserted above).
        if fast.solver.stop <= 1e-7:
            compared += 1
            np.testing.assert_allclose(sol.du, du_ddp, atol=1e-4)
        # linearise hands the kernel column-major views (no copy); row-major copies give the same solution
        assert lq.A.transpose(0, 2, 1).flags.c_contiguous and not lq.A.flags.c_contiguous
        row_major = dataclasses.replace(lq, **{n: np.ascontiguousarray(getattr(lq, n)) for n in ("A", "B", "Q", "N")})
        np.testing.assert_allclose(kernel.solve(row_major).du, sol.du, rtol=0, atol=1e-10)
    assert compared >= 3


def test_bad_input_is_rejected_with_a_clear_error(kernel):
    lq = random_lq(np.random.default_rng(3))
    lq.q = lq.q.copy()
    lq.q[2, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        kernel.solve(lq)
    lq = random_lq(np.random.default_rng(3))
    lq.B = lq.B[:, :, :3]
    with pytest.raises(ValueError, match="shape"):
        kernel.solve(lq)
