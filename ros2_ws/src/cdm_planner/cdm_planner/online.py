"""Run-time planning (Sec. IV-C): a commanded jump velocity → a re-solved Eq. (7) plan, placed where the robot stands.

ROS-free. The commanded takeoff velocity picks the library entry of the same
kind (v_x = 0: the in-place jumps; 0 < v_x ≤ 2 m/s: the forward jumps) nearest
in velocity (in place: in CoM apex rise); its primal and dual solution warm-start IPOPT on
the NLP of the command. The result is in the jump frame (standing at the origin,
facing +x) and :func:`place_in_world` moves it to the estimated base pose.

:meth:`OnlinePlanner.plan_chained` solves a command from the touchdown of a plan instead
(continuous jumping: the jump bounces from that landing into its launch);
:meth:`OnlinePlanner.library_chained` takes the library's chained entry as it is, for when
there is no time to solve.

Supported commands: v_x ∈ [0, 2] m/s forward (the span of Case 2's library),
v_y = 0 (the library has no sideways jumps), and for an in-place jump an apex rise
within the span of the library's in-place entries (0.10–0.20 m; 0: the first in-place
entry, ``in_place``). Anything else, or a non-finite value, raises
:class:`CommandRejected` with the reason.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from cdm_planner.jumps import JumpSpec
from cdm_planner.kinodynamic import (
    GRAVITY,
    KinodynamicPlanner,
    PlanningFailed,
    Trajectory,
    ground_shift,
    quat_mul_xyzw,
    solve_chained,
)
from cdm_planner.library import LibraryEntry, TrajectoryLibrary, nearest_spec

MAX_FORWARD_VELOCITY = 2.0  # [m/s] fastest library entry (Case 2)


class CommandRejected(ValueError):
    """A jump command outside what the planner supports; the message says which limit."""


def validate_command(
    velocity_x: float, velocity_y: float = 0.0, max_velocity: float = MAX_FORWARD_VELOCITY, apex_rise: float = 0.0
) -> None:
    """Raise :class:`CommandRejected` unless 0 ≤ v_x ≤ ``max_velocity``, v_y = 0 and the apex
    rise is 0 or (in place) positive, all finite. The apex rise's range is the library's: see
    :func:`command_spec`."""
    if not (math.isfinite(velocity_x) and math.isfinite(velocity_y)):
        raise CommandRejected(f"non-finite jump velocity ({velocity_x}, {velocity_y}) m/s")
    if not math.isfinite(apex_rise):
        raise CommandRejected(f"non-finite apex rise {apex_rise} m")
    if apex_rise != 0.0 and velocity_x != 0.0:
        raise CommandRejected(
            f"an apex rise ({apex_rise} m) is an in-place jump's target; a forward jump's apex is free, "
            "so linear.z must be 0 with linear.x > 0"
        )
    if apex_rise < 0.0:
        raise CommandRejected(f"apex rise {apex_rise} m must be positive (0: the default in-place jump)")
    if velocity_y != 0.0:
        raise CommandRejected(f"sideways jumps are not supported: linear.y = {velocity_y} m/s must be 0")
    if not 0.0 <= velocity_x <= max_velocity:
        raise CommandRejected(
            f"jump velocity {velocity_x} m/s outside the supported range [0, {max_velocity}] m/s "
            "(0: in place, > 0: forward)"
        )


def ballistic_flight_duration(apex_rise: float, dt: float) -> float:
    """The flight [s] whose ballistic CoM arc rises ``apex_rise`` [m], to the knot spacing ``dt``:
    rise = g T² / 8 (0.10 m: 0.3 s, 0.15 m: 0.35 s, 0.20 m: 0.4 s, the library's pairs).

    The apex is measured from the standing CoM height, the arc from the takeoff's; rounded to
    the knot, the formula gives the library's own pairs (tested)."""
    return round(math.sqrt(8.0 * apex_rise / GRAVITY) / dt) * dt


def in_place_specs(specs: Sequence[JumpSpec]) -> list[JumpSpec]:
    """The jumps from standing with an apex target, in their order."""
    return [s for s in specs if s.apex_rise is not None and s.start_from is None]


def command_spec(
    specs: Sequence[JumpSpec],
    velocity_x: float,
    velocity_y: float = 0.0,
    apex_rise: float = 0.0,
    max_velocity: float = MAX_FORWARD_VELOCITY,
) -> JumpSpec:
    """The jump a command asks for, from the library's ``specs`` (raises :class:`CommandRejected`).

    Forward (v_x > 0): the nearest forward jump from standing, at the commanded velocity.
    In place (v_x = 0): ``apex_rise`` 0 is the first in-place entry (``in_place``); a rise
    within the in-place entries' span is the nearest of them with that target and its
    ballistic flight (:func:`ballistic_flight_duration`), the entry itself at its own rise.
    Outside that span the planner has no seed known to converge, so the command is rejected.
    """
    validate_command(velocity_x, velocity_y, max_velocity, apex_rise)
    if velocity_x > 0.0:
        template = nearest_spec(specs, JumpSpec("command", takeoff_velocity_x=velocity_x))
        return dataclasses.replace(template, name=f"forward_{velocity_x:.3f}", takeoff_velocity_x=velocity_x)
    in_place = in_place_specs(specs)
    if apex_rise == 0.0:
        return in_place[0]
    low, high = min(s.apex_rise for s in in_place), max(s.apex_rise for s in in_place)
    if not low - 1e-9 <= apex_rise <= high + 1e-9:
        raise CommandRejected(
            f"apex rise {apex_rise} m outside the library's in-place range [{low:g}, {high:g}] m "
            f"(0: {in_place[0].name}, {in_place[0].apex_rise:g} m)"
        )
    template = nearest_spec(in_place, JumpSpec("command", apex_rise=apex_rise))
    if abs(template.apex_rise - apex_rise) <= 1e-9:
        return template
    return dataclasses.replace(
        template,
        name=f"in_place_{apex_rise:.3f}",
        apex_rise=apex_rise,
        flight_duration=ballistic_flight_duration(apex_rise, template.dt),
    )


def _yaw_rotation(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def place_in_world(trajectory: Trajectory, p_W_start: np.ndarray, yaw: float) -> Trajectory:
    """The jump started at ground point ``p_W_start`` (x, y) facing ``yaw``: a rotation about z and a shift.

    Positions (r, ρ, base position in q) are rotated and shifted; vectors (ṙ, r̈, h, ḣ, f)
    rotated; the base orientation pre-multiplied by the yaw; q̇ (base frame, joint
    rates) is unchanged. β stays in the jump frame, where f = Σ β v holds.
    """
    R = _yaw_rotation(yaw)
    shift = np.array([p_W_start[0], p_W_start[1], 0.0])
    q = trajectory.q.copy()
    q[:, 0:3] = q[:, 0:3] @ R.T + shift
    q_yaw = np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])
    q[:, 3:7] = quat_mul_xyzw(np.broadcast_to(q_yaw, q[:, 3:7].shape), q[:, 3:7])
    return dataclasses.replace(
        trajectory,
        q=q,
        r=trajectory.r @ R.T + shift,
        rd=trajectory.rd @ R.T,
        rdd=trajectory.rdd @ R.T,
        h=trajectory.h @ R.T,
        hd=trajectory.hd @ R.T,
        rho=trajectory.rho @ R.T + shift,
        f=trajectory.f @ R.T,
        stats=dict(trajectory.stats),
    )


