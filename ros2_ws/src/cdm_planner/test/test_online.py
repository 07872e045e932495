"""Run-time planning: command validation, warm starts from the library, placement in the world."""

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from cdm_planner.kinodynamic import PlannerConfig, PlanningFailed, touchdown_state
from cdm_planner.library import TrajectoryLibrary, source_library_dir
from cdm_planner.online import (
    CommandRejected,
    OnlinePlanner,
    ballistic_flight_duration,
    place_in_world,
    validate_command,
)
from cdm_planner.verification import verify


@pytest.fixture(scope="module")
def online():
    return OnlinePlanner(TrajectoryLibrary.load(source_library_dir()))


@pytest.mark.parametrize(
    ("vx", "vy", "match"),
    [
        (float("nan"), 0.0, "non-finite"),
        (1.0, float("inf"), "non-finite"),
        (-0.5, 0.0, "outside the supported range"),
        (2.5, 0.0, r"\[0, 2.0\]"),
        (1.0, 0.3, "sideways"),
    ],
)
def test_bad_commands_are_rejected_with_the_reason(vx, vy, match):
    with pytest.raises(CommandRejected, match=match):
        validate_command(vx, vy)


@pytest.mark.parametrize(
    ("vx", "rise", "match"),
    [
        (0.0, float("nan"), "non-finite apex rise"),
        (1.0, 0.15, "a forward jump's apex is free"),
        (0.0, -0.1, "must be positive"),
    ],
)
def test_bad_apex_rises_are_rejected_with_the_reason(vx, rise, match):
    with pytest.raises(CommandRejected, match=match):
        validate_command(vx, 0.0, apex_rise=rise)


@pytest.mark.parametrize("rise", [0.05, 0.3])
def test_an_apex_rise_outside_the_library_is_rejected(online, rise):
    with pytest.raises(CommandRejected, match=r"outside the library's in-place range \[0.1, 0.26\] m"):
        online.spec_for(0.0, 0.0, rise)


def test_an_apex_rise_picks_the_in_place_jump_and_its_flight(online):
    in_place = [e.spec for e in online.library.entries if e.spec.apex_rise is not None]
    assert [s.name for s in in_place] == ["in_place", "in_place_0.2", "in_place_0.24", "in_place_0.26"]
    for spec in in_place:  # the library's pairs are the ballistic ones
        assert ballistic_flight_duration(spec.apex_rise, spec.dt) == pytest.approx(spec.flight_duration, abs=1e-12)
        assert online.spec_for(0.0, 0.0, spec.apex_rise) == spec
    assert online.spec_for(0.0) == in_place[0]  # linear.z = 0: the default in-place jump
    spec = online.spec_for(0.0, 0.0, 0.15)
    assert (spec.apex_rise, spec.flight_duration) == (0.15, pytest.approx(0.35, abs=1e-12))
    assert spec.launch_duration == in_place[0].launch_duration and spec.name == "in_place_0.150"


@pytest.mark.slow
def test_an_apex_rise_between_the_entries_converges_from_the_nearest(online):
    """0.15 m, between in_place and in_place_0.2: the nearest entry's primal values seed a cold
    solve (this round: 19 iterations from in_place), without the fallback to IPOPT's own start."""
    tr = online.plan(0.0, 0.0, 0.15)
    s = tr.stats
    assert s["status"] == "Solve_Succeeded" and "fallback" not in s, s
    assert s["library_entry"] == "in_place"
    v = verify(tr, online.planner.kuavo, PlannerConfig())
    assert v.apex_rise_error <= 0.02 * 0.15
    assert max(v.linear_dynamics, v.angular_dynamics, v.configuration, v.momentum, v.com, v.contact_points) <= 1e-6
    assert v.torque_ratio <= PlannerConfig().torque_fraction + 1e-6


def test_command_picks_the_jump(online):
    assert online.spec_for(0.0).apex_rise is not None  # in place
    spec = online.spec_for(1.25)
    assert spec.apex_rise is None and spec.takeoff_velocity_x == 1.25
    assert online.library.nearest(spec).spec.name in ("forward_1.0", "forward_1.5")


