"""In-process closed loop without the MPC: MuJoCo → estimator → CMIK (standing target) → WBC.

ROS-free: the same core objects the nodes wrap, composed directly with :class:`KuavoSim`
(no DDS), for fast tests and benchmarks. The standing target holds the CoM, the feet and
a level torso where the robot starts, with zero momentum; a disturbance (e.g. a 50 N,
0.1 s push) tests that the WBC recovers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from kuavo_description.model import KuavoModel, load_kuavo, tilt_deg
from kuavo_description.typed_config import ConfigError, from_dict
from kuavo_sim_bridge.config import SimConfig
from kuavo_sim_bridge.estimator import BaseEstimator, EstimatorConfig
from kuavo_sim_bridge.simulation import Disturbance, KuavoSim, SensorFrame
from momentum_ik.cmik import CentroidalTarget, SimplifiedCmik
from momentum_ik.config import CmikConfig, WbcConfig
from momentum_ik.ik_controller import level_rotation
from momentum_ik.wbc import WbcFailed, WbcReference, WholeBodyController


@dataclass(frozen=True)
class StandScenario:
    """Attributes:
    duration: simulated time [s].
    control_rate_hz: IK + WBC rate [Hz].
    physics_rate_hz: MuJoCo rate [Hz].
    seed: noise seed.
    noise: measurement noise on (the estimator then sees noisy sensors).
    disturbances: torso wrenches to apply.
    """

    duration: float = 5.0
    control_rate_hz: float = 500.0
    physics_rate_hz: float = 1000.0
    seed: int = 0
    noise: bool = True
    disturbances: tuple[Disturbance, ...] = ()
    cmik: CmikConfig = field(default_factory=CmikConfig)
    wbc: WbcConfig = field(default_factory=WbcConfig)


@dataclass(frozen=True)
class StandTrace:
    """Samples at the control rate (ground truth from MuJoCo, for evaluation only)."""

    t: np.ndarray  # [s] (n,)
    p_W_com: np.ndarray  # (n, 3) [m]
    p_W_base: np.ndarray  # (n, 3) [m]
    tilt_deg: np.ndarray  # torso tilt from vertical (n,)
    tau: np.ndarray  # applied torques (n, 10) [N·m]
    fallen: bool
    reason: str
    wbc_failures: int
    ik_time: np.ndarray  # per tick [s]
    wbc_time: np.ndarray  # per tick [s]


def foot_contacts(frame: SensorFrame) -> np.ndarray:
    """Heel/toe stance flags from the foot sensing (both points of a foot share it)."""
    left, right = frame.feet["l_sole"].in_contact, frame.feet["r_sole"].in_contact
    return np.array([left, left, right, right])


def estimate_to_pin(kuavo: KuavoModel, estimate, frame: SensorFrame) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio (q, v) from the base estimate and the encoders."""
    q = np.zeros(kuavo.pin_model.nq)
    v = np.zeros(kuavo.pin_model.nv)
    q[0:3], q[3:7] = estimate.p_W_base, estimate.quat_WB_xyzw
    v[0:3], v[3:6] = estimate.v_B_base, estimate.omega_B
    q[kuavo.pin_q_index] = frame.joints.position
    v[kuavo.pin_v_index] = frame.joints.velocity
    q[3:7] /= float(np.linalg.norm(q[3:7]))  # as the nodes' /odom decoding does (state_codec.configuration)
    return q, v


def standing_target(kuavo: KuavoModel, ik: SimplifiedCmik, q: np.ndarray) -> CentroidalTarget:
    """Hold the CoM, the contact points and a level torso (yaw kept) of configuration q."""
    ik.kin.update(q)
    return CentroidalTarget(
        p_W_com=ik.kin.p_W_com.copy(),
        v_W_com=np.zeros(3),
        h=np.zeros(3),
        p_W_contacts=ik.kin.p_W_contacts.copy(),
        v_W_contacts=np.zeros((4, 3)),
        R_W_torso_nominal=level_rotation(ik.kin.R_WB),
    )


def make_sim(
    kuavo: KuavoModel,
    control_rate_hz: float,
    physics_rate_hz: float,
    seed: int,
    noise: bool,
    disturbances: tuple[Disturbance, ...] = (),
    overrides: dict | None = None,
) -> KuavoSim:
    """The simulated robot of an in-process loop, with its disturbances scheduled.

    ``overrides``: other :class:`~kuavo_sim_bridge.config.SimConfig` fields (e.g. ``sole_contact_timeconst``).
    """
    sim = KuavoSim(sim_config(control_rate_hz, physics_rate_hz, seed, noise, overrides), kuavo)
    for d in disturbances:
        sim.add_disturbance(d)
    return sim


