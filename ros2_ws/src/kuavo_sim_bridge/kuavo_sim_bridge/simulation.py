"""MuJoCo simulation of KUAVO behind a hardware-like interface (ROS-free).

What the paper's simulator modelled (Sec. IV) and a driver would offer:
torque saturation at Table I limits, joint limits (MuJoCo joint ranges), a
control rate below the physics rate (zero-order hold), seeded measurement noise
on encoders and IMU, ground-truth foot contact wrenches, a torso disturbance
wrench with start time and duration, and fall detection with a reason.

Ticks: control tick k covers physics time [k, k+1)·T_c with T_c = 1/control_rate.
:meth:`KuavoSim.sense` reads the state at the start of the current tick,
:meth:`KuavoSim.step` applies one torque command for the whole tick.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from kuavo_description.contact import sole_in_contact
from kuavo_description.model import KuavoModel, load_kuavo
from kuavo_sim_bridge.config import SimConfig

GRAVITY = 9.81
ABSURD_TORQUE_FACTOR = 10.0
"""Commands above this multiple of Table I's peak torque are rejected as garbage, not saturated."""


class DisturbanceRejected(ValueError):
    """A disturbance request is non-finite or out of the configured range."""


class CommandRejected(ValueError):
    """A torque command is non-finite or has the wrong size."""


@dataclass(frozen=True)
class Disturbance:
    """A constant wrench on the torso (base_link), world frame, applied at its CoM.

    Attributes:
        start_time: simulation time when it starts [s].
        duration: how long it lasts [s].
        force_W: force [N].
        torque_W: torque [N·m] (the paper's Case 1: 20 N·m about y for 0.1 s).
    """

    start_time: float
    duration: float
    force_W: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_W: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def active(self, t: float) -> bool:
        return self.start_time <= t < self.start_time + self.duration


@dataclass(frozen=True)
class JointReading:
    position: np.ndarray  # [rad] (10,)
    velocity: np.ndarray  # [rad/s] (10,)
    effort: np.ndarray  # applied (saturated) torque of the last tick [N·m] (10,)


@dataclass(frozen=True)
class ImuReading:
    quat_WI_xyzw: np.ndarray  # orientation of the IMU frame in world, (x, y, z, w)
    gyro_I: np.ndarray  # angular velocity in the IMU frame [rad/s]
    accel_I: np.ndarray  # specific force in the IMU frame [m/s²]


@dataclass(frozen=True)
class FootWrench:
    """Ground-truth contact wrench on one foot, in its sole frame, about the sole origin."""

    force_S: np.ndarray  # [N]
    torque_S: np.ndarray  # [N·m]
    in_contact: bool


@dataclass(frozen=True)
class GroundTruth:
    p_W_base: np.ndarray  # [m]
    quat_WB_xyzw: np.ndarray
    v_B_base: np.ndarray  # linear velocity in base frame [m/s]
    omega_B: np.ndarray  # angular velocity in base frame [rad/s]
    p_W_com: np.ndarray  # [m]


@dataclass(frozen=True)
class SensorFrame:
    """Everything the sim publishes for tick ``tick`` (time ``time``)."""

    tick: int
    time: float
    joints: JointReading
    imu: ImuReading
    feet: dict[str, FootWrench]  # "l_sole", "r_sole"
    truth: GroundTruth


@dataclass(frozen=True)
class FallStatus:
    fallen: bool
    reason: str = ""


