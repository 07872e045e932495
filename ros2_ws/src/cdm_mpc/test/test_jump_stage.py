"""The MPC stage of the jumping loop: references and warm starts switched by the supervisor's phase."""

import numpy as np
import pytest

from cdm_mpc.fast_solver import FastMpc
from cdm_mpc.jump_stage import JumpMpc, grounded, plan_channels
from cdm_mpc.problem import MpcConfig, MpcInputError, MpcState
from cdm_mpc.reference import LandingReference, PlanReference
from cdm_planner.library import TrajectoryLibrary
from cdm_planner.supervisor import PhaseState


@pytest.fixture(scope="module")
def setup():
    config = MpcConfig()
    mpc = FastMpc(config)
    plan = TrajectoryLibrary.load().trajectory("in_place")
    return config, mpc, plan


def state_at(reference, k=0):
    return MpcState(r=reference.r[k], rd=reference.rd[k], h=reference.h[k], L=reference.L[k], rho=reference.rho[k])


def phase(name, jump_id=1, t_start=0.5, shift=0.0):
    return PhaseState(0.0, name, np.array([True, True]), jump_id=jump_id, t_start=t_start, shift=shift)


def test_launch_and_flight_track_the_plan_retimed_by_the_shift(setup):
    config, mpc, plan = setup
    stage = JumpMpc(mpc, anchor=False)  # the feet stand where the plan starts (to rounding)
    plan_reference = PlanReference(plan, 0.5, config, mpc.dynamics.inertia)
    state = state_at(plan_reference.window(0.6))
    window = stage.window(0.6, state, phase("launch"), plan)
    np.testing.assert_array_equal(window.r, plan_reference.window(0.6).r)
    shifted = stage.window(1.25, state, phase("flight", shift=0.03), plan)
    np.testing.assert_array_equal(shifted.r, plan_reference.window(1.22).r)  # plan time = t − shift
    np.testing.assert_array_equal(shifted.contact, plan_reference.window(1.22).contact)


def test_a_new_jump_is_anchored_where_the_feet_stand(setup):
    config, mpc, plan = setup
    reference = PlanReference(plan, 0.5, config, mpc.dynamics.inertia)
    state = state_at(reference.window(0.5))
    offset = np.array([-0.12, 0.04, 0.0])  # the robot landed 12 cm short of where this plan starts
    moved = MpcState(r=state.r + offset, rd=state.rd, h=state.h, L=state.L, rho=state.rho + offset)
    window = JumpMpc(mpc).window(0.6, moved, phase("launch"), plan)
    np.testing.assert_allclose(window.r, reference.window(0.6).r + offset, atol=1e-12)
    np.testing.assert_allclose(window.rho, reference.window(0.6).rho + offset, atol=1e-12)
    np.testing.assert_array_equal(window.contact, reference.window(0.6).contact)


def test_touchdown_switches_to_standing_up_where_the_robot_landed(setup):
    config, mpc, plan = setup
    stage = JumpMpc(mpc)
    landed = MpcState(
        r=np.array([0.02, 0.01, 0.55]), rd=np.zeros(3), h=np.zeros(3), L=np.zeros(3),
        rho=PlanReference(plan, 0.5, config, mpc.dynamics.inertia).window(2.0).rho[0],
    )  # fmt: skip
    first = stage.window(1.3, landed, phase("landing"), plan)
    assert isinstance(stage.landing, LandingReference)
    assert first.contact.all() and np.allclose(first.r[0], landed.r)
    assert first.r[-1, 2] == pytest.approx(plan.r[-1, 2])  # stands up to the plan's final height
    # ... over the centre of the feet as the plan stands (not above the touchdown point)
    p_xy_stand = plan.r[-1, :2] - plan.rho[-1, :, :2].mean(axis=0)
    assert np.linalg.norm(p_xy_stand) > 0.005  # the in-place plan ends with the CoM 7 mm ahead
    np.testing.assert_allclose(first.r[-1, :2], landed.rho[:, :2].mean(axis=0) + p_xy_stand, atol=1e-12)
    np.testing.assert_allclose(np.diff(first.r, axis=0) / config.dt, (first.rd[1:] + first.rd[:-1]) / 2, atol=2e-3)
    # the landing reference is fixed at the touchdown tick: a later tick shifts along it
    later = stage.window(1.4, landed, phase("landing"), plan)
    np.testing.assert_allclose(later.r[0], first.r[10], atol=1e-12)


