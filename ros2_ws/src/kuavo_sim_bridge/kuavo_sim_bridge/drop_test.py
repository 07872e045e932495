"""Drop KUAVO onto the floor in MuJoCo and hold it standing with the joint-PD law.

ROS-free; the demo's current main job and the settling test use it. The robot
starts in the ``home`` keyframe raised by ``drop_height``, the hold law runs at
``control_rate`` (zero-order hold between physics steps) and the trace records
what a reviewer wants to see: base height, CoM, which of the four heel/toe
spheres touch the floor, and the torques.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from kuavo_description.model import KuavoModel
from kuavo_sim_bridge.config import NoiseConfig, SimConfig
from kuavo_sim_bridge.hold_controller import HoldGains, JointPdHold
from kuavo_sim_bridge.simulation import KuavoSim


@dataclass(frozen=True)
class DropTrace:
    """Samples at the control rate.

    Attributes:
        t: time [s], (n,).
        base_height: z of base_link [m], (n,).
        p_W_com: whole-body CoM [m], (n, 3).
        contact: heel/toe in contact (order of ``KuavoModel.contact_frames``), (n, 4) bool.
        tau: applied joint torques [N·m], (n, 10).
        qpos: MuJoCo qpos, (n, nq).
        warnings: MuJoCo warning counters summed at the end.
    """

    t: np.ndarray
    base_height: np.ndarray
    p_W_com: np.ndarray
    contact: np.ndarray
    tau: np.ndarray
    qpos: np.ndarray
    warnings: int


def contact_flags(kuavo: KuavoModel, data: mujoco.MjData) -> np.ndarray:
    """Which of the four contact spheres touch any other geom (bool, (4,))."""
    flags = np.zeros(len(kuavo.contact_geom_ids), dtype=bool)
    geoms = list(kuavo.contact_geom_ids)
    for i in range(data.ncon):
        c = data.contact[i]
        for g in (c.geom1, c.geom2):
            if g in geoms and c.dist <= 1e-4:
                flags[geoms.index(g)] = True
    return flags


def simulate_drop(
    kuavo: KuavoModel,
    drop_height: float = 0.05,
    duration: float = 3.0,
    control_rate: float = 500.0,
    gains: HoldGains | None = None,
) -> DropTrace:
    """Run the drop on :class:`KuavoSim` with noise off; deterministic."""
    sim = KuavoSim(SimConfig(control_rate_hz=control_rate, noise=NoiseConfig(enabled=False)), kuavo)
    model, data = sim.model, sim.data
    data.qpos[2] += drop_height
    mujoco.mj_forward(model, data)
    q_ref = data.qpos[kuavo.mj_qpos_index].copy()
    hold = JointPdHold(kuavo.joint_names, kuavo.torque_limits, gains)
    n = round(duration * control_rate)
    rec = {k: [] for k in ("t", "z", "com", "contact", "tau", "qpos")}
    for _ in range(n):
        tau = sim.step(hold.torques(q_ref, data.qpos[kuavo.mj_qpos_index], data.qvel[kuavo.mj_qvel_index]))
        rec["t"].append(data.time)
        rec["z"].append(data.qpos[2])
        rec["com"].append(data.subtree_com[kuavo.base_body_id].copy())
        rec["contact"].append(contact_flags(kuavo, data))
        rec["tau"].append(tau)
        rec["qpos"].append(data.qpos.copy())
    return DropTrace(
        t=np.array(rec["t"]),
        base_height=np.array(rec["z"]),
        p_W_com=np.array(rec["com"]),
        contact=np.array(rec["contact"]),
        tau=np.array(rec["tau"]),
        qpos=np.array(rec["qpos"]),
        warnings=int(sum(w.number for w in data.warning)),
    )


def render_keyframes(
    kuavo: KuavoModel, qpos_frames: list[np.ndarray], path: Path, width: int = 480, height: int = 480
) -> None:
    """Render MuJoCo frames side by side into one PNG (needs MUJOCO_GL=egl headless)."""
    from PIL import Image

    model = kuavo.mj_model
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.distance, camera.azimuth, camera.elevation = 2.4, 135.0, -12.0
    images = []
    with mujoco.Renderer(model, height, width) as renderer:
        for qpos in qpos_frames:
            data.qpos[:] = qpos
            mujoco.mj_forward(model, data)
            camera.lookat[:] = (data.qpos[0], data.qpos[1], 0.55)
            renderer.update_scene(data, camera)
            images.append(renderer.render().copy())
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.concatenate(images, axis=1)).save(path)