@pytest.mark.slow
@pytest.mark.parametrize("velocity", [0.25, 0.75, 1.25, 1.75])
def test_warm_start_from_the_nearest_entry_converges(online, velocity):
    """Converges warm, without the cold fallback (cdm_planner/README.md: with the takeoff knot's
    force at zero and the torso-orientation cost 1.75 m/s converges warm again)."""
    tr = online.plan(velocity)
    s = tr.stats
    print(f"\n{velocity} m/s from {s['library_entry']}: {s['iterations']} iterations, {s['wall_time_s']:.2f} s")
    assert s["status"] == "Solve_Succeeded"
    assert s["warm_started"] and "fallback" not in s
    v = verify(tr, online.planner.kuavo, PlannerConfig())
    assert v.takeoff_velocity_error <= 0.02 * velocity
    assert max(v.linear_dynamics, v.angular_dynamics, v.configuration, v.momentum, v.com, v.contact_points) <= 1e-6
    assert v.torque_ratio <= PlannerConfig().torque_fraction + 1e-6


class WarmFails:
    """A planner stand-in whose warm starts fail and whose cold starts return the given trajectory."""

    def __init__(self, trajectory, cold_fails=False):
        self.trajectory, self.cold_fails, self.calls = trajectory, cold_fails, []

    def solve(self, spec, initial_guess=None, cold=False):
        self.calls.append("warm" if initial_guess is not None and not cold else "cold")
        if initial_guess is not None or self.cold_fails:
            raise PlanningFailed(f"{spec.name}: IPOPT Infeasible_Problem_Detected after 3 iterations")
        return dataclasses.replace(self.trajectory, stats={"status": "Solve_Succeeded"})


def test_a_failed_warm_start_falls_back_to_a_cold_start(online):
    stand_in = WarmFails(online.library.trajectory("forward_1.0"))
    tr = OnlinePlanner(online.library, stand_in).plan(1.1)
    assert stand_in.calls == ["warm", "cold"]
    assert "Infeasible_Problem_Detected" in tr.stats["fallback"] and tr.stats["library_entry"] == "forward_1.0"


def test_when_both_starts_fail_the_error_says_so(online):
    stand_in = WarmFails(online.library.trajectory("forward_1.0"), cold_fails=True)
    with pytest.raises(PlanningFailed, match=r"warm start: .*; cold start: "):
        OnlinePlanner(online.library, stand_in).plan(1.1)


def test_place_in_world_is_a_rigid_motion(online, kuavo=None):
    tr = online.library.trajectory("forward_1.0")
    yaw = 0.7
    placed = place_in_world(tr, np.array([1.5, -2.0]), yaw)
    kuavo = online.planner.kuavo
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    for k in (0, 15, len(tr.t) - 1):
        pin.computeCentroidalMomentum(model, data, placed.q[k], placed.v[k])
        np.testing.assert_allclose(data.com[0], placed.r[k], atol=1e-9)
        np.testing.assert_allclose(data.hg.linear, kuavo.total_mass * placed.rd[k], atol=1e-6)
        np.testing.assert_allclose(data.hg.angular, placed.h[k], atol=1e-6)
        pin.framesForwardKinematics(model, data, placed.q[k])
        rho = np.array([data.oMf[i].translation for i in kuavo.contact_frame_ids])
        np.testing.assert_allclose(rho, placed.rho[k], atol=1e-9)
    heading = placed.r[-1, :2] - placed.r[0, :2]
    assert math.atan2(heading[1], heading[0]) == pytest.approx(yaw, abs=1e-6)
    np.testing.assert_allclose(np.linalg.norm(placed.f, axis=2), np.linalg.norm(tr.f, axis=2), atol=1e-9)


# -- chained jumps: a command during a jump bounces from its landing ----------------------------


