"""The fast MPC solver (Gauss-Newton SQP + BoxFDDP) reaches the converged IPOPT solution of the same problem."""

import numpy as np
import pytest

from cdm_mpc.fast_solver import FastMpc
from cdm_mpc.ipopt_solver import IpoptMpc
from cdm_mpc.problem import MpcConfig, MpcInputError, MpcSolution, MpcState
from cdm_mpc.reference import PlanReference
from cdm_planner.library import TrajectoryLibrary, source_library_dir
from kuavo_description.model import load_kuavo

pytestmark = pytest.mark.slow

CONFIG = MpcConfig()
# Plan states in stance (launch), late stance, flight and after landing, in place and forward.
CASES = [("in_place", 0.3), ("in_place", 0.8), ("in_place", 1.05), ("forward_1.0", 0.65), ("forward_1.0", 1.05)]


@pytest.fixture(scope="module")
def kuavo():
    return load_kuavo()


@pytest.fixture(scope="module")
def solvers(kuavo):
    return FastMpc(CONFIG, kuavo), IpoptMpc(CONFIG, kuavo)


@pytest.fixture(scope="module")
def library():
    return TrajectoryLibrary.load(source_library_dir())


def window(fast, library, name, t_now):
    ref = PlanReference(library.trajectory(name), 0.0, CONFIG, fast.dynamics.inertia).window(t_now)
    return ref, MpcState(r=ref.r[0], rd=ref.rd[0], h=ref.h[0], L=ref.L[0], rho=ref.rho[0])


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}@{c[1]}s")
def test_fast_solution_matches_the_ipopt_reference(solvers, library, case):
    fast, ipopt = solvers
    ref, state = window(fast, library, *case)
    a = ipopt.solve(state, ref)
    b = fast.solve(state, ref, max_iterations=30)
    f_a = np.einsum("ij,kpj->kpi", fast.dynamics.edges, a.beta)
    f_b = np.einsum("ij,kpj->kpi", fast.dynamics.edges, b.beta)
    print(
        f"\n{case}: IPOPT {a.cost:.5f} ({a.stats['iterations']} it, {a.stats['wall_time_s']:.2f} s), "
        f"fast {b.cost:.5f} ({b.stats['iterations']} it, {b.stats['wall_time_s']:.2f} s); "
        f"|Δr| {np.abs(a.r - b.r).max():.1e} m, |Δh| {np.abs(a.h - b.h).max():.1e}, "
        f"|Δf| {np.abs(f_a - f_b).max():.1e} N"
    )
    assert b.cost == pytest.approx(a.cost, rel=0.01)
    assert np.abs(a.r - b.r).max() < 2e-3  # [m]
    assert np.abs(a.h - b.h).max() < 0.1  # [N·m·s]
    assert np.abs(f_a - f_b).max() < 5.0  # [N], of forces up to ≈ 600 N
    # The fast solution is dynamically feasible by construction (rolled out) and within the input bounds.
    np.testing.assert_allclose(b.x, fast.dynamics.rollout(state.vector(), b.u), atol=1e-12)
    assert b.beta.min() >= 0.0


def test_one_real_time_iteration_from_the_shifted_solution_stays_close(solvers, library):
    """RTI: the previous solution shifted by a knot and one iteration reach nearly the converged cost."""
    fast, _ = solvers
    ref, state = window(fast, library, "in_place", 0.3)
    previous = fast.solve(state, ref, max_iterations=30)
    ref_next, _ = window(fast, library, "in_place", 0.31)
    x1 = previous.x[1]
    state_next = MpcState(r=x1[0:3], rd=x1[3:6], h=x1[6:9], L=x1[9:12], rho=x1[12:].reshape(4, 3))
    shifted = MpcSolution(
        x=np.vstack([previous.x[1:], previous.x[-1:]]), u=np.vstack([previous.u[1:], previous.u[-1:]]), cost=0, stats={}
    )
    rti = fast.solve(state_next, ref_next, initial=shifted, max_iterations=1)
    converged = fast.solve(state_next, ref_next, max_iterations=30)
    assert rti.cost <= converged.cost * 1.01


def test_bad_inputs_are_rejected(solvers, library):
    fast, _ = solvers
    ref, state = window(fast, library, "in_place", 0.3)
    bad = MpcState(r=state.r, rd=np.array([np.inf, 0, 0]), h=state.h, L=state.L, rho=state.rho)
    with pytest.raises(MpcInputError, match="non-finite"):
        fast.solve(bad, ref)
