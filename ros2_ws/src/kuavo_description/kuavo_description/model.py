"""Loader API: the KUAVO model for Pinocchio and MuJoCo, with one joint order.

ROS-free. Typical use::

    from kuavo_description.model import load_kuavo
    kuavo = load_kuavo()
    data = kuavo.pin_model.createData()
    q = kuavo.q_nominal.copy()

Conventions:

* Pinocchio: ``q = [p_W_base (3), quat_WB (x, y, z, w), joints (10)]`` (nq = 17),
  ``v = [v_B_base (3), ω_B (3), joint rates (10)]`` (nv = 16, the paper's q ∈ R^16
  velocities; base twist in the base frame).
* MuJoCo: ``qpos = [p_W_base (3), quat_WB (w, x, y, z), joints]``,
  ``qvel = [v_W_base (3, world frame), ω_B (3, base frame), joint rates]``.

:meth:`KuavoModel.pin_q_from_mj` and friends convert between the two by joint
*name*, so neither side relies on the other's ordering.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from kuavo_description.parameters import CONTACT_POINTS, KUAVO, KuavoParameters
from kuavo_description.typed_config import load_yaml

PACKAGE_NAME = "kuavo_description"


class ModelFileNotFound(FileNotFoundError):
    """A model file is neither installed nor in the source tree."""


def package_share_dir() -> Path:
    """Directory holding ``urdf/``, ``mjcf/`` and ``config/`` of this package.

    The installed share directory (ament index) when the workspace is built and
    sourced, else the source tree next to this module.
    """
    source_dir = Path(__file__).resolve().parents[1]
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            share = Path(get_package_share_directory(PACKAGE_NAME))
            if (share / "mjcf" / "scene.xml").exists():
                return share
        except (PackageNotFoundError, OSError):  # not installed, or no AMENT_PREFIX_PATH
            pass
    except ImportError:  # plain numpy/pinocchio environment without ament
        pass
    if (source_dir / "mjcf" / "scene.xml").exists():
        return source_dir
    raise ModelFileNotFound(f"no mjcf/scene.xml in the {PACKAGE_NAME} share directory nor in {source_dir}")


def urdf_path() -> Path:
    return package_share_dir() / "urdf" / "kuavo.urdf"


def mjcf_path(scene: bool = True) -> Path:
    """``scene.xml`` (robot + floor + light) or the bare robot ``kuavo.xml``."""
    return package_share_dir() / "mjcf" / ("scene.xml" if scene else "kuavo.xml")


def calibration_path() -> Path:
    return package_share_dir() / "config" / "inertia_calibration.yaml"


@dataclass(frozen=True)
class InertiaCalibration:
    """k_ξ of Eq. (13) as fitted by :mod:`kuavo_description.calibration`."""

    k_xi: np.ndarray  # (3,) [kg] for x, y (times ‖ξ‖²) and [kg·m²] for z
    r_squared: np.ndarray  # (3,) R² of the x, y fits; z: NaN (constant model)
    model_sha256: str  # URDF hash the fit was made on

    @classmethod
    def load(cls, path: Path | None = None) -> InertiaCalibration:
        path = path or calibration_path()
        raw = load_yaml(path.read_text())
        return cls(
            k_xi=np.array(raw["k_xi"], dtype=float),
            r_squared=np.array([raw["r_squared"][a] for a in ("x", "y")] + [np.nan]),
            model_sha256=str(raw["model_sha256"]),
        )


class KuavoModel:
    """Immutable model structure; create data objects with the ``create_*`` methods."""

    def __init__(self, params: KuavoParameters = KUAVO) -> None:
        self.params = params
        self.urdf_path = urdf_path()
        self.mjcf_path = mjcf_path(scene=True)
        self.pin_model: pin.Model = pin.buildModelFromUrdf(str(self.urdf_path), pin.JointModelFreeFlyer())
        self.mj_model: mujoco.MjModel = mujoco.MjModel.from_xml_path(str(self.mjcf_path))
        self.joint_names: tuple[str, ...] = params.leg_joint_names
        self.contact_frames: tuple[str, ...] = CONTACT_POINTS
        self.sole_frames: tuple[str, ...] = ("l_sole", "r_sole")

        pm, mm = self.pin_model, self.mj_model
        # Armature (reflected rotor inertia) on both sides, so mass matrices agree.
        armature = np.zeros(pm.nv)
        armature[6:] = params.joint_armature
        pm.armature = armature

        def pin_joint(name: str) -> pin.JointModel:
            if not pm.existJointName(name):
                raise KeyError(f"joint {name!r} not in the URDF; joints: {list(pm.names)}")
            return pm.joints[pm.getJointId(name)]

        def mj_id(obj: mujoco.mjtObj, name: str) -> int:
            i = mujoco.mj_name2id(mm, obj, name)
            if i < 0:
                raise KeyError(f"{obj.name} {name!r} not in the MJCF")
            return i

        self.pin_q_index = np.array([pin_joint(n).idx_q for n in self.joint_names])
        self.pin_v_index = np.array([pin_joint(n).idx_v for n in self.joint_names])
        mj_joints = [mj_id(mujoco.mjtObj.mjOBJ_JOINT, n) for n in self.joint_names]
        self.mj_qpos_index = np.array([mm.jnt_qposadr[j] for j in mj_joints])
        self.mj_qvel_index = np.array([mm.jnt_dofadr[j] for j in mj_joints])
        self.mj_actuator_index = np.array([mj_id(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in self.joint_names])
        self.base_body_id = mj_id(mujoco.mjtObj.mjOBJ_BODY, "base_link")
        self.imu_site_id = mj_id(mujoco.mjtObj.mjOBJ_SITE, "imu")
        self.contact_site_ids = np.array([mj_id(mujoco.mjtObj.mjOBJ_SITE, n) for n in self.contact_frames])
        self.contact_geom_ids = np.array(
            [mj_id(mujoco.mjtObj.mjOBJ_GEOM, f"{n}_collision") for n in self.contact_frames]
        )
        self.contact_frame_ids = tuple(int(pm.getFrameId(n)) for n in self.contact_frames)
        self.sole_frame_ids = tuple(int(pm.getFrameId(n)) for n in self.sole_frames)

        joints = {f"{side}_{j.name}": j for side in ("l", "r") for j in params.joints}
        self.torque_limits = np.array([joints[n].peak_torque for n in self.joint_names])
        self.velocity_limits = np.array([joints[n].velocity_limit for n in self.joint_names])
        self.position_lower = np.array([joints[n].lower for n in self.joint_names])
        self.position_upper = np.array([joints[n].upper for n in self.joint_names])

    # -- data ---------------------------------------------------------------
    def create_pin_data(self) -> pin.Data:
        return self.pin_model.createData()

    def create_mj_data(self, keyframe: str | None = "home") -> mujoco.MjData:
        """MuJoCo data, reset to ``keyframe`` (``None``: the model's qpos0)."""
        data = mujoco.MjData(self.mj_model)
        if keyframe is not None:
            mujoco.mj_resetDataKeyframe(self.mj_model, data, self.keyframe_id(keyframe))
        mujoco.mj_forward(self.mj_model, data)
        return data

    def keyframe_id(self, name: str) -> int:
        i = mujoco.mj_name2id(self.mj_model, mujoco.mjtObj.mjOBJ_KEY, name)
        if i < 0:
            raise KeyError(f"keyframe {name!r} not in the MJCF")
        return i

    # -- nominal posture and calibration --------------------------------------
    @cached_property
    def q_nominal(self) -> np.ndarray:
        """Nominal posture q* (Eq. 7, 18): the ``home`` keyframe, as Pinocchio q (17,)."""
        return self.pin_q_from_mj(self.mj_model.key_qpos[self.keyframe_id("home")])

    @cached_property
    def calibration(self) -> InertiaCalibration:
        return InertiaCalibration.load()

    @property
    def k_xi(self) -> np.ndarray:
        """k_ξ of Eq. (13), from ``config/inertia_calibration.yaml``."""
        return self.calibration.k_xi

    @property
    def total_mass(self) -> float:
        return float(pin.computeTotalMass(self.pin_model))

    # -- conversions ----------------------------------------------------------
    def pin_q_from_mj(self, qpos: np.ndarray) -> np.ndarray:
        """MuJoCo qpos -> Pinocchio q."""
        qpos = np.asarray(qpos, dtype=float)
        q = np.zeros(self.pin_model.nq)
        q[0:3] = qpos[0:3]
        q[3:6] = qpos[4:7]
        q[6] = qpos[3]
        q[self.pin_q_index] = qpos[self.mj_qpos_index]
        return q

    def mj_qpos_from_pin(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio q -> MuJoCo qpos."""
        q = np.asarray(q, dtype=float)
        qpos = np.zeros(self.mj_model.nq)
        qpos[0:3] = q[0:3]
        qpos[3] = q[6]
        qpos[4:7] = q[3:6]
        qpos[self.mj_qpos_index] = q[self.pin_q_index]
        return qpos

    def pin_v_from_mj(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """MuJoCo qvel -> Pinocchio v (base linear velocity rotated into the base frame)."""
        qpos, qvel = np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)
        R_WB = _quat_wxyz_to_matrix(qpos[3:7])
        v = np.zeros(self.pin_model.nv)
        v[0:3] = R_WB.T @ qvel[0:3]
        v[3:6] = qvel[3:6]
        v[self.pin_v_index] = qvel[self.mj_qvel_index]
        return v

    def mj_qvel_from_pin(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Pinocchio v -> MuJoCo qvel."""
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        R_WB = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        qvel = np.zeros(self.mj_model.nv)
        qvel[0:3] = R_WB @ v[0:3]
        qvel[3:6] = v[3:6]
        qvel[self.mj_qvel_index] = v[self.pin_v_index]
        return qvel

    def random_configuration(self, rng: np.random.Generator, base_box: float = 1.0) -> np.ndarray:
        """Uniform in-limit joint angles, random base pose (position in ±base_box m)."""
        q = np.zeros(self.pin_model.nq)
        q[0:3] = rng.uniform(-base_box, base_box, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        q[self.pin_q_index] = rng.uniform(self.position_lower, self.position_upper)
        return q


def tilt_deg(quat_xyzw: np.ndarray) -> np.ndarray | float:
    """Angle between the base's z axis and the world's vertical [deg], of (x, y, z, w)
    quaternions (unit, broadcast over leading axes): cos θ = R_zz = 1 − 2(x² + y²)."""
    quat = np.asarray(quat_xyzw, dtype=float)
    x, y = quat[..., 0], quat[..., 1]
    return np.degrees(np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0)))


def pitch_deg(quat_xyzw: np.ndarray) -> np.ndarray | float:
    """The base's pitch [deg] of (x, y, z, w) quaternions (unit, broadcast over leading axes):
    the Z-Y-X (yaw-pitch-roll) Euler pitch, sin θ = −R_zx = 2(wy − xz), positive when the torso
    leans toward +x (the pitch of ``pinocchio.rpy.matrixToRpy`` and of ``./kuavo review``)."""
    quat = np.asarray(quat_xyzw, dtype=float)
    x, y, z, w = (quat[..., i] for i in range(4))
    return np.degrees(np.arcsin(np.clip(2.0 * (w * y - x * z), -1.0, 1.0)))


def interpolate_quaternions(t: np.ndarray, t_knots: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    """(x, y, z, w) quaternions at times ``t`` (n,), slerped between the knots' (K, 4) at
    ``t_knots`` (K,, increasing) and held at the ends; the result is (n, 4), unit.

    Along the shorter arc: q(a) = q₀ sin((1 − a)θ)/sin θ + q₁ sin(aθ)/sin θ with cos θ = |q₀·q₁|
    (a linear blend, normalised, below θ = 1e-6). Vectorised over t; Pinocchio's
    ``Quaternion.slerp`` is the test's oracle.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    t_knots, quat_xyzw = np.asarray(t_knots, dtype=float), np.asarray(quat_xyzw, dtype=float)
    if t_knots.ndim != 1 or t_knots.size < 1 or quat_xyzw.shape != (t_knots.size, 4):
        raise ValueError(f"need K knot times and (K, 4) quaternions, got {t_knots.shape} and {quat_xyzw.shape}")
    quats = quat_xyzw / np.linalg.norm(quat_xyzw, axis=1, keepdims=True)
    i = np.clip(np.searchsorted(t_knots, t, side="right") - 1, 0, max(t_knots.size - 2, 0))
    j = np.minimum(i + 1, t_knots.size - 1)
    span = t_knots[j] - t_knots[i]
    a = np.clip(np.divide(t - t_knots[i], span, out=np.zeros_like(t), where=span > 0.0), 0.0, 1.0)[:, None]
    q0, q1 = quats[i], quats[j]
    dot = np.sum(q0 * q1, axis=1, keepdims=True)
    q1 = np.where(dot < 0.0, -q1, q1)
    theta = np.arccos(np.clip(np.abs(dot), 0.0, 1.0))
    small = theta < 1e-6
    sin_theta = np.where(small, 1.0, np.sin(theta))
    w0 = np.where(small, 1.0 - a, np.sin((1.0 - a) * theta) / sin_theta)
    w1 = np.where(small, a, np.sin(a * theta) / sin_theta)
    out = w0 * q0 + w1 * q1
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def _quat_wxyz_to_matrix(quat_wxyz: np.ndarray) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat_wxyz, dtype=float) / np.linalg.norm(quat_wxyz))
    return mat.reshape(3, 3)


_CACHE: dict[int, KuavoModel] = {}


def load_kuavo(params: KuavoParameters = KUAVO) -> KuavoModel:
    """The KUAVO model (cached per parameter set; treat it as read-only)."""
    key = id(params)
    if key not in _CACHE:
        _CACHE[key] = KuavoModel(params)
    return _CACHE[key]
