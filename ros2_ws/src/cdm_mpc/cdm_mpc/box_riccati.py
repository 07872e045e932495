"""The MPC's LQ subproblem solved by a compiled, sparsity-exploiting box-constrained Riccati recursion.

ROS-free. The kernel is ``box_riccati.c`` (this package), compiled once with the system
C compiler (:func:`cdm_mpc.compiled.compile_library`) and called through ctypes on the
:class:`~cdm_mpc.fast_solver.LqProblem` arrays, with no per-knot Python work. The problem::

    min  Σ_k ½ δxᵀQδx + ½ δuᵀRδu + δxᵀNδu + qᵀδx + rᵀδu  +  ½ δx_NᵀQ_Nδx_N + q_Nᵀδx_N
    s.t. δx_{k+1} = A_k δx_k + B_k δu_k + d_k,   δx_0 given,   lb_k ≤ δu_k ≤ ub_k

Algorithm: box-DDP on an LQ problem (Tassa, Mansard & Todorov, ICRA 2014), the same as
crocoddyl's BoxFDDP on ``ActionModelLQR`` knots (the reference it is tested against):
a backward Riccati pass whose control step per knot is a projected-Newton box QP with
feedback gains on the free inputs only, then a forward pass through the linear dynamics
with clamping and a line search on the exact cost, until the expected decrease is below
``tolerance``. Products with A_k − I and B_k use their nonzeros only (the centroidal
dynamics are sparse: ρ has identity rows, β enters ṙ and h only), and inputs pinned by
lb = ub (the β of a foot in the air, the Δρ of a foot on the ground) never enter the
dense factorisation.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cdm_mpc.compiled import CompilerUnavailable, compile_library

SOURCE = Path(__file__).with_name("box_riccati.c")
FLAGS = ("-O3", "-march=native")  # the cache key then includes the CPU (compiled.cpu_identity)
PORTABLE_FLAGS = ("-O3",)


class LqSolveFailed(RuntimeError):
    """The recursion could not be regularised (a non-convex subproblem)."""


@dataclass(frozen=True)
class LqSolution:
    dx: np.ndarray  # (N+1, nx)
    du: np.ndarray  # (N, nu)
    cost: float
    iterations: int
    converged: bool
    regularisation: float


_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


class BoxRiccati:
    """Loads the compiled kernel; :meth:`solve` takes an :class:`~cdm_mpc.fast_solver.LqProblem`."""

    def __init__(self, max_iterations: int = 20, tolerance: float = 1e-10) -> None:
        self.max_iterations, self.tolerance = max_iterations, tolerance
        try:
            library = compile_library(SOURCE, "box_riccati", FLAGS)
        except CompilerUnavailable:  # a compiler without -march=native
            library = compile_library(SOURCE, "box_riccati", PORTABLE_FLAGS)
        self._lib = ctypes.CDLL(str(library))
        fn = self._lib.box_riccati
        fn.restype = ctypes.c_int
        fn.argtypes = (
            [ctypes.c_int] * 3
            + [_DOUBLE_P] * 13
            + [ctypes.c_int, ctypes.c_int, ctypes.c_double]
            + [_DOUBLE_P] * 4
            + [ctypes.POINTER(ctypes.c_int)]
        )
        self._fn = fn
        self._work: dict[tuple[int, int, int], tuple[np.ndarray, np.ndarray]] = {}

    def _workspace(self, N: int, nx: int, nu: int) -> tuple[np.ndarray, np.ndarray]:
        key = (N, nx, nu)
        if key not in self._work:
            n_double, n_int = ctypes.c_long(), ctypes.c_long()
            self._lib.box_riccati_work_size(N, nx, nu, ctypes.byref(n_double), ctypes.byref(n_int))
            self._work[key] = (np.zeros(n_double.value), np.zeros(n_int.value, dtype=np.intc))
        return self._work[key]

    def solve(self, lq, du_initial: np.ndarray | None = None) -> LqSolution:
        """Solve; ``du_initial`` (clipped to the bounds) is the starting nominal, default zero."""
        N, nx, nu = lq.B.shape
        # A_k, B_k, S_k go in without a copy when they are column-major per knot (views of
        # CasADi's mapped outputs, FastMpc.linearise); Q_k, R_k are symmetric.
        col_major = all(m.ndim == 3 and m.transpose(0, 2, 1).flags.c_contiguous for m in (lq.A, lq.B, lq.N))
        blocks = [m.transpose(0, 2, 1) if col_major else m for m in (lq.A, lq.B)]
        symmetric = [m.transpose(0, 2, 1) if m.ndim == 3 and m.transpose(0, 2, 1).flags.c_contiguous else m
                     for m in (lq.Q, lq.R)]  # fmt: skip
        arrays = [
            *blocks, *symmetric, lq.N.transpose(0, 2, 1) if col_major else lq.N,
            lq.q, lq.r, lq.defect, lq.Q_N, lq.q_N, lq.dx0, lq.du_lb, lq.du_ub,
        ]  # fmt: skip
        shapes = [
            (N, nx, nx), (N, nx, nu), (N, nx, nx), (N, nu, nu), (N, nx, nu), (N, nx), (N, nu), (N, nx),
            (nx, nx), (nx,), (nx,), (N, nu), (N, nu),
        ]  # fmt: skip
        if col_major:
            shapes[1], shapes[4] = (N, nu, nx), (N, nu, nx)
        buffers = []
        for a, shape in zip(arrays, shapes, strict=True):
            a = np.ascontiguousarray(a, dtype=float)
            if a.shape != shape:
                raise ValueError(f"LQ array of shape {a.shape}, expected {shape}")
            buffers.append(a)
        if not all(np.isfinite(b).all() for b in buffers[:11]):
            raise ValueError("non-finite LQ data")
        dx = np.zeros((N + 1, nx))
        du = np.zeros((N, nu)) if du_initial is None else np.array(du_initial, dtype=float, order="C")
        if du.shape != (N, nu):
            raise ValueError(f"initial du of shape {du.shape}, expected {(N, nu)}")
        info = np.zeros(5)
        work, iwork = self._workspace(N, nx, nu)
        status = self._fn(
            N, nx, nu, *(b.ctypes.data_as(_DOUBLE_P) for b in buffers),
            int(col_major), self.max_iterations, self.tolerance,
            dx.ctypes.data_as(_DOUBLE_P), du.ctypes.data_as(_DOUBLE_P), info.ctypes.data_as(_DOUBLE_P),
            work.ctypes.data_as(_DOUBLE_P), iwork.ctypes.data_as(ctypes.POINTER(ctypes.c_int)),
        )  # fmt: skip
        if status != 0:
            raise LqSolveFailed("the regularisation of Quu failed (a non-convex LQ subproblem)")
        return LqSolution(dx, du, float(info[1]), int(info[0]), bool(info[2]), float(info[3]))
