"""Typed configuration of the IK, the landing controller and the WBC (ROS-free).

Defaults are the paper's Table II where it gives a value; every other number says where it
comes from. Loaded from the nodes' ROS parameters or YAML with
:func:`kuavo_description.typed_config.from_dict` (unknown keys are errors).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from kuavo_description.typed_config import ConfigError

JOINT_TYPES = ("hip_yaw", "hip_roll", "hip_pitch", "knee_pitch", "ankle_pitch")


@dataclass(frozen=True)
class JointTypeValues:
    """One value per joint type (both legs share it), looked up by joint *name*."""

    hip_yaw: float = 0.0
    hip_roll: float = 0.0
    hip_pitch: float = 0.0
    knee_pitch: float = 0.0
    ankle_pitch: float = 0.0

    def for_joints(self, joint_names: tuple[str, ...]) -> np.ndarray:
        """Values in the order of ``joint_names`` (``l_hip_yaw`` → ``hip_yaw``)."""
        out = []
        for name in joint_names:
            kind = name.split("_", 1)[1]
            if kind not in JOINT_TYPES:
                raise ConfigError(f"joint {name!r} has no type among {JOINT_TYPES}")
            out.append(getattr(self, kind))
        return np.array(out)


@dataclass(frozen=True)
class CmikConfig:
    """Centroidal-momentum IK, Eq. (18)–(21).

    Attributes:
        k_rho: foot-point feedback gain of Eq. (20) [1/s] (Table II: 10).
        k_r: CoM feedback gain of Eq. (21) [1/s] (Table II: 10); applied as m·k_r·Δr so it is
            a CoM-velocity correction (see :mod:`momentum_ik.cmik`).
        k_R: torso-orientation feedback gain of Eq. (21) [N·m·s] (Table II: 1). With the
            WBC's earlier weights the torso pitched 4.4° during the in-place launch with 1 and
            0.6° with 10, and the default was 10. With the force-led WBC
            (``WbcConfig.w_torso_plan``) the launch follows the plan's angular momentum, and 10
            leaned against it: the in-place launch tilts 6.2° with 10 and 7.6° with 1 (the plan
            itself 8.8°); Case 2, seeds 0–3, 28 of 40 jumps landed with 10 and 32 with 1; in hold
            mode, 10 shook the robot at the switch from the landing (CoM at 0.054 m/s, above
            the standing-still bound, at the end of Case 3 for seeds 0, 2 and 3 of 0–3).
        k_R_flight: the same gain while no contact point is in stance. In flight the angular
            momentum is conserved, so Eq. (21)'s orientation augment asks the IK for momentum
            the robot does not have, and the IK's reference then wants the torso level and the
            feet forward at once, which conservation forbids: in the in-place jump (h_y ≈
            +0.5 N·m·s after takeoff) with 10 the WBC got −10 of −45 rad/s² torso pitch and 0
            of +45 m/s² heel acceleration, and the heels landed 5 cm behind. Case 3 (3 jumps,
            noise), seeds 0–3, jumps landed: 12/12 with 0 (peak tilt 23–40°), 12/12 with 1
            (21–24°), 4/12 with 3, 3/12 with 10.
        k_R_landing: the same gain from touchdown until the supervisor's landing phase ends
            (Table II: 1). In the landing the IK follows the measured configuration
            (``follow_time_constant``), so this augment is what turns the torso upright while
            the robot stands up. With 1 the forward landings leaned back as the hips extended:
            Case 2 (noise, seeds 0–3), the 1.5 m/s jumps peaked at 27.2–31.9° (6 of 8 within
            the 30° bound) and the 0.5 and 1.0 m/s jumps at 16–25°; with 3, 17.1–23.4° and
            10.1–16.1°, all 32 of the first eight jumps land (2: 19.4–24.8°, all land;
            forward_1.5 alone without noise: 31.7° with 1, 21.5° with 2, 18.0° with 3 and 5).
            Case 3, seeds 0–11, peak tilt after takeoff: 4.8–7.9° with 3, 6.7–10.4° with 1.
            The cost is beyond the paper's disturbance: Case 1 with CDM, 50 draws, at 30 N·m
            60 % recover with 3, 64 % with 2, 74 % with 1 (landed 42 / 42 / 44 %); at 20 N·m
            all 50 land with 1 and with 3.
            Too strong pulls the torso level faster than the MPC's momentum plan turns it: with
            10, Case 1's draw (pitch +20 N·m at the apex) touched down at 34°, the IK's torso
            reference went from 33° to 2° within 90 ms, the hips extended from 81° to −23° and
            the feet left the ground (a fall); Case 1, 20 draws per magnitude, CDM: 17 / 12 / 2
            of 20 landed at 20 / 30 / 40 N·m with 10, 20 / 14 / 3 with 1 (an earlier round's
            code).
        follow_time_constant: the time constant with which the IK's configuration relaxes onto
            the measured one in the phases :class:`~momentum_ik.jump_stage.JumpIk` follows [s]
            (0: put it there every tick, sensor noise and all).
        w_linear_momentum: W_cm on the linear-momentum rows [1/(kg·m/s)²].
        w_angular_momentum: W_cm on the angular-momentum rows [1/(N·m·s)²].
        w_qdot_base: W_q̇ on the base twist (regularisation).
        w_qdot_joint: W_q̇ on the joint rates (regularisation).
        w_posture_joint: W_q of Eq. (18) on the joint angles.
        w_posture_tilt: W_q of Eq. (18) on the torso roll/pitch.
        joint_rate_fraction: an Eq. (19) solution with a joint faster than this fraction of
            its velocity limit (``KuavoModel.velocity_limits``: 47 rad/s hip and knee pitch, 25
            the others) is treated as singular. It was one 25 rad/s bound for every joint, and
            the 1.5 m/s launch, whose plan swings the hips at 29 rad/s at takeoff, crossed it
            14 ms before takeoff: the softened solution dropped the IK's hip rate from −25 to
            −2.5 rad/s in one tick (a finite-difference acceleration of 11 000 rad/s²), the WBC
            saturated the hips and pushed 389 N backward for that tick, and the robot left at
            1.26 m/s and −0.35 N·m·s against the plan's 1.5 m/s and −2.45 N·m·s.
        w_foot_soft: weight of the foot constraint when it is softened near a singularity.
        singular_damping: damping added then (on every q̇ component). Measured on the in-place
            jump (estimator, no noise): 0.01 gave joint rates of 20–60 rad/s in flight and a
            fall; 0.2 and 0.3 land; 0.5, 1.0 and 3.0 fall.
        instantaneous_iterations: Gauss–Newton iterations of Eq. (18) per control tick.
        instantaneous_tolerance: stop Eq. (18) when the constraint residual is below [m].
        stance_feet: the targets of the points in stance over the plan's interval at the tick
            (:meth:`~momentum_ik.plan_sampling.MpcPlan.sample`): "planned", the MPC's ρ
            interpolated to the next knot, or "held", the interval's first knot at rate 0. They
            differ in the last stance interval only, where the MPC's Δρ already moves a lifting
            foot toward the first flight knot (up to the 3 m/s step bound): "planned" lifts the
            IK's feet 10 ms before takeoff while the WBC's QP holds them in contact, and the
            WBC's joint PD on that reference pulls the heels off the floor (on 0.002 s soles: a
            26 rad/s hip-pitch rate error, 27 N·m of PD torque, MuJoCo's forward force 44 N
            against the QP's 253 N). Continuous Case 2, seed 0, the second 1.0 m/s relaunch:
            −0.90 N·m·s of pitch momentum at takeoff with "planned", −1.10 with "held", the
            plan's −1.39. Stepped Case 2 (``scenarios/case2_held_stance.yaml``), seeds 0–7:
            "held" lands the ninth jump, the first at 2.0 m/s, for 5 of 8 and all ten for 2
            ("planned": the ninth for 1, all ten for none); but the continuous Case 2 then
            falls in its 2.0 m/s relaunches (seeds 0–2; a plan made for a 1.5 m/s touchdown
            relaunches the 2.0 m/s one), so "planned" stays the default until those relaunches
            have plans (docs/closed_loop.md).
        torso_nominal: Eq. (21)'s R* while a contact point is in stance: "level", upright
            with the robot's heading (as in flight and landing, and standing), or "planned",
            the planner's torso orientation at the tick where /mpc/plan carries it (a jump's
            launch; ``quat_WB``). The MPC's state has no torso, so with "level" nothing tells
            the IK the plan's torso pitch: the continuous Case 2's launches swing the torso
            −20° → +30° → +14° in 0.3 s (chained_2.0), and the robot took off 4–31° behind the
            plan's pitch in every chained jump (seeds 0–7, medians). With "planned" and k_R 3
            the 1.0 and 1.5 m/s takeoffs come within 0.1–4.3° of the plan's, and with the
            stance feet held too the relaunch into 2.0 m/s lands for 8 of 8 seeds (the default:
            1), but the 2.0 m/s plans then land the robot 25° back and the 2.0 → 2.0 relaunch
            falls for 6 of 8; not the default (docs/closed_loop.md).
    """

    k_rho: float = 10.0
    k_r: float = 10.0
    k_R: float = 1.0
    k_R_flight: float = 1.0
    k_R_landing: float = 3.0
    follow_time_constant: float = 0.1
    w_linear_momentum: float = 1.0
    w_angular_momentum: float = 1.0
    w_qdot_base: float = 1e-6
    w_qdot_joint: float = 1e-6
    w_posture_joint: float = 1e-3
    w_posture_tilt: float = 1e-3
    joint_rate_fraction: float = 1.0
    w_foot_soft: float = 1e3
    singular_damping: float = 0.3
    instantaneous_iterations: int = 3
    instantaneous_tolerance: float = 1e-9
    stance_feet: str = "planned"
    torso_nominal: str = "level"

    def __post_init__(self) -> None:
        if self.stance_feet not in ("planned", "held"):
            raise ConfigError(f"stance_feet must be 'planned' or 'held', got {self.stance_feet!r}")
        if self.torso_nominal not in ("level", "planned"):
            raise ConfigError(f"torso_nominal must be 'level' or 'planned', got {self.torso_nominal!r}")


@dataclass(frozen=True)
class LandingGains:
    """Landing heuristic controller, Eq. (22) (Table II, the same value on x, y, z).

    Attributes:
        kp_xi: k_p^ξ on the leg vector [-].
        kd_xi: k_d^ξ on its rate [s].
        kp_theta: k_p^θ on the landing direction [-].
        kd_theta: k_d^θ on its rate [s].
        max_direction_correction: bound on ‖θ^des/‖θ^des‖ − θ^mpc‖, the feedback's turn of the
            landing direction [-] (≈ rad; 0: no bound). Not in the paper: in flight the legs'
            own motion enters θ̇^est, and k_d^θ θ̇^est turned the target by more than the
            direction itself (heel targets above the CoM). Measured, in-place jump with sensor
            noise, seeds 0–7, two runs each: 3 and 2 of 8 land with the bounds, 0 and 1 of 8
            without (the runs differ by numpy's summation-order noise, amplified by the jump).
        max_length_correction: bound on |‖ξ^des‖ − ‖ξ^mpc‖| [m] (0: no bound).
        leg_vector: which ξ^mpc: "touchdown", the MPC's leg vector at the foot's next stance
            knot (its planned landing posture), or "current", the MPC's plan at the tick. The
            MPC solves from the measured state, so its ξ at the tick is the measured one and
            the law then steers toward where the feet already are: in-place jump with noise,
            seeds 0–7, 1/8 land with "current", 8/8 with "touchdown".
        foot_rate: the ρ̇ in ξ̇^est: "planned", the MPC's foot rate (ξ̇^mpc − ξ̇^est is then the
            CoM-velocity error), or "measured", the feet's own estimated velocity. "measured"
            closes a loop through the WBC's foot tracking: the torso pitched ±5° at 12 Hz in
            flight without noise and the hip yaws swung ±0.3 rad with it. Case 3, seeds 0–3:
            12/12 jumps land with "planned", 6/12 with "measured" (both with k_R_flight 0).
        retraction_time: T [s] of the swing feet's ground-speed matching (0: off, the paper's
            Eq. 22 alone). Not in the paper: Eq. (22) holds the leg vector, so a foot flies with
            the CoM and meets the floor at its horizontal speed (0.9–1.1 m/s in the 1.0 m/s
            jumps). With Δt to the foot's planned touchdown, its horizontal target is shifted
            ahead by ṙ^est T (1 − e^(−Δt/T)) and its rate by −ṙ^est e^(−Δt/T): the foot swings
            ahead in flight and arrives at Eq. (22)'s target standing still over the ground
            (past the planned touchdown the shift is ṙ^est Δt: the foot waits where it was due).
    """

    kp_xi: float = 0.1
    kd_xi: float = 0.03
    kp_theta: float = 0.5
    kd_theta: float = 0.2
    max_direction_correction: float = 0.2
    max_length_correction: float = 0.05
    leg_vector: str = "touchdown"
    foot_rate: str = "planned"
    retraction_time: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.retraction_time) and self.retraction_time >= 0.0):
            raise ConfigError(f"retraction_time must be finite and >= 0 [s], got {self.retraction_time}")
        if self.leg_vector not in ("touchdown", "current"):
            raise ConfigError(f"leg_vector must be 'touchdown' or 'current', got {self.leg_vector!r}")
        if self.foot_rate not in ("planned", "measured"):
            raise ConfigError(f"foot_rate must be 'planned' or 'measured', got {self.foot_rate!r}")


@dataclass(frozen=True)
class WbcConfig:
    """Weighted whole-body QP (Feng et al. style), see :mod:`momentum_ik.wbc`.

    Task accelerations are a_ref + k_p e + k_d ė; weights are the squared-residual weights.

    Attributes:
        w_torso: weight of the torso pose task (6 rows).
        w_foot: weight of a swing foot's heel/toe task (5 rows per foot).
        w_joint: weight of the joint posture task (10 rows), the IK reference.
        w_force: regularisation of the contact forces around the previous tick's [1/N²].
        w_angular_momentum: weight of the centroidal angular-momentum rate task, when a
            reference is given [1/(N·m)²] (0: off): k̇_des = A_k f_plan + k_p (h_ref − k), the
            moment of the MPC's forces plus feedback on the measured momentum. With the MPC's
            forces alone (0) the launches left with 0.1–0.4 N·m·s more pitch momentum than
            planned in place (Case 3: touchdown 13–22° pitched forward, with the IMU at the
            encoders' state) and 1.4 N·m·s less than planned at 1.0 m/s, where the robot fell.
            100 puts the moment on a par with ``w_force_plan`` (levers of 0.1–0.6 m): Case 3's
            takeoff momentum 0.12–0.22 N·m·s (plan 0.01), Case 2's first eight jumps within 23°.
        kp_angular_momentum: its gain [1/s].
        w_contact_soft: weight of the stance rows when the hard QP is infeasible and they are
            retried as a cost (0: no retry, the failure is raised) [1/(m/s²)²].
        w_force_plan: weight pulling the contact forces toward the MPC's, when the reference
            carries them (launch and landing) [1/N²]. 1e-3 let the torso and joint tasks shift the
            launch's load onto the heels (the toes lifted).
        w_torso_plan, w_joint_plan: the torso and joint tasks' weights when the reference carries
            the MPC's forces: the stance legs are then force-led, and the kinematic tasks take
            what the forces leave free. With ``w_torso``/``w_joint`` (10, 1) and ``w_force_plan``
            0.1 the joint task's PD accelerations (joints at 15–30 rad/s near takeoff) won over
            the forces: at 1.0 m/s the QP pushed 62 N forward per point where the MPC planned
            100 N, and the robot left at 0.81 m/s and −0.02 N·m·s of pitch momentum (plan: 1.0 m/s,
            −1.49 N·m·s) and fell. Force-led (10, 0.1, 0.1): 0.88–0.90 m/s and −0.7 to −1.0 N·m·s;
            Case 2's first eight jumps come down without a fall (was three), six of them
            within the 30° landing tilt.
        w_torso_flight, w_joint_flight: the same in flight, where the swing feet's task
            (``w_foot``) leads: angular momentum is conserved, and the torso and feet tasks
            cannot both be met. This is the forward jumps' flight: their feet must swing ahead
            of the CoM to stop it, and as the hips chase world-frame foot targets the torso
            pitches forward (a pike; at 1.5 m/s the hips reached 112° against the plan's 72°).
            Before the CMIK's velocity-limit fix (``CmikConfig.joint_rate_fraction``): with
            (10, 1) Case 2 landed 3 of its jumps, with (0.1, 0.1) 8 without a fall; torso-led
            flight (10) let the first 1.0 m/s jump fall. With the fix, Case 2 (noise, seeds
            0–3): torso 3 lands 30 of 40 jumps (6 of the 8 at 1.5 m/s within the tilt bound,
            27–32°), 0.1 lands 26 (2 of 8, 30–33°); seeds 0–1: 2 and 5 land 14 and 13 of 20,
            10 lets a 1.5 m/s jump fall. With 3 the first 2.0 m/s jump falls for all four
            seeds (with 0.1 for seed 0 only).
        w_torso_flight_in_place: the torso's weight in flight when the CoM's horizontal speed
            is below ``in_place_speed`` (the in-place jumps): the feet land under the CoM in
            any posture, and what a disturbance in flight puts at risk is the torso's tilt.
            Case 1 (20 N·m, draws 0–29, with ``w_torso_landing`` 10): 30/30 landed with 10,
            25/30 with 0.1 (the backward pitches came down at 38–44°); torso-led flight in the
            forward jumps of Case 2 (10) let the first 1.0 m/s jump fall.
        in_place_speed: that bound [m/s]; the slowest forward jump, 0.5 m/s, flies at ≈ 0.45.
        w_torso_landing: the torso's weight in the landing's force-led stance (the reference
            says it is the landing's, :attr:`~momentum_ik.wbc.WbcReference.landing`); the
            launch keeps ``w_torso_plan``. Stopping the torso's rotation after touchdown: with
            10, and ``w_torso_flight_in_place`` 10, Case 3's peak tilt fell from 12–14° to
            7–10° (seeds 0–3) and Case 2's 0.5 and 1.0 m/s jumps' from 20–31° to 17–27°;
            with 10 in the launch too (``w_torso_plan``) the 1.0 m/s jumps left short and
            tilted 32–55°.
        kp_torso_position: [1/s²].
        kd_torso_position: [1/s].
        kp_torso_orientation: [1/s²].
        kd_torso_orientation: [1/s].
        kp_foot: [1/s²].
        kd_foot: [1/s].
        kp_joint: [1/s²].
        kd_joint: [1/s].
        friction: μ of the 4-edge pyramid (the MPC uses 0.8; the WBC keeps a margin).
        f_max: normal-force bound per contact point [N] (Table II's f_max, 2000 N).
        torque_margin: fraction of Table I's peak torque the QP may use.
        pd_kp: low-gain joint PD added to the QP torque, by joint type [N·m/rad].
        pd_kd: its damping [N·m·s/rad].
        damping: joint damping of the safe mode [N·m·s/rad].
        reference_timeout: a reference older than this switches to the safe mode [s].
        eps: ProxQP absolute tolerance (primal and dual residuals).
        max_iter: ProxQP's cap on outer iterations; a QP not solved within it counts as failed
            (retried from scratch, then soft). The hard QP of a foot already leaving the ground
            is infeasible, and ProxQP proves that only after 160–714 outer iterations
            (0.06–0.24 s) at the 1e-8 infeasibility tolerance; a solved QP took ≤ 29 outer
            iterations in the in-place jump (1400 QPs) and ≤ 335 (case 1) and ≤ 407 (case 3)
            in its rare worst ticks. 100 bounds a failed attempt to 0.5–35 ms: the noisy
            Case 3 spent 15.0 s of its 19.7 s wall time in failed attempts with 1000, 2.9 s of
            8.5 s with 100 (in-place jump and Case 1: same takeoff, touchdown and landing).
    """

    w_torso: float = 10.0
    w_foot: float = 10.0
    w_joint: float = 1.0
    w_force: float = 1e-6
    w_force_plan: float = 10.0
    w_torso_plan: float = 0.1
    w_joint_plan: float = 0.1
    w_torso_flight: float = 3.0
    w_joint_flight: float = 0.1
    w_torso_flight_in_place: float = 10.0
    in_place_speed: float = 0.25
    w_torso_landing: float = 10.0
    w_angular_momentum: float = 100.0
    w_contact_soft: float = 1e4
    kp_angular_momentum: float = 20.0
    kp_torso_position: float = 100.0
    kd_torso_position: float = 20.0
    kp_torso_orientation: float = 200.0
    kd_torso_orientation: float = 25.0
    kp_foot: float = 400.0
    kd_foot: float = 40.0
    kp_joint: float = 100.0
    kd_joint: float = 20.0
    friction: float = 0.7
    f_max: float = 2000.0
    torque_margin: float = 1.0
    pd_kp: JointTypeValues = field(default_factory=lambda: JointTypeValues(20.0, 20.0, 20.0, 20.0, 10.0))
    pd_kd: JointTypeValues = field(default_factory=lambda: JointTypeValues(1.0, 1.0, 1.0, 1.0, 0.5))
    damping: float = 2.0
    reference_timeout: float = 0.02
    eps: float = 1e-9
    max_iter: int = 100

    def __post_init__(self) -> None:
        # Every number here is a weight, a gain, a bound or a tolerance: finite and non-negative
        # (a negative weight makes the QP non-convex).
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, int | float) and not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"WbcConfig.{f.name} must be finite and >= 0, got {value!r}")
