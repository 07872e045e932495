"""Floating-base state estimator: IMU + stance-leg kinematics, linear Kalman filter (ROS-free).

The filter follows the linear KF used by legged_control / MIT Cheetah:

* orientation R_WB and angular velocity ω_B come straight from the IMU (its
  frame is aligned with base_link; it sits at p_B_imu in base_link);
* the state x = [p_W_imu, v_W_imu, p_W_c1 … p_W_c4] (18) holds the IMU's position
  and velocity and the four heel/toe contact points. Filtering the IMU point,
  not the base origin, makes the accelerometer's prediction exact: the base's
  acceleration would need ω̇ × r + ω × (ω × r), and ω̇ reaches 50 rad/s² at
  launch and touchdown (ignoring it put 0.5 m/s errors on the velocity);
* prediction: p += v dt, v += (R_WB a_I + g) dt (a_I the accelerometer's specific
  force), contact points constant; a point not in stance gets a huge process
  noise, so the filter forgets it and, in flight, propagates ballistically;
* measurements for each stance point i, with r_i = R_WB (p_B_ci(q) − p_B_imu):
  p_W_ci − p = r_i (leg kinematics), ṗ_W_ci = 0 ⇒ v = −(ω_W × r_i + R_WB J_B_ci(q) q̇),
  and the flat-ground height p_W_ci,z = 0;
* optionally (``velocity_gate``), a point whose zero-velocity innovation fails a
  χ² gate keeps only its position rows that tick: at push-off the heel lifts while
  the foot still reads contact, and at touchdown the soles sink up to 16 mm into
  MuJoCo's soft contact within 18 ms; trusted as fixed, those points put 0.1 m/s on
  the takeoff velocity and 3 cm on the landing height (Case 3's 0.2 m jump replayed:
  3.4 → 1.1 cm with the gate);
* output: p_W_base = p − R_WB p_B_imu, v_W_base = v − ω_W × R_WB p_B_imu.

Contact is the foot sensing's decision (both points of a foot share it); the
estimator never reads ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from kuavo_description.model import KuavoModel, load_kuavo

GRAVITY_W = np.array([0.0, 0.0, -9.81])


@dataclass(frozen=True)
class EstimatorConfig:
    """Noise densities of the filter (standard deviations).

    Attributes:
        accel_noise: accelerometer process noise [m/s²].
        contact_position_noise: random walk of a stance point [m/s^0.5 scale, per step].
        swing_position_noise: process noise of a point not in contact [m] (forget it).
        kinematic_position_noise: leg-kinematics position measurement [m].
        kinematic_velocity_noise: leg-kinematics velocity measurement [m/s].
        ground_height_noise: flat-ground height measurement [m].
        velocity_gate: gate each stance point's zero-velocity innovation e: a point with
            e S⁻¹ e beyond ``velocity_gate_chi2`` (S its 3 × 3 block of the innovation
            covariance: lifting off, sinking into the ground at touchdown, slipping) gives no
            velocity measurement that tick. Off by default: it brings the landing's estimate
            3× closer to the truth, but the landing controllers, tuned on the ungated
            estimate, land fewer of Case 2's jumps with it (README).
        velocity_gate_chi2: the gate's bound; 16.27 is χ²(3)'s 99.9 % quantile.
        velocity_gate_timeout: the longest a point's velocity is rejected in a row [s]; past it
            the point is taken again until it passes the gate (a lasting disagreement is the
            filter's own velocity error, which only these rows correct; measured on Case 2's
            and Case 3's jumps: the longest legitimate rejection is 30 ticks, 60 ms).
    """

    accel_noise: float = 0.1
    contact_position_noise: float = 0.001
    swing_position_noise: float = 100.0
    kinematic_position_noise: float = 0.005
    kinematic_velocity_noise: float = 0.05
    ground_height_noise: float = 0.005
    velocity_gate: bool = False
    velocity_gate_chi2: float = 16.27
    velocity_gate_timeout: float = 0.1


@dataclass(frozen=True)
class BaseState:
    """Estimated floating-base state (what /odom carries)."""

    p_W_base: np.ndarray  # [m]
    v_W_base: np.ndarray  # [m/s]
    quat_WB_xyzw: np.ndarray
    omega_B: np.ndarray  # [rad/s]
    contact: np.ndarray  # (4,) bool, order of KuavoModel.contact_frames
    position_std: np.ndarray  # (3,) 1-σ of p_W_base [m]

    @property
    def R_WB(self) -> np.ndarray:
        x, y, z, w = self.quat_WB_xyzw
        return pin.Quaternion(w, x, y, z).toRotationMatrix()

    @property
    def v_B_base(self) -> np.ndarray:
        return self.R_WB.T @ self.v_W_base


class EstimatorInputError(ValueError):
    """Sensor input is non-finite or has the wrong size."""


class BaseEstimator:
    """The linear KF; call :meth:`update` once per control tick."""

    N_POINTS = 4

    def __init__(self, config: EstimatorConfig | None = None, kuavo: KuavoModel | None = None) -> None:
        self.config = config or EstimatorConfig()
        self.kuavo = kuavo or load_kuavo()
        self._data = self.kuavo.create_pin_data()
        self._q = self.kuavo.q_nominal.copy()
        self._q[0:3] = 0.0
        self._q[3:7] = (0.0, 0.0, 0.0, 1.0)
        self.initialized = False
        imu = self.kuavo.mj_model.site(self.kuavo.imu_site_id)
        if self.kuavo.mj_model.site_bodyid[self.kuavo.imu_site_id] != self.kuavo.base_body_id:
            raise ValueError("the IMU site must sit on base_link")
        self.p_B_imu = np.array(imu.pos, dtype=float)
        self.x = np.zeros(18)
        self.P = np.eye(18)
        self.gated = np.zeros(self.N_POINTS, dtype=bool)  # velocity rows rejected last update
        self._gated_for = np.zeros(self.N_POINTS)  # [s] rejected in a row
        self._q_cache: dict = {}
        self._h_cache: dict = {}
        self._f_cache: tuple[float, np.ndarray] = (float("nan"), np.eye(18))

    def _leg_kinematics(self, joint_position: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """p_B_ci (4, 3) and J_B_ci (4, 3, 10) with the base at the origin, unrotated."""
        model, data = self.kuavo.pin_model, self._data
        self._q[self.kuavo.pin_q_index] = joint_position
        pin.computeJointJacobians(model, data, self._q)
        pin.updateFramePlacements(model, data)
        p = np.empty((self.N_POINTS, 3))
        J = np.empty((self.N_POINTS, 3, len(self.kuavo.pin_v_index)))
        for i, fid in enumerate(self.kuavo.contact_frame_ids):
            p[i] = data.oMf[fid].translation
            J[i] = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3, self.kuavo.pin_v_index]
        return p, J

    def reset(self, joint_position: np.ndarray, quat_WB_xyzw: np.ndarray, p_W_base_xy: tuple = (0.0, 0.0)) -> None:
        """Start assuming the robot stands on flat ground at z = 0."""
        R_WB = _rotation(quat_WB_xyzw)
        p_B, _ = self._leg_kinematics(joint_position)
        p_W_rel = p_B @ R_WB.T
        height = -float(np.min(p_W_rel[:, 2]))
        self.x = np.zeros(18)
        p_W_base = np.array([p_W_base_xy[0], p_W_base_xy[1], height])
        self.x[0:3] = p_W_base + R_WB @ self.p_B_imu
        for i in range(self.N_POINTS):
            self.x[6 + 3 * i : 9 + 3 * i] = p_W_base + p_W_rel[i]
        self.P = np.diag([1e-4] * 3 + [1e-2] * 3 + [1e-4] * 12)
        self.initialized = True

    def _transition(self, dt: float) -> np.ndarray:
        if self._f_cache[0] != dt:
            F = np.eye(18)
            F[0:3, 3:6] = dt * np.eye(3)
            self._f_cache = (dt, F)
        return self._f_cache[1]

    def _process_noise(self, dt: float, mask: tuple[bool, ...]) -> np.ndarray:
        key = (dt, mask)
        if key not in self._q_cache:
            c = self.config
            Q = np.zeros((18, 18))
            Q[0:3, 0:3] = (c.accel_noise * dt * dt) ** 2 * np.eye(3)
            Q[3:6, 3:6] = (c.accel_noise * dt) ** 2 * np.eye(3)
            for i, stance in enumerate(mask):
                sigma = c.contact_position_noise if stance else c.swing_position_noise
                Q[6 + 3 * i : 9 + 3 * i, 6 + 3 * i : 9 + 3 * i] = sigma**2 * np.eye(3)
            self._q_cache[key] = Q
        return self._q_cache[key]

    def _velocity_gate(self, innovation: np.ndarray, S: np.ndarray, active: np.ndarray, dt: float) -> np.ndarray:
        """Rows to keep: all but the velocity rows of the points beyond ``velocity_gate_chi2``
        (for at most ``velocity_gate_timeout`` in a row)."""
        c = self.config
        keep = np.ones(len(innovation), dtype=bool)
        for j, point in enumerate(active):
            rows = slice(7 * j + 3, 7 * j + 6)
            e = innovation[rows]
            if e @ np.linalg.solve(S[rows, rows], e) <= c.velocity_gate_chi2:
                self._gated_for[point] = 0.0
            elif self._gated_for[point] < c.velocity_gate_timeout:
                keep[rows] = False
                self.gated[point] = True
                self._gated_for[point] += dt
        return keep

    def _measurement(self, mask: tuple[bool, ...]) -> tuple[np.ndarray, np.ndarray]:
        """H and the measurement covariance for the stance points in ``mask`` (7 rows each)."""
        if mask not in self._h_cache:
            c = self.config
            rows, variances = [], []
            for i in (i for i, stance in enumerate(mask) if stance):
                ci = 6 + 3 * i
                H = np.zeros((7, 18))
                H[0:3, 0:3] = -np.eye(3)  # p_ci − p = R (p_B_ci − p_B_imu)
                H[0:3, ci : ci + 3] = np.eye(3)
                H[3:6, 3:6] = np.eye(3)  # v = −(ω × r + R J q̇)
                H[6, ci + 2] = 1.0  # p_ci,z = 0 (flat ground)
                rows.append(H)
                variances += [c.kinematic_position_noise**2] * 3 + [c.kinematic_velocity_noise**2] * 3
                variances.append(c.ground_height_noise**2)
            self._h_cache[mask] = (np.vstack(rows), np.diag(variances))
        return self._h_cache[mask]

    def update(
        self,
        dt: float,
        joint_position: np.ndarray,
        joint_velocity: np.ndarray,
        quat_WI_xyzw: np.ndarray,
        gyro_I: np.ndarray,
        accel_I: np.ndarray,
        contact: np.ndarray,
    ) -> BaseState:
        """One predict + correct step; returns the new estimate."""
        n = len(self.kuavo.joint_names)
        for name, value, size in (
            ("joint_position", joint_position, n),
            ("joint_velocity", joint_velocity, n),
            ("quat_WI_xyzw", quat_WI_xyzw, 4),
            ("gyro_I", gyro_I, 3),
            ("accel_I", accel_I, 3),
            ("contact", contact, self.N_POINTS),
        ):
            arr = np.asarray(value, dtype=float)
            if arr.shape != (size,) or not np.isfinite(arr).all():
                raise EstimatorInputError(f"{name} must be {size} finite values, got {value!r}")
        if not dt > 0.0:
            raise EstimatorInputError(f"dt must be positive, got {dt}")
        contact = np.asarray(contact, dtype=bool)
        quat = np.asarray(quat_WI_xyzw, dtype=float) / np.linalg.norm(quat_WI_xyzw)
        if not self.initialized:
            self.reset(joint_position, quat)
        R_WB = _rotation(quat)
        gyro = np.asarray(gyro_I, dtype=float)
        omega_W = R_WB @ gyro

        # Predict: p += v dt + a dt²/2, v += a dt, contact points constant.
        a_W = R_WB @ np.asarray(accel_I, dtype=float) + GRAVITY_W
        F = self._transition(dt)
        self.x = F @ self.x
        self.x[0:3] += 0.5 * a_W * dt * dt
        self.x[3:6] += a_W * dt
        mask = tuple(bool(c) for c in contact)
        self.P = F @ self.P @ F.T + self._process_noise(dt, mask)

        # Correct with every stance point: relative position, zero velocity, ground height.
        self.gated = np.zeros(self.N_POINTS, dtype=bool)
        self._gated_for[~contact] = 0.0
        if any(mask):
            p_B, J_B = self._leg_kinematics(np.asarray(joint_position, dtype=float))
            r_W = (p_B - self.p_B_imu) @ R_WB.T  # (4, 3) IMU → contact point
            v_rel_W = (J_B @ np.asarray(joint_velocity, dtype=float)) @ R_WB.T  # (4, 3)
            v_meas = -(_cross_rows(omega_W, r_W) + v_rel_W)
            active = np.flatnonzero(contact)
            y = np.concatenate([np.concatenate([r_W[i], v_meas[i], (0.0,)]) for i in active])
            H, R_noise = self._measurement(mask)
            S = H @ self.P @ H.T + R_noise
            if self.config.velocity_gate:
                keep = self._velocity_gate(y - H @ self.x, S, active, dt)
                if not keep.all():
                    y, H, R_noise = y[keep], H[keep], R_noise[np.ix_(keep, keep)]
                    S = H @ self.P @ H.T + R_noise
            K = np.linalg.solve(S, H @ self.P).T
            self.x = self.x + K @ (y - H @ self.x)
            self.P = self.P - K @ H @ self.P
            self.P = 0.5 * (self.P + self.P.T)
        r_imu_W = R_WB @ self.p_B_imu
        w, r = omega_W, r_imu_W
        return BaseState(
            p_W_base=self.x[0:3] - r_imu_W,
            v_W_base=self.x[3:6]
            - np.array([w[1] * r[2] - w[2] * r[1], w[2] * r[0] - w[0] * r[2], w[0] * r[1] - w[1] * r[0]]),
            quat_WB_xyzw=quat,
            omega_B=gyro.copy(),
            contact=contact.copy(),
            position_std=np.sqrt(np.diag(self.P)[0:3]),
        )


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b_i for each row b_i of b (np.cross is slow for small arrays)."""
    return np.column_stack(
        (a[1] * b[:, 2] - a[2] * b[:, 1], a[2] * b[:, 0] - a[0] * b[:, 2], a[0] * b[:, 1] - a[1] * b[:, 0])
    )


def _rotation(quat_xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = quat_xyzw
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