def test_points_in_contact_start_on_the_ground(setup):
    """A heel still 3.4 cm up as the toes touch down is solved as if on the ground: the MPC may
    not move a point in contact, and its ground penalty would otherwise hold the height over
    the whole horizon."""
    config, mpc, plan = setup
    reference = PlanReference(plan, 0.5, config, mpc.dynamics.inertia)
    state = state_at(reference.window(2.0))
    heels_up = state.rho.copy()
    heels_up[[0, 2], 2] = 0.034  # kuavo.contact_frames: l_heel, l_toe, r_heel, r_toe
    raised = MpcState(r=state.r, rd=state.rd, h=state.h, L=state.L, rho=heels_up)
    contact = np.array([True, True, False, True])
    put = grounded(raised, contact)
    assert put.rho[0, 2] == 0.0 and put.rho[2, 2] == 0.034  # r_heel is not in contact: unchanged
    np.testing.assert_array_equal(put.rho[:, 0:2], heels_up[:, 0:2])
    assert raised.rho[0, 2] == 0.034  # the input is not modified
    assert grounded(raised, np.zeros(4, dtype=bool)) is raised
    on_ground, _ = JumpMpc(mpc).solve(2.1, state, phase("landing"), plan)
    lifted, _ = JumpMpc(mpc).solve(2.1, raised, phase("landing"), plan)
    np.testing.assert_allclose(lifted.u, on_ground.u, atol=1e-9)


def test_a_new_jump_solves_cold_and_later_ticks_warm(setup):
    config, mpc, plan = setup
    stage = JumpMpc(mpc, iterations=1, cold_iterations=10)
    reference = PlanReference(plan, 0.5, config, mpc.dynamics.inertia)
    first, window = stage.solve(0.5, state_at(reference.window(0.5)), phase("launch"), plan)
    assert first.stats["iterations"] > 1
    second, _ = stage.solve(0.51, state_at(reference.window(0.51)), phase("launch"), plan)
    assert second.stats["iterations"] == 1
    assert stage.previous is second
    third, _ = stage.solve(0.5, state_at(reference.window(0.5)), phase("launch", jump_id=2), plan)
    assert third.stats["iterations"] > 1  # another jump: cold again
    channels, meta = plan_channels(mpc, first, window.contact, 0.5, jump_id=1)
    n = config.knots + 1
    assert meta["kind"] == "mpc_plan" and meta["state_stamp"] == 0.5 and meta["jump_id"] == 1
    assert {k: v.shape for k, v in channels.items()} == {
        "t": (n, 1), "stance": (n, 4), "r": (n, 3), "rd": (n, 3), "h": (n, 3), "L": (n, 3), "rho": (n, 12),
        "f": (n, 12),
    }  # fmt: skip
    # the forces are the friction-pyramid coefficients through the edges; the last knot holds the last input
    f = np.einsum("ij,kpj->kpi", mpc.dynamics.edges, first.beta)
    np.testing.assert_allclose(channels["f"][:-1], f.reshape(-1, 12))
    np.testing.assert_array_equal(channels["f"][-1], channels["f"][-2])
    # a plan's window carries the plan's torso orientation on to /mpc/plan; the landing's has none
    with_torso, _ = plan_channels(mpc, first, window.contact, 0.5, window.quat_WB, jump_id=1)
    np.testing.assert_array_equal(with_torso["quat_WB"], window.quat_WB)
    assert LandingReference(state_at(reference.window(0.5)), 1.3, 0.6, config).window(1.3).quat_WB is None


def test_a_plan_window_slerps_the_plans_torso_orientation(setup):
    """At the planner's knots the window's quat_WB is the plan's base quaternion; between them
    (10 ms of a 50 ms knot) the slerp, with the reference's Δt; held past the plan's end."""
    import pinocchio as pin

    from kuavo_description.model import pitch_deg

    config, mpc, _ = setup
    plan = TrajectoryLibrary.load().trajectory("chained_1.5")  # its launch pitches the torso to +25°
    reference = PlanReference(plan, 0.5, config, mpc.dynamics.inertia)
    window = reference.window(0.5)
    window.validate(config.knots)
    knots = np.arange(0, config.knots + 1, round(plan.spec.dt / config.dt))
    np.testing.assert_allclose(
        np.abs(np.sum(window.quat_WB[knots] * plan.q[: knots.size, 3:7], axis=1)), 1.0, atol=1e-12
    )
    q0, q1 = (pin.Quaternion(plan.q[k, 6], *plan.q[k, 3:6]) for k in (4, 5))
    np.testing.assert_allclose(np.abs(window.quat_WB[22] @ q0.slerp(0.4, q1).coeffs()), 1.0, atol=1e-12)
    assert abs(pitch_deg(window.quat_WB).max() - pitch_deg(plan.q[:, 3:7]).max()) < 0.5
    np.testing.assert_array_equal(reference.window(10.0).quat_WB[0], reference.quat_WB[-1])


def test_without_a_current_jump_there_is_nothing_to_track(setup):
    config, mpc, plan = setup
    idle = PhaseState(1.0, "stance", np.array([True, True]))
    reference = PlanReference(plan, 0.5, config, mpc.dynamics.inertia)
    with pytest.raises(MpcInputError, match="no jump is current"):
        JumpMpc(mpc).solve(1.0, state_at(reference.window(0.5)), idle, plan)
