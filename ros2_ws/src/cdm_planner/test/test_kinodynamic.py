"""A cold Eq. (7) solve converges, passes the independent checks and reproduces the stored library entry."""

import dataclasses

import numpy as np
import pytest

from cdm_planner.jumps import FORWARD
from cdm_planner.kinodynamic import KinodynamicPlanner, PlannerConfig, PlanningFailed
from cdm_planner.library import TrajectoryLibrary, source_library_dir
from cdm_planner.verification import verify

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def planner():
    return KinodynamicPlanner()


@pytest.fixture(scope="module")
def cold(planner):
    return planner.solve(FORWARD[1])


def test_cold_solve_converges_and_passes_the_checks(planner, cold):
    s = cold.stats
    print(
        f"\n{cold.spec.name}: {s['iterations']} IPOPT iterations, {s['wall_time_s']:.1f} s (setup {s['solver_setup']})"
    )
    assert s["status"] == "Solve_Succeeded" and not s["warm_started"]
    v = verify(cold, planner.kuavo, planner.config)
    assert (
        max(v.linear_dynamics, v.angular_dynamics, v.integration, v.configuration, v.momentum, v.com, v.contact_points)
        <= 1e-6
    )
    assert v.torque_ratio <= planner.config.torque_fraction + 1e-6
    assert v.takeoff_velocity_error <= 0.02


def test_the_solve_is_reproducible(cold):
    """IPOPT is deterministic: the same problem gives the stored library entry again."""
    stored = TrajectoryLibrary.load(source_library_dir()).trajectory(cold.spec.name)
    for name in ("q", "v", "r", "h", "f"):
        np.testing.assert_allclose(getattr(cold, name), getattr(stored, name), atol=1e-6, err_msg=name)


def test_a_joint_margin_keeps_the_plan_off_the_joint_stops(planner, cold):
    """``JumpSpec.joint_margin``: the stored forward_1.0 crouches its knees onto the URDF's
    −2.094 rad stop; with a 0.1 rad margin every joint keeps 0.1 rad from its stops, and the
    plan still meets its takeoff velocity (verify's ``joint_limit`` is against the margin)."""
    lower = planner.kuavo.position_lower
    knees = [planner.kuavo.pin_q_index[planner.kuavo.joint_names.index(n)] for n in ("l_knee_pitch", "r_knee_pitch")]
    assert cold.q[:, knees].min() < lower[[3, 8]].min() + 1e-3  # on the stop
    spec = dataclasses.replace(FORWARD[1], name="forward_1.0_margin", joint_margin=0.1)
    plan = planner.solve(spec)
    joints = plan.q[:, planner.kuavo.pin_q_index]
    print(
        f"\nknees at least {joints[:, [3, 8]].min():.3f} rad (stop {lower[3]:.3f}),",
        f"{plan.stats['iterations']} iterations",
    )
    assert plan.stats["status"] == "Solve_Succeeded"
    assert (joints >= lower + 0.1 - 1e-6).all() and (joints <= planner.kuavo.position_upper - 0.1 + 1e-6).all()
    v = verify(plan, planner.kuavo, planner.config)
    assert v.joint_limit <= 1e-6 and v.takeoff_velocity_error <= 0.02
    assert verify(cold, planner.kuavo, planner.config).joint_limit <= 1e-6  # margin 0: the range itself
    with pytest.raises(ValueError, match="joint_margin"):
        dataclasses.replace(spec, joint_margin=0.6)


def test_infeasible_targets_fail_loudly():
    """9 m/s is far beyond the robot: IPOPT gives up (here after 40 iterations) and the planner says so."""
    import dataclasses

    spec = dataclasses.replace(FORWARD[1], name="forward_9", takeoff_velocity_x=9.0)
    with pytest.raises(PlanningFailed, match="forward_9: IPOPT"):
        KinodynamicPlanner(PlannerConfig(max_iter=40)).solve(spec)


