"""Eq. (7) solves for the in-place jump and a 1 m/s forward jump; the solutions satisfy Eq. (5)-(6).

Each property is checked on both solutions, kinematics with Pinocchio itself.
"""

import numpy as np
import pinocchio as pin
import pytest

from cdm_planner.jumps import FORWARD, IN_PLACE
from cdm_planner.kinodynamic import GRAVITY, KinodynamicPlanner, pyramid_edges

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def planner():
    return KinodynamicPlanner()


@pytest.fixture(scope="module", params=[IN_PLACE, FORWARD[1]], ids=lambda s: s.name)
def solved(request, planner):
    return planner, planner.solve(request.param)


def test_converges(solved):
    _, tr = solved
    assert tr.stats["status"] == "Solve_Succeeded"
    print(f"\n{tr.spec.name}: {tr.stats['iterations']} IPOPT iterations, {tr.stats['solve_time_s']:.1f} s")


def test_dynamics_residuals(solved):
    planner, tr = solved
    m, dt = planner.mass, tr.spec.dt
    force = tr.f.sum(axis=1)
    np.testing.assert_allclose(m * tr.rdd, force + m * np.array([0, 0, -GRAVITY]), atol=1e-6)  # (6b)
    moment = np.einsum("kpi->ki", np.cross(tr.rho - tr.r[:, None, :], tr.f))
    np.testing.assert_allclose(tr.hd, moment, atol=1e-6)  # (6a)
    np.testing.assert_allclose(tr.rd[1:], tr.rd[:-1] + tr.rdd[:-1] * dt, atol=1e-6)
    np.testing.assert_allclose(tr.h[1:], tr.h[:-1] + tr.hd[:-1] * dt, atol=1e-6)


def test_kinematics_match_pinocchio(solved):
    """(5a)-(5c) checked with Pinocchio itself on the solution."""
    planner, tr = solved
    model, data = planner.kuavo.pin_model, planner.kuavo.create_pin_data()
    for k in range(len(tr.t)):
        q = tr.q[k].copy()
        hg = pin.computeCentroidalMomentum(model, data, q, tr.v[k])
        np.testing.assert_allclose(hg.linear, planner.mass * tr.rd[k], atol=1e-6)
        np.testing.assert_allclose(hg.angular, tr.h[k], atol=1e-6)
        np.testing.assert_allclose(data.com[0], tr.r[k], atol=1e-6)
        pin.framesForwardKinematics(model, data, q)
        rho = np.array([data.oMf[i].translation for i in planner.kuavo.contact_frame_ids])
        np.testing.assert_allclose(rho, tr.rho[k], atol=1e-6)


def test_contact_constraints(solved):
    planner, tr = solved
    S = tr.stance
    assert np.all(tr.beta >= -1e-5)  # [N]: IPOPT relaxes bounds by 1e-8 of the scaled variable (m g units)
    np.testing.assert_allclose(tr.f[~S], 0.0, atol=1e-6)  # no force in flight
    assert np.linalg.norm(tr.f, axis=2).max() <= 2000.0 + 1e-6  # (6e)
    edges = pyramid_edges(planner.config.friction)
    np.testing.assert_allclose(tr.f, np.einsum("ij,kpj->kpi", edges, tr.beta), atol=1e-9)  # (6c)
    fx, fy, fz = np.abs(tr.f[..., 0]), np.abs(tr.f[..., 1]), tr.f[..., 2]
    assert np.all(fx + fy <= planner.config.friction * fz + 1e-5)  # inside the pyramid (same tolerance)
    for k in range(1, len(S)):
        if S[k] and S[k - 1]:
            np.testing.assert_allclose(tr.rho[k], tr.rho[k - 1], atol=1e-6)  # (5d) no sliding
    np.testing.assert_allclose(tr.rho[S][..., 2], 0.0, atol=1e-6)
    xi = np.linalg.norm(tr.r[:, None, :] - tr.rho, axis=2)
    assert xi.min() >= 0.4 - 1e-6  # (5e)


def test_joint_limits_and_target(solved):
    planner, tr = solved
    joints = tr.q[:, planner.kuavo.pin_q_index]
    assert np.all(joints >= planner.kuavo.position_lower - 1e-6)
    assert np.all(joints <= planner.kuavo.position_upper + 1e-6)
    spec = tr.spec
    k = spec.takeoff_knot
    if spec.apex_rise is not None:
        apex = tr.r[k, 2] - tr.r[0, 2] + tr.rd[k, 2] ** 2 / (2 * GRAVITY)
        assert apex == pytest.approx(spec.apex_rise, rel=0.02)
    assert tr.rd[k, 0] == pytest.approx(spec.takeoff_velocity_x, abs=0.02 * max(spec.takeoff_velocity_x, 0.1))
    np.testing.assert_allclose(np.linalg.norm(tr.q[:, 3:7], axis=1), 1.0, atol=1e-9)


def test_warm_start_from_a_neighbour_converges_fast(planner):
    """Re-solving for a new takeoff velocity from the 1 m/s solution (primal and dual) takes few iterations."""
    import dataclasses

    base = planner.solve(FORWARD[1])
    for v in (0.75, 1.25):
        spec = dataclasses.replace(FORWARD[1], name=f"forward_{v}", takeoff_velocity_x=v)
        tr = planner.solve(spec, initial_guess=base)
        assert tr.stats["status"] == "Solve_Succeeded" and tr.stats["warm_started"]
        assert tr.stats["iterations"] < 50, tr.stats
        assert tr.rd[spec.takeoff_knot, 0] == pytest.approx(v, rel=0.02)
        print(f"\nwarm {v} m/s from 1.0 m/s: {tr.stats['iterations']} iterations, {tr.stats['solve_time_s']:.2f} s")
