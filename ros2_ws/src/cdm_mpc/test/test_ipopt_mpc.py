"""The IPOPT reference of the MPC (Eq. 17) converges on plan states and its solutions satisfy the problem.

The dynamics are re-evaluated here in plain NumPy (an oracle independent of the CasADi
expressions both solvers share).
"""

import numpy as np
import pytest

from cdm_mpc.inertia_model import CentroidalInertiaModel, InertiaModelConfig
from cdm_mpc.ipopt_solver import IpoptMpc
from cdm_mpc.problem import GRAVITY, MpcConfig, MpcInputError, MpcReference, MpcState
from cdm_mpc.reference import PlanReference
from cdm_planner.kinodynamic import pyramid_edges
from cdm_planner.library import TrajectoryLibrary, source_library_dir
from kuavo_description.model import load_kuavo

pytestmark = pytest.mark.slow

CONFIG = MpcConfig()
CASES = [("in_place", 0.3), ("in_place", 0.8), ("in_place", 1.05), ("forward_1.0", 1.05)]


@pytest.fixture(scope="module")
def kuavo():
    return load_kuavo()


@pytest.fixture(scope="module")
def mpc(kuavo):
    return IpoptMpc(CONFIG, kuavo)


@pytest.fixture(scope="module")
def library():
    return TrajectoryLibrary.load(source_library_dir())


def state_on_plan(ref: MpcReference) -> MpcState:
    return MpcState(r=ref.r[0], rd=ref.rd[0], h=ref.h[0], L=ref.L[0], rho=ref.rho[0])


@pytest.fixture(scope="module", params=CASES, ids=lambda c: f"{c[0]}@{c[1]}s")
def solved(request, mpc, library):
    name, t_now = request.param
    ref = PlanReference(library.trajectory(name), 0.0, CONFIG, mpc.dynamics.inertia).window(t_now)
    return ref, mpc.solve(state_on_plan(ref), ref)


def test_converges(solved):
    _, sol = solved
    assert sol.stats["status"] == "Solve_Succeeded", sol.stats
    print(f"\n{sol.stats['iterations']} iterations, {sol.stats['wall_time_s']:.2f} s, cost {sol.cost:.4f}")


def test_dynamics_hold_numpy_oracle(solved, kuavo):
    ref, sol = solved
    m, dt = kuavo.total_mass, CONFIG.dt
    inertia = CentroidalInertiaModel(kuavo, CONFIG.inertia)
    f = np.einsum("ij,kpj->kpi", pyramid_edges(CONFIG.friction), sol.beta)
    r, rd, h, L, rho = sol.r, sol.rd, sol.h, sol.L, sol.rho
    rdd = f.sum(axis=1) / m + np.array([0.0, 0.0, -GRAVITY])
    hd = np.cross(rho[:-1] - r[:-1, None, :], f).sum(axis=1)
    np.testing.assert_allclose(r[1:], r[:-1] + rd[:-1] * dt, atol=1e-8)
    np.testing.assert_allclose(rd[1:], rd[:-1] + rdd * dt, atol=1e-8)
    np.testing.assert_allclose(h[1:], h[:-1] + hd * dt, atol=1e-8)
    xi = r - rho.mean(axis=1)
    np.testing.assert_allclose(L, inertia.integrate_orientation(L[0], xi[:-1], h[:-1], dt), atol=1e-8)  # (15)
    np.testing.assert_allclose(sol.x[0], state_on_plan(ref).vector(), atol=1e-9)


def test_constraints_hold(solved):
    ref, sol = solved
    contact = ref.contact
    beta = sol.beta
    assert beta.min() >= -1e-6  # (6d)
    np.testing.assert_allclose(beta[~contact[:-1]], 0.0, atol=1e-6)  # no force without contact
    f = np.einsum("ij,kpj->kpi", pyramid_edges(CONFIG.friction), beta)
    assert np.linalg.norm(f, axis=2).max() <= CONFIG.f_max + 1e-6  # (6e)
    steps = np.diff(sol.rho, axis=0)
    staying = contact[:-1] & contact[1:]
    np.testing.assert_allclose(steps[staying], 0.0, atol=1e-8)  # (5d) no slip
    assert np.abs(steps).max() <= CONFIG.swing_step + 1e-8  # (5d) step size
    assert np.abs(sol.rho[contact][..., 2]).max() < 1e-3  # on the ground (penalty)
    xi = np.linalg.norm(sol.r[:, None, :] - sol.rho, axis=2)
    assert xi.min() >= CONFIG.xi_min - 1e-3  # (5e) (penalty)


def test_in_flight_momentum_is_conserved(mpc, library):
    ref = PlanReference(library.trajectory("in_place"), 0.0, CONFIG, mpc.dynamics.inertia).window(0.76)
    sol = mpc.solve(state_on_plan(ref), ref)
    flight = ~ref.contact.any(axis=1)
    assert flight[:10].all()
    k = np.flatnonzero(~flight)[0]
    np.testing.assert_allclose(sol.h[:k], np.tile(sol.h[0], (k, 1)), atol=1e-9)


def test_srbm_is_the_same_code_path_with_constant_inertia(kuavo, library):
    config = MpcConfig(inertia=InertiaModelConfig(model="srbm"))
    srbm = IpoptMpc(config, kuavo)
    assert srbm.dynamics.inertia.is_constant
    ref = PlanReference(library.trajectory("in_place"), 0.0, config, srbm.dynamics.inertia).window(1.05)
    sol = srbm.solve(state_on_plan(ref), ref)
    assert sol.stats["status"] == "Solve_Succeeded"
    I_nom = srbm.dynamics.inertia.I_nominal
    np.testing.assert_allclose(np.diff(sol.L, axis=0), (np.linalg.solve(I_nom, sol.h[:-1].T).T) * config.dt, atol=1e-9)


def test_bad_inputs_are_rejected(mpc, library):
    ref = PlanReference(library.trajectory("in_place"), 0.0, CONFIG, mpc.dynamics.inertia).window(0.3)
    good = state_on_plan(ref)
    bad_state = MpcState(r=np.array([np.nan, 0, 0.6]), rd=good.rd, h=good.h, L=good.L, rho=good.rho)
    with pytest.raises(MpcInputError, match="non-finite initial state"):
        mpc.solve(bad_state, ref)
    with pytest.raises(MpcInputError, match="expected 24"):
        mpc.solve(MpcState(r=good.r, rd=good.rd, h=good.h, L=good.L, rho=good.rho[:3]), ref)
    empty = MpcReference(r=np.zeros((0, 3)), rd=ref.rd, h=ref.h, rho=ref.rho, contact=ref.contact, L_final=ref.L_final)
    with pytest.raises(MpcInputError, match="empty reference"):
        mpc.solve(good, empty)