def test_a_chained_guess_starts_at_the_touchdown_and_keeps_the_templates_takeoff():
    from cdm_planner.jumps import JumpSpec
    from cdm_planner.kinodynamic import chained_guess, touchdown_state

    library = TrajectoryLibrary.load(source_library_dir())
    before, template = library.trajectory("forward_1.0"), library.trajectory("forward_1.5")
    spec = JumpSpec("chained", takeoff_velocity_x=1.5, launch_duration=0.4, start_from="forward_1.0")
    q0, v0 = touchdown_state(before)
    k = before.spec.touchdown_knot
    np.testing.assert_array_equal(q0, before.q[k])
    np.testing.assert_array_equal(v0, before.v[k])
    guess = chained_guess(template, spec, (q0, v0), before.rho[k])
    assert guess.q.shape == (spec.n_intervals + 1, 17) and guess.spec is spec
    np.testing.assert_array_equal(guess.q[0], q0)
    np.testing.assert_array_equal(guess.v[0], v0)
    shift = before.rho[k, :, 0].mean() - template.rho[template.spec.takeoff_knot - spec.takeoff_knot, :, 0].mean()
    # knot 8 is the template's takeoff knot 14, moved on the ground by the start's offset
    expected = template.r[template.spec.takeoff_knot] + [shift, 0, 0]
    np.testing.assert_allclose(guess.r[spec.takeoff_knot], expected, atol=1e-12)
    np.testing.assert_array_equal(guess.rd[spec.takeoff_knot], template.rd[template.spec.takeoff_knot])
    # past the template's end it holds its last knot
    np.testing.assert_array_equal(guess.beta[-1], template.beta[-1])


def test_a_chained_guess_samples_a_template_on_other_knots_at_the_specs_knot_times():
    """A 25 ms chained jump seeded with a 50 ms template: the template's takeoff lands on the
    spec's takeoff knot, knots between the template's are the linear mean (the base quaternion
    slerped, Pinocchio's slerp the oracle), and the ends hold."""
    import pinocchio as pin

    from cdm_planner.jumps import JumpSpec
    from cdm_planner.kinodynamic import chained_guess, touchdown_state

    library = TrajectoryLibrary.load(source_library_dir())
    before, template = library.trajectory("forward_1.5"), library.trajectory("forward_2.0")
    spec = JumpSpec("fine", takeoff_velocity_x=2.0, launch_duration=0.3, dt=0.025, start_from="forward_1.5")
    k = before.spec.touchdown_knot
    guess = chained_guess(template, spec, touchdown_state(before), before.rho[k])
    assert guess.q.shape == (spec.n_intervals + 1, 17) and guess.beta.shape == (spec.n_intervals + 1, 4, 4)
    np.testing.assert_array_equal(guess.q[0], before.q[k])
    shift = guess.r[spec.takeoff_knot] - template.r[template.spec.takeoff_knot]
    assert shift[2] == 0.0 and abs(shift[1]) < 1e-12
    np.testing.assert_allclose(guess.rd[spec.takeoff_knot], template.rd[template.spec.takeoff_knot], atol=1e-12)
    # one knot after the takeoff: halfway to the template's next knot
    kt, kg = template.spec.takeoff_knot, spec.takeoff_knot
    np.testing.assert_allclose(guess.rd[kg + 1], 0.5 * (template.rd[kt] + template.rd[kt + 1]), atol=1e-12)
    np.testing.assert_allclose(guess.q[kg + 2], template.q[kt + 1] + np.r_[shift, np.zeros(14)], atol=1e-12)
    a, b = (pin.Quaternion(template.q[kt + j, 3:7]) for j in (0, 1))  # from (x, y, z, w)
    expected = a.slerp(0.5, b).coeffs()  # (x, y, z, w)
    np.testing.assert_allclose(guess.q[kg + 1, 3:7] * np.sign(guess.q[kg + 1, 6] * expected[3]), expected, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(guess.q[1:, 3:7], axis=1), 1.0, atol=1e-12)
    # past the template's end it holds its last knot
    np.testing.assert_allclose(guess.beta[-1], template.beta[-1], atol=1e-12)
    with pytest.raises(ValueError):
        JumpSpec("bad", dt=float("nan"))


ITERATIONS_FROM_THE_SOLUTION = 15


def test_a_primal_guess_is_set_in_the_nlps_units():
    """A cold solve seeded with a primal guess (:func:`chained_guess`'s path) converts the guess's
    β from newtons to the NLP's units of m g: from the exact solution of forward_1.0 it
    converges in 10 IPOPT iterations, against 35 with β 338× too large (measured)."""
    import dataclasses

    from cdm_planner.kinodynamic import GRAVITY

    library = TrajectoryLibrary.load(source_library_dir())
    stored = library.trajectory("forward_1.0")
    planner = KinodynamicPlanner()
    again = planner.solve(stored.spec, initial_guess=stored, cold=True)
    assert again.stats["iterations"] <= ITERATIONS_FROM_THE_SOLUTION
    np.testing.assert_allclose(again.q, stored.q, atol=1e-6)
    scaled = dataclasses.replace(stored, beta=stored.beta * planner.mass * GRAVITY)
    assert (
        planner.solve(stored.spec, initial_guess=scaled, cold=True).stats["iterations"] > ITERATIONS_FROM_THE_SOLUTION
    )
