"""Review plot of one planned jump: CoM, centroidal momentum, contact forces, joint torques, contact schedule.

ROS-free; matplotlib with the Agg backend (no display needed).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from cdm_planner.joint_torques import TorqueReport
from cdm_planner.kinodynamic import Trajectory

_POINTS = ("l_heel", "l_toe", "r_heel", "r_toe")


def _shade_flight(ax, trajectory: Trajectory) -> None:
    t, S = trajectory.t, trajectory.stance
    flight = t[~S]
    if flight.size:
        ax.axvspan(flight[0] - trajectory.spec.dt, flight[-1] + trajectory.spec.dt, color="0.9", zorder=0)


def plot_trajectory(trajectory: Trajectory, torques: TorqueReport, path: Path) -> Path:
    """Write a 5-panel PNG of ``trajectory`` (flight shaded grey) to ``path``."""
    t = trajectory.t
    fig, axes = plt.subplots(5, 1, figsize=(8, 12), sharex=True, constrained_layout=True)
    spec = trajectory.spec
    title = f"{spec.name}: takeoff v_x {spec.takeoff_velocity_x:.2f} m/s"
    if spec.apex_rise is not None:
        title += f", apex rise {spec.apex_rise:.2f} m"
    s = trajectory.stats
    if s:
        title += f" — IPOPT {s.get('iterations')} it"
    fig.suptitle(title)

    ax = axes[0]
    ax.plot(t, trajectory.r[:, 0], label="r_x")
    ax.plot(t, trajectory.r[:, 2], label="r_z")
    ax.plot(t, trajectory.rho[:, 1, 2], "--", label="l_toe z")
    ax.plot(t, trajectory.rho[:, 0, 2], ":", label="l_heel z")
    ax.set_ylabel("CoM, foot [m]")

    ax = axes[1]
    for i, axis in enumerate("xyz"):
        ax.plot(t, trajectory.rd[:, i], label=f"ṙ_{axis} [m/s]")
    for i, axis in enumerate("xyz"):
        ax.plot(t, trajectory.h[:, i], "--", label=f"h_{axis} [N·m·s]")
    ax.set_ylabel("CoM velocity, ang. momentum")

    ax = axes[2]
    for i, name in enumerate(_POINTS):
        ax.plot(t, trajectory.f[:, i, 2], label=f"f_z {name}")
    ax.plot(t, trajectory.f[:, :, 0].sum(axis=1), "k--", label="Σ f_x")
    ax.set_ylabel("force [N]")

    ax = axes[3]
    ratio = torques.tau / torques.torque_limits
    for j, name in enumerate(torques.joint_names[:5]):
        ax.plot(t, ratio[:, j], label=name.removeprefix("l_"))
    ax.axhline(1.0, color="r", lw=0.8)
    ax.axhline(-1.0, color="r", lw=0.8)
    ax.set_ylabel("τ / τ_max (left leg)")

    ax = axes[4]
    ax.step(t, trajectory.stance.astype(float), where="mid", label="all 4 points in contact")
    ax.set_ylim(-0.1, 1.1)
    ax.set_yticks([0, 1], ["flight", "stance"])
    ax.set_xlabel("t [s]")
    for ax in axes:
        _shade_flight(ax, trajectory)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=3)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)