class KuavoSim:
    """The simulated robot. Holds MuJoCo model + data; deterministic for a given config and inputs."""

    def __init__(self, config: SimConfig | None = None, kuavo: KuavoModel | None = None) -> None:
        self.config = config or SimConfig()
        self.kuavo = kuavo or load_kuavo()
        self.model = mujoco.MjModel.from_xml_path(str(self.kuavo.mjcf_path))
        self.model.opt.timestep = 1.0 / self.config.physics_rate_hz
        self.data = mujoco.MjData(self.model)
        k = self.kuavo
        self._qpos_idx, self._qvel_idx, self._act_idx = k.mj_qpos_index, k.mj_qvel_index, k.mj_actuator_index
        self.torque_limits = k.torque_limits.copy()
        self._foot_geoms = {
            "l_sole": {int(g) for g, n in zip(k.contact_geom_ids, k.contact_frames, strict=True) if n.startswith("l_")},
            "r_sole": {int(g) for g, n in zip(k.contact_geom_ids, k.contact_frames, strict=True) if n.startswith("r_")},
        }
        soles = set().union(*self._foot_geoms.values())
        # the soles' contacts with the floor are the scene's explicit pairs (their own friction solref)
        self.sole_pairs = [i for i in range(self.model.npair) if int(self.model.pair_geom2[i]) in soles]
        if {int(self.model.pair_geom2[i]) for i in self.sole_pairs} != soles:
            raise ValueError(f"{self.kuavo.mjcf_path}: each sole sphere needs its contact pair with the floor")
        self.model.pair_solref[self.sole_pairs, 0] = self.config.sole_contact_timeconst
        self.model.pair_solreffriction[self.sole_pairs, 0] = self.config.sole_friction_solref_timeconst
        self._sole_sites = {n: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, n) for n in self._foot_geoms}
        self._gyro_adr = self.model.sensor("imu_gyro").adr[0]
        self._acc_adr = self.model.sensor("imu_acc").adr[0]
        self.disturbances: list[Disturbance] = []
        self.reset()

    # -- lifecycle -------------------------------------------------------------
    def reset(self, keyframe: str = "home", seed: int | None = None) -> None:
        """Back to ``keyframe`` at t = 0, tick 0; re-seed the noise."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.kuavo.keyframe_id(keyframe))
        mujoco.mj_forward(self.model, self.data)
        self.rng = np.random.default_rng(self.config.seed if seed is None else seed)
        self.tick = 0
        self.last_effort = np.zeros(len(self._qpos_idx))
        self.saturated_commands = 0
        self.disturbances = []

    @property
    def time(self) -> float:
        return self.tick / self.config.control_rate_hz

    # -- inputs ----------------------------------------------------------------
    def validate_command(self, tau: np.ndarray) -> np.ndarray:
        tau = np.asarray(tau, dtype=float)
        if tau.shape != self.torque_limits.shape:
            raise CommandRejected(f"torque command must have {self.torque_limits.size} entries, got {tau.shape}")
        if not np.isfinite(tau).all():
            raise CommandRejected(f"torque command has non-finite entries: {tau}")
        absurd = np.abs(tau) > ABSURD_TORQUE_FACTOR * self.torque_limits
        if np.any(absurd):
            raise CommandRejected(
                f"torque command beyond {ABSURD_TORQUE_FACTOR:.0f}x the peak torque on "
                f"{[self.kuavo.joint_names[i] for i in np.flatnonzero(absurd)]}: {tau[absurd]}"
            )
        return tau

    def fallback_torques(self) -> np.ndarray:
        """Joint damping (or zero torque) when no valid command arrived for a tick."""
        if self.config.fallback == "zero":
            return np.zeros_like(self.torque_limits)
        return -self.config.fallback_damping * self.data.qvel[self._qvel_idx]

    def add_disturbance(self, disturbance: Disturbance) -> None:
        c = self.config
        values = [disturbance.start_time, disturbance.duration, *disturbance.force_W, *disturbance.torque_W]
        if not np.isfinite(values).all():
            raise DisturbanceRejected(f"disturbance has non-finite values: {disturbance}")
        if not 0.0 < disturbance.duration <= c.max_disturbance_duration:
            raise DisturbanceRejected(
                f"disturbance duration {disturbance.duration} s outside (0, {c.max_disturbance_duration}] s"
            )
        if np.linalg.norm(disturbance.force_W) > c.max_disturbance_force:
            raise DisturbanceRejected(
                f"disturbance force {np.linalg.norm(disturbance.force_W):.1f} N > {c.max_disturbance_force} N"
            )
        if np.linalg.norm(disturbance.torque_W) > c.max_disturbance_torque:
            raise DisturbanceRejected(
                f"disturbance torque {np.linalg.norm(disturbance.torque_W):.1f} N·m > {c.max_disturbance_torque} N·m"
            )
        self.disturbances.append(disturbance)

    # -- stepping --------------------------------------------------------------
    def step(self, tau_command: np.ndarray) -> np.ndarray:
        """Apply one command for one control tick; returns the applied (saturated) torques."""
        tau = np.minimum(np.maximum(self.validate_command(tau_command), -self.torque_limits), self.torque_limits)
        if np.any(tau != tau_command):
            self.saturated_commands += 1
        self.data.ctrl[self._act_idx] = tau
        base = self.kuavo.base_body_id
        dt = self.model.opt.timestep
        for _ in range(self.config.steps_per_control):
            wrench = np.zeros(6)
            for d in self.disturbances:
                if d.active(self.data.time + 0.5 * dt):
                    wrench[:3] += d.force_W
                    wrench[3:] += d.torque_W
            self.data.xfrc_applied[base] = wrench
            mujoco.mj_step(self.model, self.data)
        if self.config.forward_before_sensing:
            # Sensors, contacts and frames at the new state, under the wrench of the last step
            # (cleared first, the accelerometer missed a push for as long as it lasted).
            mujoco.mj_forward(self.model, self.data)
        self.data.xfrc_applied[base] = 0.0
        self.disturbances = [d for d in self.disturbances if self.data.time < d.start_time + d.duration]
        self.tick += 1
        self.last_effort = tau
        return tau

    # -- outputs ---------------------------------------------------------------
    def sense(self) -> SensorFrame:
        """Noisy sensors and ground truth at the current tick (noise drawn in a fixed order)."""
        noise = self.config.noise
        d = self.data
        n = len(self._qpos_idx)

        def gauss(std: float, size: int) -> np.ndarray:
            return self.rng.normal(0.0, std, size) if noise.enabled and std > 0 else np.zeros(size)

        joints = JointReading(
            position=d.qpos[self._qpos_idx] + gauss(noise.joint_position, n),
            velocity=d.qvel[self._qvel_idx] + gauss(noise.joint_velocity, n),
            effort=self.last_effort.copy(),
        )
        imu_site = self.kuavo.imu_site_id
        quat_wxyz = np.zeros(4)
        mujoco.mju_mat2Quat(quat_wxyz, d.site_xmat[imu_site])
        rotvec = gauss(noise.imu_orientation, 3)
        dq = np.zeros(4)
        mujoco.mju_axisAngle2Quat(dq, rotvec / (np.linalg.norm(rotvec) or 1.0), np.linalg.norm(rotvec))
        noisy = np.zeros(4)
        mujoco.mju_mulQuat(noisy, quat_wxyz, dq)
        imu = ImuReading(
            quat_WI_xyzw=np.array([noisy[1], noisy[2], noisy[3], noisy[0]]),
            gyro_I=d.sensordata[self._gyro_adr : self._gyro_adr + 3] + gauss(noise.gyro, 3),
            accel_I=d.sensordata[self._acc_adr : self._acc_adr + 3] + gauss(noise.accelerometer, 3),
        )
        return SensorFrame(self.tick, self.time, joints, imu, self.foot_wrenches(), self.ground_truth())

    def ground_truth(self) -> GroundTruth:
        d = self.data
        R_WB = d.xmat[self.kuavo.base_body_id].reshape(3, 3)
        q = d.qpos[3:7]
        return GroundTruth(
            p_W_base=d.qpos[0:3].copy(),
            quat_WB_xyzw=np.array([q[1], q[2], q[3], q[0]]),
            v_B_base=R_WB.T @ d.qvel[0:3],
            omega_B=d.qvel[3:6].copy(),
            p_W_com=d.subtree_com[self.kuavo.base_body_id].copy(),
        )

    def foot_wrenches(self) -> dict[str, FootWrench]:
        """Sum of the MuJoCo contact forces on each foot, as the ground pushes on it."""
        d = self.data
        ncon = d.ncon
        f6 = np.zeros(6)
        sums = {name: np.zeros((2, 3)) for name in self._foot_geoms}  # rows: force_W, moment_W about the sole
        if ncon:
            geom1, geom2 = d.contact.geom1[:ncon].tolist(), d.contact.geom2[:ncon].tolist()
            frames = d.contact.frame[:ncon].reshape(ncon, 3, 3)
            positions = d.contact.pos[:ncon]
            for i in range(ncon):
                for name, geoms in self._foot_geoms.items():
                    if geom1[i] in geoms or geom2[i] in geoms:
                        mujoco.mj_contactForce(self.model, d, i, f6)
                        # Contact frame rows: normal (from geom1 to geom2), then tangents; the
                        # force acts on geom2, so flip it when the foot is geom1.
                        f_W = f6[:3] @ frames[i]
                        if geom1[i] in geoms:
                            f_W = -f_W
                        r = positions[i] - d.site_xpos[self._sole_sites[name]]
                        acc = sums[name]
                        acc[0] += f_W
                        acc[1] += (
                            r[1] * f_W[2] - r[2] * f_W[1],
                            r[2] * f_W[0] - r[0] * f_W[2],
                            r[0] * f_W[1] - r[1] * f_W[0],
                        )
        out = {}
        for name, (force_W, torque_W) in sums.items():
            R_WS = d.site_xmat[self._sole_sites[name]].reshape(3, 3)
            force_S = force_W @ R_WS
            out[name] = FootWrench(
                force_S=force_S,
                torque_S=torque_W @ R_WS,
                in_contact=sole_in_contact(force_S, self.config.contact_force_threshold),
            )
        return out

    def fall_status(self) -> FallStatus:
        c = self.config
        R_WB = self.data.xmat[self.kuavo.base_body_id].reshape(3, 3)
        tilt = np.degrees(np.arccos(np.clip(R_WB[2, 2], -1.0, 1.0)))
        if tilt > c.fall_tilt_deg:
            return FallStatus(True, f"torso tilt {tilt:.1f} deg > {c.fall_tilt_deg:.0f} deg")
        z = self.data.qpos[2]
        if z < c.fall_base_height:
            return FallStatus(True, f"base height {z:.3f} m < {c.fall_base_height:.2f} m")
        return FallStatus(False)


class SteppingClock:
    """The real-time factor of a run that pauses: sim time over wall time while stepping.

    ``start`` opens a stepping stretch, ``stop`` closes it; the stretches in between (a paused
    clock while a planner plans, the final flush of a node graph's publishers) are left out.
    Times are passed in (wall from ``time.perf_counter()``, sim from the simulation), so the
    bookkeeping is deterministic and testable.
    """

    def __init__(self) -> None:
        self.open: tuple[float, float] | None = None  # (wall, sim) at the start of the open stretch
        self.wall = 0.0  # [s] in the closed stretches
        self.sim = 0.0

    def start(self, wall: float, sim: float) -> None:
        if self.open is None:
            self.open = (wall, sim)

    def stop(self, wall: float, sim: float) -> None:
        self.wall, self.sim = self.totals(wall, sim)
        self.open = None

    def totals(self, wall: float, sim: float) -> tuple[float, float]:
        """Wall and sim time spent stepping up to (``wall``, ``sim``), now [s]."""
        if self.open is None:
            return self.wall, self.sim
        return self.wall + wall - self.open[0], self.sim + sim - self.open[1]

    def rtf(self, wall: float, sim: float) -> float:
        stepping_wall, stepping_sim = self.totals(wall, sim)
        return stepping_sim / stepping_wall if stepping_wall > 0 else 0.0
