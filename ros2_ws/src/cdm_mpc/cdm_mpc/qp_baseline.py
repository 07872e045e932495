"""A generic sparse-QP baseline: the fast solver's LQ subproblem handed to OSQP as one big QP.

ROS-free. Variables z = [δx_0 … δx_N, δu_0 … δu_{N−1}];

    min ½ zᵀPz + cᵀz   s.t.   δx_0 = dx0,  δx_{k+1} − A_k δx_k − B_k δu_k = d_k,  lb ≤ δu ≤ ub.

Used by the benchmark (and a test) to show what the Riccati structure buys over a
generic solver on exactly the same subproblem.
"""

from __future__ import annotations

import numpy as np
import osqp
import scipy.sparse as sp

from cdm_mpc.fast_solver import LqProblem


def _blocks(rows0: np.ndarray, cols0: np.ndarray, blocks: np.ndarray) -> tuple[np.ndarray, ...]:
    """COO triplets of dense blocks (K, m, n) at row/column offsets, zeros kept (fixed sparsity)."""
    _, m, n = blocks.shape
    r = (rows0[:, None, None] + np.arange(m)[None, :, None]).repeat(n, axis=2)
    c = (cols0[:, None, None] + np.arange(n)[None, None, :]).repeat(m, axis=1)
    return r.ravel(), c.ravel(), blocks.ravel()


def _csc(triplets: list[tuple[np.ndarray, ...]], shape: tuple[int, int], upper: bool = False) -> sp.csc_matrix:
    rows = np.concatenate([t[0] for t in triplets])
    cols = np.concatenate([t[1] for t in triplets])
    vals = np.concatenate([t[2] for t in triplets])
    if upper:
        keep = rows <= cols
        rows, cols, vals = rows[keep], cols[keep], vals[keep]
    # Sorting by (column, row) and no duplicates: the CSC data order is the same at every call.
    order = np.lexsort((rows, cols))
    rows, cols, vals = rows[order], cols[order], vals[order]
    indptr = np.searchsorted(cols, np.arange(shape[1] + 1))
    return sp.csc_matrix((vals, rows, indptr), shape=shape)


def lq_to_qp(lq: LqProblem) -> tuple[sp.csc_matrix, np.ndarray, sp.csc_matrix, np.ndarray, np.ndarray]:
    """(P, c, A, l, u) of the QP with a sparsity pattern that does not depend on the values."""
    N, nx, nu = lq.B.shape
    n_x, n_u = (N + 1) * nx, N * nu
    kx, ku = np.arange(N) * nx, n_x + np.arange(N) * nu
    P = _csc(
        [
            _blocks(kx, kx, lq.Q),
            _blocks(np.array([N * nx]), np.array([N * nx]), lq.Q_N[None]),
            _blocks(ku, ku, lq.R),
            _blocks(kx, ku, lq.N),
        ],
        (n_x + n_u, n_x + n_u),
        upper=True,
    )
    c = np.concatenate([lq.q.ravel(), lq.q_N, lq.r.ravel()])
    eye_x = np.arange(n_x)
    eye_u = np.arange(n_u)
    A = _csc(
        [
            (eye_x, eye_x, np.ones(n_x)),  # δx_k (row block k; k = 0 is the initial condition)
            _blocks(kx + nx, kx, -lq.A),  # − A_k δx_k in row block k + 1
            _blocks(kx + nx, ku, -lq.B),  # − B_k δu_k in row block k + 1
            (n_x + eye_u, n_x + eye_u, np.ones(n_u)),  # bounds on δu
        ],
        (n_x + n_u, n_x + n_u),
    )
    rhs = np.concatenate([lq.dx0, lq.defect.ravel()])
    lower = np.concatenate([rhs, lq.du_lb.ravel()])
    upper = np.concatenate([rhs, lq.du_ub.ravel()])
    return P, c, A, lower, upper


class OsqpLq:
    """OSQP set up once for the subproblem's sparsity; :meth:`solve` updates the values and solves (warm)."""

    def __init__(self, lq: LqProblem, eps: float = 1e-6) -> None:
        P, c, A, lower, upper = lq_to_qp(lq)
        self.solver = osqp.OSQP()
        self.solver.setup(
            P, c, A, lower, upper, eps_abs=eps, eps_rel=eps, verbose=False, polishing=True, max_iter=20000
        )
        self.n_x = (lq.B.shape[0] + 1) * lq.B.shape[1]
        self.shape = lq.du_lb.shape

    def solve(self, lq: LqProblem) -> tuple[np.ndarray, str]:
        """δu (N, nu) and OSQP's status text."""
        P, c, A, lower, upper = lq_to_qp(lq)
        self.solver.update(Px=P.data, Ax=A.data, q=c, l=lower, u=upper)
        result = self.solver.solve(raise_error=False)
        return np.asarray(result.x[self.n_x :]).reshape(self.shape), result.info.status