class OnlinePlanner:
    """Library lookup + warm-started re-solve, the planner node's core.

    Args:
        library: the stored trajectory library.
        planner: the Eq. (7) planner (default: one with the library's configuration).
        max_velocity: largest forward command accepted [m/s].
    """

    def __init__(
        self,
        library: TrajectoryLibrary,
        planner: KinodynamicPlanner | None = None,
        max_velocity: float = MAX_FORWARD_VELOCITY,
    ) -> None:
        self.library = library
        self.planner = planner or KinodynamicPlanner()
        self.max_velocity = max_velocity
        self.specs = tuple(e.spec for e in library.entries)
        in_place = in_place_specs(self.specs)
        if not any(s.apex_rise is None for s in self.specs) or not in_place:
            raise ValueError(f"the library needs an in-place and a forward entry; it has {library.names}")
        self._in_place = in_place[0]

    def spec_for(self, velocity_x: float, velocity_y: float = 0.0, apex_rise: float = 0.0) -> JumpSpec:
        """The jump to solve for a command (:func:`command_spec` among the library's entries)."""
        return command_spec(self.specs, velocity_x, velocity_y, apex_rise, self.max_velocity)

    def plan(self, velocity_x: float, velocity_y: float = 0.0, apex_rise: float = 0.0) -> Trajectory:
        """Solve the commanded jump (:meth:`spec_for`) from the nearest library entry.

        A forward command, or an in-place one at an entry's own rise, warm-starts IPOPT from
        the entry's primal and dual values. An in-place command at another rise seeds a cold
        solve with the entry's primal values only: from the entry's multipliers the warm start
        did not converge in its 100 iterations at 0.12, 0.15 or 0.18 m, the primal seed takes
        9–19. Either way IPOPT's own initialisation is the fallback.

        Raises:
            CommandRejected: the command is outside the supported range.
            cdm_planner.kinodynamic.PlanningFailed: IPOPT converged neither from the library entry
                nor from its own initialisation (standing still at q*).
        """
        spec = self.spec_for(velocity_x, velocity_y, apex_rise)
        entry = self.library.nearest(spec)
        seed = self.library.trajectory(entry.spec.name)
        new_apex = spec.apex_rise is not None and spec.apex_rise != entry.spec.apex_rise
        try:
            if new_apex:
                trajectory = self.planner.solve(spec, initial_guess=seed, cold=True)
            else:
                trajectory = self.planner.solve(spec, initial_guess=seed)
        except PlanningFailed as seeded_failure:
            # A seeded start can fail where IPOPT's own initialisation does not: try that before giving up.
            seeded = "seeded cold start" if new_apex else "warm start"
            try:
                trajectory = self.planner.solve(spec)
            except PlanningFailed as cold_failure:
                raise PlanningFailed(f"{seeded}: {seeded_failure}; cold start: {cold_failure}") from cold_failure
            trajectory.stats["fallback"] = f"cold start after: {seeded_failure}"
        trajectory.stats["library_entry"] = entry.spec.name
        return trajectory

    def plan_chained(self, velocity_x: float, before: Trajectory, velocity_y: float = 0.0) -> Trajectory:
        """Solve the commanded jump from the touchdown of ``before`` (a plan in its own jump
        frame, e.g. the one executing): a chained jump (:attr:`JumpSpec.start_from` =
        ``before``'s name) that bounces from that landing into its launch.

        Its schedule is the library's chained entry nearest in takeoff velocity (ties: the one
        whose start moves most like ``before``'s touchdown); that entry, moved onto
        ``before``'s touchdown feet (:func:`~cdm_planner.kinodynamic.chained_guess`), seeds a
        cold IPOPT solve from ``before``'s touchdown state, and if that fails the nearest jump
        from standing does, as the library's own chained solves are seeded. The result is in
        ``before``'s frame: place it where ``before`` was placed.

        Raises:
            CommandRejected: the command is outside the supported range, is in place (an
                apex target is measured from standing), ``before`` has no flight, or the
                library has no chained entry.
            cdm_planner.kinodynamic.PlanningFailed: neither seed converged.
        """
        entry = self._chained_schedule(velocity_x, velocity_y, before)
        spec = dataclasses.replace(
            entry.spec, name=f"chained_{velocity_x:.3f}", takeoff_velocity_x=velocity_x, start_from=before.spec.name
        )
        standing = self.library.nearest(dataclasses.replace(spec, start_from=None))
        failures = []
        for seed in (entry, standing):
            try:
                trajectory = solve_chained(self.planner, spec, before, self.library.trajectory(seed.spec.name))
            except PlanningFailed as exc:
                failures.append(f"seeded with {seed.spec.name}: {exc}")
                continue
            trajectory.stats["library_entry"] = seed.spec.name
            if failures:
                trajectory.stats["fallback"] = failures[0]
            return trajectory
        raise PlanningFailed("; ".join(failures))

    def library_chained(self, velocity_x: float, before: Trajectory, velocity_y: float = 0.0) -> Trajectory:
        """The library's chained entry for the command, unsolved, to follow ``before``'s landing:
        the real-time counterpart of :meth:`plan_chained` (no IPOPT, so no solve time).

        The entry is the one :meth:`plan_chained` would take as its schedule and seed (nearest
        in takeoff velocity, ties by start velocity, then by the finer knots), so the jump's velocity is that stored
        entry's, not the command's. It is moved on the ground, in ``before``'s jump frame, so
        that its feet at knot 0 are centred where ``before``'s are at its touchdown knot, the
        placement the in-process loop gives a chained library entry: after the entry it was
        solved from this is exact; after another jump its start is the nominal touchdown of a
        similar one, and the MPC starts from the measured state either way. Place the result
        where ``before`` was placed.

        Raises:
            CommandRejected: as :meth:`plan_chained`.
        """
        entry = self._chained_schedule(velocity_x, velocity_y, before)
        stored = self.library.trajectory(entry.spec.name)
        trajectory = place_in_world(stored, ground_shift(stored.rho[0], before.rho[before.spec.touchdown_knot]), 0.0)
        trajectory.stats.update(library_entry=entry.spec.name, iterations=0, wall_time_s=0.0)
        return trajectory

    def _chained_schedule(self, velocity_x: float, velocity_y: float, before: Trajectory) -> LibraryEntry:
        """The chained library entry a command after ``before``'s landing takes (raises
        :class:`CommandRejected` for a command that cannot follow a landing)."""
        validate_command(velocity_x, velocity_y, self.max_velocity)
        if velocity_x == 0.0:
            raise CommandRejected("an in-place jump starts from standing; it cannot follow a landing")
        if before.stance.all():
            raise CommandRejected(f"{before.spec.name} has no flight, so no touchdown to start from")
        return self._chained_entry(velocity_x, float(before.rd[before.spec.touchdown_knot, 0]))

    def _chained_entry(self, velocity_x: float, start_com_velocity_x: float) -> LibraryEntry:
        chained = [e for e in self.library.entries if e.spec.start_from is not None]
        if not chained:
            raise CommandRejected(
                f"the library has no chained jumps to follow a landing with; it has {self.library.names}"
            )

        def start_speed(entry: LibraryEntry) -> float:  # the CoM's forward velocity at knot 0
            return float(self.library.trajectory(entry.spec.name).rd[0, 0])

        # Velocity, then start speed; then the finer knots: two entries solved for the same
        # velocity from the same touchdown (chained_2.0 and chained_2.0_25ms, both from
        # forward_1.5) differ only in their discretisation, and the finer one is the closer to
        # the continuous problem. Then the order listed.
        return min(
            chained,
            key=lambda e: (
                round(abs(e.spec.takeoff_velocity_x - velocity_x), 9),
                round(abs(start_speed(e) - start_com_velocity_x), 9),
                e.spec.dt,
            ),
        )

    def warm_up(self, chained: bool = False) -> None:
        """Create the IPOPT solvers of both schedules (CasADi's expansion, ~10 s each) before commands arrive.

        ``chained``: also the chained jumps' cold solver (:meth:`plan_chained`, ~15 s), solving
        the library's chained entry nearest 1.0 m/s from the touchdown it was solved from.
        """
        for spec in (self._in_place, self.library.nearest(JumpSpec("command", takeoff_velocity_x=1.0)).spec):
            self.planner.solve(spec, initial_guess=self.library.trajectory(spec.name))
        if chained:
            entry = self._chained_entry(1.0, 0.0)
            self.plan_chained(entry.spec.takeoff_velocity_x, self.library.trajectory(entry.spec.start_from))
