"""Joint-PD "hold posture" law: the fallback / test controller, not the paper's controller.

ROS-free. τ_j = clip(k_p,j (q_ref,j − q_j) − k_d,j q̇_j, ±τ_max,j) per leg joint,
with gains given by joint-name pattern. It keeps KUAVO standing so that the
simulation, the estimator and the recorder can be exercised before the real
whole-body controller exists, and it is what a safe mode falls back to.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class HoldGains:
    """PD gains by joint type (the name without the ``l_``/``r_`` prefix).

    The ankle stiffness must exceed m g h / 2 ≈ 100 N·m/rad (34.5 kg, CoM 0.6 m
    above the ankles, two ankles) or the robot topples like an inverted pendulum.
    The damping is a compromise measured in simulation: higher damping settles
    the fore-aft rocking on the line feet faster but makes the light foot and
    shank chatter once commands arrive a tick or two late (realtime mode);
    these gains stay stable with a 2-tick (4 ms) command delay and settle to
    < 1 mm of base motion within 5 s.

    Attributes:
        kp: stiffness [N·m/rad] per joint type.
        kd: damping [N·m·s/rad] per joint type.
    """

    kp: dict[str, float] = field(
        default_factory=lambda: {
            "hip_yaw": 150.0,
            "hip_roll": 300.0,
            "hip_pitch": 300.0,
            "knee_pitch": 300.0,
            "ankle_pitch": 200.0,
        }
    )
    kd: dict[str, float] = field(
        default_factory=lambda: {
            "hip_yaw": 3.0,
            "hip_roll": 10.0,
            "hip_pitch": 10.0,
            "knee_pitch": 10.0,
            "ankle_pitch": 4.0,
        }
    )

    def arrays(self, joint_names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(k_p, k_d) in the order of ``joint_names`` (e.g. ``l_hip_yaw``)."""
        kinds = [name.split("_", 1)[1] for name in joint_names]
        missing = sorted({k for k in kinds if k not in self.kp or k not in self.kd})
        if missing:
            raise KeyError(f"no hold gains for joint types {missing}; known: {sorted(self.kp)}")
        return np.array([self.kp[k] for k in kinds]), np.array([self.kd[k] for k in kinds])


class JointPdHold:
    """The hold law for a fixed joint order; stateless apart from its gains."""

    def __init__(self, joint_names: tuple[str, ...], torque_limits: np.ndarray, gains: HoldGains | None = None):
        self.joint_names = tuple(joint_names)
        self.kp, self.kd = (gains or HoldGains()).arrays(self.joint_names)
        self.torque_limits = np.asarray(torque_limits, dtype=float)
        if self.torque_limits.shape != (len(self.joint_names),) or np.any(self.torque_limits <= 0):
            raise ValueError("torque_limits must be positive, one per joint")

    def torques(self, q_ref: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Joint torques [N·m] for joint positions q [rad] and rates qd [rad/s]."""
        n = len(self.joint_names)
        for name, x in (("q_ref", q_ref), ("q", q), ("qd", qd)):
            x = np.asarray(x)
            if x.shape != (n,):
                raise ValueError(f"{name} must have shape ({n},), got {x.shape}")
            if not np.isfinite(x).all():
                raise ValueError(f"{name} contains non-finite values: {x}")
        tau = self.kp * (np.asarray(q_ref) - q) - self.kd * np.asarray(qd)
        return np.clip(tau, -self.torque_limits, self.torque_limits)
