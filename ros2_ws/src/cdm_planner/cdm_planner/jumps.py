"""Jump specifications and their contact schedules (typed config of the planner).

ROS-free. A jump is launch stance → flight → landing stance, all four heel/toe
points together (the paper's predefined contact sequence S). Durations are in
the config; the knot spacing is Table II's 50 ms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class JumpSpec:
    """One jump of the trajectory library.

    Attributes:
        name: library key.
        takeoff_velocity_x: forward CoM velocity at takeoff [m/s] (Case 2: 0.5 … 2.0).
        apex_rise: CoM apex above its standing height [m] (None: free; Case 3 ≈ 0.28 m on hardware).
        launch_duration: stance before takeoff [s].
        flight_duration: [s].
        horizon: whole trajectory [s] (Table II: 2 s).
        dt: knot spacing [s] (Table II: 50 ms).
        max_tilt_deg: bound on the torso's tilt from vertical at every knot [deg] (None: only
            Eq. (7)'s orientation cost, ``PlannerConfig.w_orientation``, keeps it level).
        max_angular_momentum: bound on each component of the centroidal angular momentum at
            every knot [N·m·s] (None: unbounded). Without it the higher in-place plans swing
            the torso and legs through the launch, the pitch momentum rising to 2–3 N·m·s and
            reversing to 0 in the last launch interval, which the robot does not follow (its
            feet creep back in the launch, and at 0.26 m its hips saturate in the last 4 ms:
            docs/closed_loop.md).
        joint_margin: the joints stay this far inside the URDF's range [rad] (0: the range
            itself). Not in the paper; a margin for the controllers' feedback, as
            ``PlannerConfig.torque_fraction``. The library's forward plans crouch their knees
            onto the −2.094 rad stop, and the robot, a centimetre or two deeper than planned,
            hits MuJoCo's joint limit (docs/closed_loop.md).
        sagittal: keep the motion in the sagittal plane: the base on y = 0 without roll or
            yaw, the legs mirror images (equal joint angles: the right hip's yaw and roll axes
            are mirrored).
            The problem is symmetric, but with the tilt bound active IPOPT found asymmetric
            optima (forward_2.0: hips yawed ±0.6 rad, the base rolled 17° and yawed 33°).
        start_from: a chained jump: knot 0 is the touchdown knot of the jump of this name
            (its state, moving), not standing still at q*; ``launch_duration`` is then the
            stance from that touchdown to this jump's takeoff. In the library it names an
            entry listed before this one; at run time the plan executing when the command
            came (a run of jumps at one speed: the same name). The supervisor starts it at the
            measured touchdown of the jump before it. None: from standing.
        guess_from: the library entry (listed before this one, a jump from standing) whose plan
            seeds this jump's cold solve in ``./kuavo plan-library`` (primal values only).
            None: a chained jump is seeded with the jump from standing nearest in takeoff
            velocity, one from standing with IPOPT's own start. The seed decides which optimum
            IPOPT finds: the 25 ms 2.0 m/s relaunches seeded with forward_2.0 (on the knee
            stops) plan 20–40 % less pitch momentum at takeoff than seeded with forward_1.5
            (docs/closed_loop.md).
    """

    name: str
    takeoff_velocity_x: float = 0.0
    apex_rise: float | None = None
    launch_duration: float = 0.7
    flight_duration: float = 0.3
    horizon: float = 2.0
    dt: float = 0.05
    max_tilt_deg: float | None = None
    max_angular_momentum: float | None = None
    joint_margin: float = 0.0
    sagittal: bool = False
    start_from: str | None = None
    guess_from: str | None = None

    def __post_init__(self) -> None:
        if self.guess_from is not None and not self.guess_from:
            raise ValueError(f"jump {self.name}: guess_from must name a library entry, got {self.guess_from!r}")
        if self.start_from is not None and not self.start_from:
            raise ValueError(f"jump {self.name}: start_from must name the jump it starts from, got {self.start_from!r}")
        if self.start_from is not None and self.apex_rise is not None:
            raise ValueError(f"jump {self.name}: an apex target is measured from standing; a chained jump has none")
        values = [self.takeoff_velocity_x, self.launch_duration, self.flight_duration, self.horizon, self.dt]
        if not all(np.isfinite(values)):
            raise ValueError(f"jump {self.name}: non-finite values")
        if self.max_tilt_deg is not None and not 0.0 < self.max_tilt_deg < 90.0:
            raise ValueError(f"jump {self.name}: max_tilt_deg must be in (0, 90), got {self.max_tilt_deg}")
        if self.max_angular_momentum is not None and not 0.0 < self.max_angular_momentum < math.inf:
            raise ValueError(
                f"jump {self.name}: max_angular_momentum must be positive and finite, got {self.max_angular_momentum}"
            )
        if not 0.0 <= self.joint_margin < 0.5:
            raise ValueError(f"jump {self.name}: joint_margin must be in [0, 0.5) rad, got {self.joint_margin}")
        if self.launch_duration + self.flight_duration >= self.horizon:
            raise ValueError(f"jump {self.name}: launch + flight must leave time to land within the horizon")

    @property
    def n_intervals(self) -> int:
        return round(self.horizon / self.dt)

    @property
    def takeoff_knot(self) -> int:
        """Last stance knot before flight."""
        return round(self.launch_duration / self.dt)

    @property
    def touchdown_knot(self) -> int:
        """First stance knot after flight."""
        return round((self.launch_duration + self.flight_duration) / self.dt)

    def stance(self) -> np.ndarray:
        """S_[k] for k = 0 … N (True: all four contact points on the ground)."""
        k = np.arange(self.n_intervals + 1)
        return (k <= self.takeoff_knot) | (k >= self.touchdown_knot)

    def pushing(self) -> np.ndarray:
        """Knots whose contact force may be non-zero, for k = 0 … N.

        The force of knot k acts over [t_k, t_{k+1}) (ṙ_{k+1} = ṙ_k + r̈_k Δt), so it needs
        contact at both ends: the takeoff knot is a stance knot (feet on the ground, the
        takeoff velocity) whose force is zero, and the last knot (standing) pushes. Letting
        the takeoff knot push gave a 50 ms push after the takeoff targets: forward_0.5 left
        at 0.649 m/s instead of 0.5, while the MPC's reference (which ends contact at the
        takeoff knot) could not follow it.
        """
        pushing = self.stance()
        pushing[self.takeoff_knot] = False
        return pushing


IN_PLACE = JumpSpec("in_place", takeoff_velocity_x=0.0, apex_rise=0.10, flight_duration=0.3)
# Case 3's jump (Fig. 8: ≈ 0.28 m on hardware). The apex rise and the flight time are one
# ballistic pair (rise = g T² / 8: 0.10 m ↔ 0.29 s, 0.20 m ↔ 0.40 s); with the flight held at
# 0.3 s, 0.12 and 0.18 m were infeasible. The in-place command (/cmd_jump 0) keeps ``in_place``,
# the first in-place entry (Case 1's jump).
IN_PLACE_HIGH = JumpSpec("in_place_0.2", takeoff_velocity_x=0.0, apex_rise=0.20, flight_duration=0.4)
# Higher in-place jumps toward Fig. 8's 0.28 m (scenarios case3_24cm, case3_26cm). At 0.45 s of
# flight (g T² / 8 = 0.25 m) the apex fixes the takeoff height: 0.26 m takes off with the knees
# at −31°, 0.28 m on straight legs (−15 to −18°), which IPOPT reached only at twice the cost
# (2095–2492 against 1133, sagittal or not, cold or continued from 0.26 m, 12 to 18 m/s² of
# launch acceleration), the hips at the 0.9 τ_max bound and the torso swung 29–33° in flight;
# the robot fell on landing. With 0.5 s of flight IPOPT did not converge in 3000 iterations.
# in_place_0.26 bounds its angular momentum at 0.5 N·m·s (``max_angular_momentum``): unbounded,
# its pitch momentum rose to 2.77 N·m·s and reversed to 0 in the last launch interval, with the
# torso whipping back at 7 rad/s, and all three jumps of case3_26cm landed for 4 of seeds 0–7;
# bounded (cost 1358 against 1133; the torso leans 20° into the launch instead of 15°), for 8 of
# 8 (docs/closed_loop.md). 0.28 m with the same bound converged cold in 2003 iterations (453 s,
# the hips at the 0.9 τ_max bound) and rose 0.22–0.24 m in closed loop, no higher than 0.26 m's
# plan, landing all three for one of seeds 0–1.
IN_PLACE_HIGHER = (
    JumpSpec("in_place_0.24", takeoff_velocity_x=0.0, apex_rise=0.24, flight_duration=0.45),
    JumpSpec("in_place_0.26", takeoff_velocity_x=0.0, apex_rise=0.26, flight_duration=0.45, max_angular_momentum=0.5),
)
FORWARD = (
    *(JumpSpec(f"forward_{v:.1f}", takeoff_velocity_x=v, flight_duration=0.3) for v in (0.5, 1.0, 1.5)),
    # With the 0.3 s flight and the orientation cost alone, the 2.0 m/s plan pitched the torso
    # −52° … +56° (takeoff momentum −5.1 N·m·s, 1 cm of foot clearance), a launch the robot
    # tipped over in. With a 30° bound a 0.3 s flight did not converge in IPOPT's 3000
    # iterations (sagittal or not); 0.35 s converged only to asymmetric plans or, sagittal,
    # from a warm start at twice the cost; 0.4 s converges sagittal from a cold start.
    JumpSpec("forward_2.0", takeoff_velocity_x=2.0, flight_duration=0.4, max_tilt_deg=30.0, sagittal=True),
)


def _chained(name: str, velocity: float, start_from: str, dt: float = 0.05, **bounds) -> JumpSpec:
    return JumpSpec(
        name,
        takeoff_velocity_x=velocity,
        launch_duration=0.3,
        flight_duration=0.3,
        dt=dt,
        max_tilt_deg=30.0,
        sagittal=True,
        start_from=start_from,
        **bounds,
    )


# Continuous jumping (Case 2): each lands into the next launch instead of stopping. From a
# forward jump's touchdown (CoM 0.10-0.15 m behind the feet, falling at 1.4 m/s) a stance of
# 0.3 s absorbs the fall and relaunches; with 0.4 or 0.5 s IPOPT found the 2.0 m/s relaunch
# infeasible (2619 / 2229 iterations): the CoM would travel past the feet's reach. A run of
# chained jumps reuses the entry of its velocity after any jump with a similar touchdown; the
# step down after a 2.0 m/s flight starts from that flight's faster, steeper touchdown. A 2.0
# m/s relaunch from it did not converge (3000 iterations, cold).
CHAINED = (
    _chained("chained_0.5", 0.5, "forward_0.5"),
    _chained("chained_1.0", 1.0, "forward_1.0"),
    _chained("chained_1.5", 1.5, "forward_1.5"),
    _chained("chained_2.0", 2.0, "forward_1.5"),
    _chained("chained_1.5_after_2.0", 1.5, "chained_2.0"),
)
LIBRARY = (IN_PLACE, IN_PLACE_HIGH, *IN_PLACE_HIGHER, *FORWARD, *CHAINED)


# The continuous Case 2's 2.0 m/s jumps on 25 ms knots, half Table II's spacing: outside the
# library (``./kuavo plan-library --out DIR --extras chained_25ms``; the scenario
# case2_continuous_25ms runs them). On 50 ms knots chained_2.0 took 1963 IPOPT iterations and
# swings the torso from −21° to its 30° bound within 0.1 s of the relaunch, and no relaunch from
# its 2.0 m/s touchdown converged; on 25 ms knots the relaunch into 2.0 m/s converges in 49–69
# iterations (its momentum at most 3.1–4.0 N·m·s against 9.3, landing upright instead of 18°
# back) and the 2.0 → 2.0 relaunch from its touchdown in 52–58 (docs/closed_loop.md). They keep
# the joints 0.1 rad inside their range (on the range, their knees crouch onto the −2.094 rad
# stop and the robot, deeper than planned, hits it in the relaunch) and are seeded with
# forward_1.5 (the nearest in velocity, forward_2.0, sits on the stops and gives plans with
# 20–40 % less pitch momentum at takeoff): in case2_continuous_25ms the first 2.0 m/s jump then
# peaks at 30–37° instead of 38–44°, the 2.0 → 2.0 relaunch at 15–20° instead of 22–27°, over
# seeds 0–7 (docs/closed_loop.md).
_FINE = {"dt": 0.025, "joint_margin": 0.1, "guess_from": "forward_1.5"}
CHAINED_25MS = (
    _chained("chained_2.0_25ms", 2.0, "forward_1.5", **_FINE),
    _chained("chained_2.0_after_2.0_25ms", 2.0, "chained_2.0_25ms", **_FINE),
    _chained("chained_1.5_after_2.0_25ms", 1.5, "chained_2.0_after_2.0_25ms", **_FINE),
)
# Sets of jumps solved only on request, each after the library's own (they may start from them).
EXTRAS = {"chained_25ms": CHAINED_25MS}