def sim_config(
    control_rate_hz: float, physics_rate_hz: float, seed: int, noise: bool, overrides: dict | None = None
) -> SimConfig:
    """A scenario's :class:`SimConfig`: its rates, seed and noise switch, and ``overrides``, any
    other field (the in-process loops and the node-graph runner check a scenario's
    ``sim_overrides`` through this one function).

    Raises:
        ConfigError: ``overrides`` sets one of the scenario's own fields, names an unknown
            field, or gives a value of the wrong type or out of range.
    """
    own = {
        "control_rate_hz": control_rate_hz,
        "physics_rate_hz": physics_rate_hz,
        "seed": seed,
        "noise": {"enabled": noise},
    }
    overrides = overrides or {}
    clash = sorted(set(overrides) & set(own))
    if clash:
        raise ConfigError(f"set {', '.join(clash)} through the scenario's own fields")
    return from_dict(SimConfig, {**own, **overrides}, "sim_overrides: ")


class EstimatedState:
    """The state estimator fed from the sim's sensor frames; Pinocchio (q, v) for the controllers."""

    def __init__(self, kuavo: KuavoModel, dt: float, frame: SensorFrame, config: EstimatorConfig | None = None) -> None:
        self.kuavo, self.dt = kuavo, dt
        self.estimator = BaseEstimator(config, kuavo=kuavo)
        self.estimator.reset(frame.joints.position, frame.imu.quat_WI_xyzw)

    def update(self, frame: SensorFrame) -> tuple[np.ndarray, np.ndarray]:
        """One estimator step on the frame (its foot sensing decides contact)."""
        estimate = self.estimator.update(
            self.dt,
            frame.joints.position,
            frame.joints.velocity,
            frame.imu.quat_WI_xyzw,
            frame.imu.gyro_I,
            frame.imu.accel_I,
            foot_contacts(frame),
        )
        return estimate_to_pin(self.kuavo, estimate, frame)


def run_stand(scenario: StandScenario, kuavo: KuavoModel | None = None) -> StandTrace:
    """Run the loop; deterministic for a given scenario."""
    kuavo = kuavo or load_kuavo()
    s = scenario
    sim = make_sim(kuavo, s.control_rate_hz, s.physics_rate_hz, s.seed, s.noise, s.disturbances)
    dt = 1.0 / s.control_rate_hz
    ik = SimplifiedCmik(kuavo, s.cmik)
    wbc = WholeBodyController(kuavo, s.wbc)
    frame = sim.sense()
    state = EstimatedState(kuavo, dt, frame)
    q, v = state.update(frame)
    ik.reset(q)
    target = standing_target(kuavo, ik, q)
    v_ref_prev = np.zeros(kuavo.pin_model.nv)
    rec = {k: [] for k in ("t", "com", "base", "tilt", "tau", "ik", "wbc")}
    failures, fallen = 0, None
    for _ in range(round(s.duration * s.control_rate_hz)):
        started = time.perf_counter()
        ref = ik.step(target, dt)
        ik_done = time.perf_counter()
        try:
            out = wbc.solve(q, v, WbcReference(ref.q, ref.v, (ref.v - v_ref_prev) / dt, np.ones(4, bool)))
            tau = out.tau
        except WbcFailed:
            failures += 1
            tau = wbc.damping_torques(v)
        wbc_done = time.perf_counter()
        v_ref_prev = ref.v
        applied = sim.step(tau)
        frame = sim.sense()
        q, v = state.update(frame)
        truth = frame.truth
        rec["t"].append(frame.time)
        rec["com"].append(truth.p_W_com)
        rec["base"].append(truth.p_W_base)
        rec["tilt"].append(tilt_deg(truth.quat_WB_xyzw))
        rec["tau"].append(applied)
        rec["ik"].append(ik_done - started)
        rec["wbc"].append(wbc_done - ik_done)
        status = sim.fall_status()
        if status.fallen:
            fallen = status
            break
    return StandTrace(
        t=np.array(rec["t"]),
        p_W_com=np.array(rec["com"]),
        p_W_base=np.array(rec["base"]),
        tilt_deg=np.array(rec["tilt"]),
        tau=np.array(rec["tau"]),
        fallen=fallen is not None,
        reason=fallen.reason if fallen else "",
        wbc_failures=failures,
        ik_time=np.array(rec["ik"]),
        wbc_time=np.array(rec["wbc"]),
    )