@pytest.mark.slow
def test_a_chained_command_from_a_library_touchdown_is_the_library_entry(online):
    """From forward_0.5's touchdown at 0.5 m/s, the re-solve is chained_0.5 (solved from the
    same start), with knot 0 the touchdown state and the chained schedule."""
    before = online.library.trajectory("forward_0.5")
    tr = online.plan_chained(0.5, before)
    entry = online.library.trajectory("chained_0.5")
    assert tr.spec.start_from == "forward_0.5" and tr.stats["library_entry"] == "chained_0.5"
    assert "fallback" not in tr.stats
    assert (tr.spec.launch_duration, tr.spec.flight_duration) == (
        entry.spec.launch_duration,
        entry.spec.flight_duration,
    )
    q0, v0 = touchdown_state(before)
    np.testing.assert_allclose(tr.q[0], q0, atol=1e-9)
    np.testing.assert_allclose(tr.v[0], v0, atol=1e-9)
    print(f"\nmax |Δq| against chained_0.5: {np.abs(tr.q - entry.q).max():.2e}, {tr.stats['iterations']} iterations")
    np.testing.assert_allclose(tr.q, entry.q, atol=1e-4)
    np.testing.assert_allclose(tr.rd, entry.rd, atol=1e-4)


@pytest.mark.slow
def test_a_run_of_chained_jumps_re_solves_from_each_touchdown(online):
    """1.0 m/s after a re-solved 0.75 m/s jump, then 1.0 m/s again after that one: each starts
    at the touchdown of the plan before it and meets the takeoff target and Eq. (7)'s constraints."""
    first = online.plan_chained(1.0, online.plan(0.75))
    second = online.plan_chained(1.0, first)
    assert first.spec.start_from == "forward_0.750"
    assert second.spec.name == second.spec.start_from == "chained_1.000"
    for before, tr in ((None, first), (first, second)):
        if before is not None:
            q0, v0 = touchdown_state(before)
            np.testing.assert_allclose(tr.q[0], q0, atol=1e-9)
            np.testing.assert_allclose(tr.v[0], v0, atol=1e-9)
        v = verify(tr, online.planner.kuavo, PlannerConfig())
        print(f"\n{tr.spec.name} after {tr.spec.start_from}: {tr.stats['iterations']} iterations")
        assert v.takeoff_velocity_error <= 0.02
        assert max(v.linear_dynamics, v.angular_dynamics, v.configuration, v.momentum, v.com, v.contact_points) <= 1e-6


def test_the_chained_schedule_follows_the_landing_it_starts_from(online):
    """Among chained entries of one speed, the one whose start moves like the landing."""
    lib = online.library
    after_2 = lib.trajectory("chained_2.0")
    after_15 = lib.trajectory("forward_1.5")
    assert online._chained_entry(1.5, after_2.rd[after_2.spec.touchdown_knot, 0]).spec.name == "chained_1.5_after_2.0"
    assert online._chained_entry(1.5, after_15.rd[after_15.spec.touchdown_knot, 0]).spec.name == "chained_1.5"
    assert online._chained_entry(1.2, 0.0).spec.name == "chained_1.0"


def test_commands_that_cannot_follow_a_landing_are_rejected(online):
    before = online.library.trajectory("forward_1.0")
    with pytest.raises(CommandRejected, match="in-place jump starts from standing"):
        online.plan_chained(0.0, before)
    with pytest.raises(CommandRejected, match="outside the supported range"):
        online.plan_chained(2.5, before)
    standing = dataclasses.replace(before, stance=np.ones_like(before.stance))
    with pytest.raises(CommandRejected, match="no flight"):
        online.plan_chained(1.0, standing)


def test_a_library_chained_jump_is_the_stored_entry_on_the_touchdown_feet(online):
    """Real-time chaining: the stored entry, unsolved, its knot-0 feet on the touchdown feet of
    the plan before it; after the entry it was solved from, the entry itself."""
    lib = online.library
    after_start = online.library_chained(1.0, lib.trajectory("forward_1.0"))
    entry = lib.trajectory("chained_1.0")
    assert entry.spec.start_from == "forward_1.0"
    assert after_start.spec == entry.spec and after_start.stats["iterations"] == 0
    assert after_start.stats["library_entry"] == "chained_1.0"
    np.testing.assert_allclose(after_start.q, entry.q, atol=1e-12)
    np.testing.assert_allclose(after_start.rho, entry.rho, atol=1e-12)
    # a run at one speed: chained_1.0 after itself starts a cycle further on
    again = online.library_chained(1.0, after_start)
    k = after_start.spec.touchdown_knot
    np.testing.assert_allclose(again.rho[0, :, 0:2].mean(axis=0), after_start.rho[k, :, 0:2].mean(axis=0), atol=1e-12)
    step = after_start.rho[k, :, 0].mean() - after_start.rho[0, :, 0].mean()
    assert step > 0.1
    np.testing.assert_allclose(again.q[:, 0], entry.q[:, 0] + step, atol=1e-12)  # moved, not changed
    np.testing.assert_allclose(again.q[:, 1:], entry.q[:, 1:], atol=1e-12)
    np.testing.assert_allclose(again.f, entry.f, atol=1e-12)
    # the schedule follows the landing, as plan_chained's does; in place and no flight are refused
    assert online.library_chained(1.5, lib.trajectory("chained_2.0")).spec.name == "chained_1.5_after_2.0"
    with pytest.raises(CommandRejected, match="in-place jump starts from standing"):
        online.library_chained(0.0, entry)
    with pytest.raises(CommandRejected, match="no flight"):
        online.library_chained(1.0, dataclasses.replace(entry, stance=np.ones_like(entry.stance)))


