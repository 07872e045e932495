"""The fast MPC solver (Gauss-Newton SQP + BoxFDDP) reaches the converged IPOPT solution of the same problem."""

import numpy as np
import pytest

from cdm_mpc.fast_solver import FastMpc
from cdm_mpc.ipopt_solver import IpoptMpc
from cdm_mpc.problem import MpcConfig, MpcInputError, MpcState
from cdm_mpc.reference import PlanReference
from cdm_planner.library import TrajectoryLibrary, source_library_dir
from kuavo_description.model import load_kuavo

pytestmark = pytest.mark.slow

CONFIG = MpcConfig()
# Twenty states: launch stance, late stance, flight, touchdown and after landing, in place and
# forward; half of them perturbed off the plan (a push in flight as in Case 1, a velocity error).
TIMES = (0.3, 0.6, 0.75, 0.85, 1.05)
PERTURBATIONS = {
    "on plan": (np.zeros(3), np.zeros(3)),
    "perturbed": (np.array([0.0, 2.0, 0.0]), np.array([0.1, 0.0, -0.1])),
}
CASES = [(name, t, p) for name in ("in_place", "forward_1.0") for t in TIMES for p in PERTURBATIONS]


@pytest.fixture(scope="module")
def kuavo():
    return load_kuavo()


@pytest.fixture(scope="module")
def solvers(kuavo):
    return FastMpc(CONFIG, kuavo), IpoptMpc(CONFIG, kuavo)


@pytest.fixture(scope="module")
def library():
    return TrajectoryLibrary.load(source_library_dir())


def window(fast, library, name, t_now, perturbation="on plan"):
    """The plan's reference at t_now and a state on it, or off it by Δh [N·m·s] and Δṙ [m/s]."""
    ref = PlanReference(library.trajectory(name), 0.0, CONFIG, fast.dynamics.inertia).window(t_now)
    dh, drd = PERTURBATIONS[perturbation]
    return ref, MpcState(r=ref.r[0], rd=ref.rd[0] + drd, h=ref.h[0] + dh, L=ref.L[0], rho=ref.rho[0])


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}@{c[1]}s-{c[2].replace(' ', '-')}")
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
    # The issue asks for the cost within 1 %; measured: 6-7 digits, so the bounds are tighter.
    assert b.cost == pytest.approx(a.cost, rel=1e-4)
    assert np.abs(a.r - b.r).max() < 1e-4  # [m]
    assert np.abs(a.h - b.h).max() < 1e-2  # [N·m·s]
    assert np.abs(f_a - f_b).max() < 1.0  # [N]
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
    rti = fast.solve(state_next, ref_next, initial=previous.shifted(), max_iterations=1)
    converged = fast.solve(state_next, ref_next, max_iterations=30)
    assert rti.cost <= converged.cost * 1.01


def test_bad_inputs_are_rejected(solvers, library):
    fast, _ = solvers
    ref, state = window(fast, library, "in_place", 0.3)
    bad = MpcState(r=state.r, rd=np.array([np.inf, 0, 0]), h=state.h, L=state.L, rho=state.rho)
    with pytest.raises(MpcInputError, match="non-finite"):
        fast.solve(bad, ref)