class FinerTwin(TrajectoryLibrary):
    """The source library and one more chained entry, ``chained_2.0`` again on 25 ms knots
    (its stored arrays stand in for the solution: only the choice is tested)."""

    TWIN = "chained_2.0_fine"

    def __init__(self, first: bool) -> None:
        lib = TrajectoryLibrary.load(source_library_dir())
        original = lib.entry("chained_2.0")
        twin = dataclasses.replace(original, spec=dataclasses.replace(original.spec, name=self.TWIN, dt=0.025))
        entries = (twin, *lib.entries) if first else (*lib.entries, twin)
        super().__init__(lib.directory, entries, lib.index)

    def trajectory(self, name: str):
        return super().trajectory("chained_2.0" if name == self.TWIN else name)


@pytest.mark.parametrize("first", [True, False])
def test_a_tie_in_velocity_and_start_speed_goes_to_the_finer_knots(first):
    """``chained_2.0`` and a twin on 25 ms knots both start from ``forward_1.5``'s touchdown:
    the twin is taken wherever it is listed; the rest of the chain is unchanged."""
    lib = FinerTwin(first)
    online = OnlinePlanner(lib)
    after = online.library_chained(2.0, lib.trajectory("forward_1.5"))
    assert after.stats["library_entry"] == FinerTwin.TWIN
    assert online.library_chained(1.5, lib.trajectory("forward_1.5")).stats["library_entry"] == "chained_1.5"
    assert online.library_chained(1.5, lib.trajectory("chained_2.0")).spec.name == "chained_1.5_after_2.0"


class SeedFails:
    """A planner stand-in for chained solves: the first seed (or every seed) fails."""

    def __init__(self, trajectory, fail_first=True, fail_all=False):
        self.trajectory, self.fail_first, self.fail_all, self.calls = trajectory, fail_first, fail_all, 0

    def solve(self, spec, initial_guess=None, start=None, cold=False):
        assert cold and initial_guess is not None and start is not None
        self.calls += 1
        if self.fail_all or (self.fail_first and self.calls == 1):
            raise PlanningFailed(f"{spec.name}: IPOPT Maximum_Iterations_Exceeded after 3000 iterations")
        return dataclasses.replace(self.trajectory, spec=spec, stats={"status": "Solve_Succeeded"})


def test_a_failed_chained_seed_falls_back_to_the_jump_from_standing(online):
    before = online.library.trajectory("forward_1.0")
    stand_in = SeedFails(online.library.trajectory("chained_1.0"))
    tr = OnlinePlanner(online.library, stand_in).plan_chained(1.0, before)
    assert stand_in.calls == 2 and tr.stats["library_entry"] == "forward_1.0"
    assert "seeded with chained_1.0" in tr.stats["fallback"]
    with pytest.raises(PlanningFailed, match=r"seeded with chained_1.0: .*; seeded with forward_1.0: "):
        OnlinePlanner(online.library, SeedFails(before, fail_all=True)).plan_chained(1.0, before)


@pytest.mark.slow
def test_warm_up_with_chained_builds_the_chained_solver(online):
    planner = OnlinePlanner(online.library)
    planner.warm_up(chained=True)
    tr = planner.plan_chained(1.5, online.library.trajectory("forward_1.5"))
    assert tr.stats["solver_setup"] is False and tr.stats["status"] == "Solve_Succeeded", tr.stats
