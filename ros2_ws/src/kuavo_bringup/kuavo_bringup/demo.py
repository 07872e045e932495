"""``./kuavo demo``: the workspace's main job, in its current size.

Until the closed jumping loop exists, the demo does what can honestly be done
now, in two parts:

1. in-process (core objects + MuJoCo, no DDS): load the KUAVO model, drop it
   from 5 cm above its ``home`` posture, hold it standing with the joint-PD
   fallback law, and write ``runs/<timestamp>-drop/`` (``summary.json``,
   ``drop.png`` with base height, CoM and heel/toe contacts, ``keyframes.png``);
2. the node graph (sim, estimator, hold controller, recorder as separate
   processes, lockstep): stand 5 s with a 20 N·m pitch torque on the torso at
   t = 2 s for 0.1 s, recorded to ``runs/<timestamp>-graph/bag`` (rosbag2 MCAP).

Exit status 0 only if the robot ends standing in both.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from datetime import datetime
from pathlib import Path

import numpy as np

from kuavo_description.model import load_kuavo
from kuavo_sim_bridge.drop_test import DropTrace, render_keyframes, simulate_drop


def plot_drop(trace: DropTrace, names: tuple[str, ...], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True, constrained_layout=True)
    axes[0].plot(trace.t, trace.base_height, label="base_link z")
    axes[0].plot(trace.t, trace.p_W_com[:, 2], label="CoM z")
    axes[0].set_ylabel("height [m]")
    axes[0].legend()
    for i, name in enumerate(names):
        axes[1].step(trace.t, trace.contact[:, i] * 0.8 + i, where="post", label=name)
    axes[1].set_yticks(np.arange(len(names)) + 0.4, names)
    axes[1].set_ylabel("in contact")
    axes[2].plot(trace.t, np.abs(trace.tau).max(axis=1))
    axes[2].set_ylabel("max |τ| [N·m]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle("KUAVO drop from 5 cm, joint-PD hold (fallback controller)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_demo(out_root: Path, duration: float = 4.0, drop_height: float = 0.05, render: bool = True) -> int:
    started = time.perf_counter()
    kuavo = load_kuavo()
    out = out_root / f"{datetime.now().strftime('%Y%m%d-%H%M%S')}-drop"
    out.mkdir(parents=True, exist_ok=True)
    print(
        f"[demo] KUAVO model: {kuavo.total_mass:.3f} kg, {kuavo.pin_model.nv} DoF "
        f"(6 base + {len(kuavo.joint_names)} leg joints), contacts {', '.join(kuavo.contact_frames)}"
    )
    print(f"[demo] dropping from {drop_height * 100:.0f} cm above 'home', holding with joint PD for {duration:.1f} s")
    trace = simulate_drop(kuavo, drop_height=drop_height, duration=duration)
    touchdown = int(np.argmax(trace.contact.any(axis=1)))
    last = slice(-int(0.5 * len(trace.t) / duration), None)  # last 0.5 s
    standing = bool(trace.contact[last].all() and trace.base_height[-1] > 0.5)
    summary = {
        "scenario": "drop_and_hold",
        "controller": "joint-PD hold (fallback; the CDM-MPC loop is not built yet)",
        "total_mass_kg": kuavo.total_mass,
        "dof": kuavo.pin_model.nv,
        "drop_height_m": drop_height,
        "duration_s": duration,
        "touchdown_time_s": float(trace.t[touchdown]),
        "final_base_height_m": float(trace.base_height[-1]),
        "final_com_m": trace.p_W_com[-1].tolist(),
        "contacts_last_0.5s": dict(zip(kuavo.contact_frames, trace.contact[last].all(axis=0).tolist(), strict=True)),
        "peak_torque_nm": dict(zip(kuavo.joint_names, np.abs(trace.tau).max(axis=0).round(3).tolist(), strict=True)),
        "mujoco_warnings": trace.warnings,
        "standing": standing,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    plot_drop(trace, kuavo.contact_frames, out / "drop.png")
    if render:
        try:
            render_keyframes(
                kuavo,
                [trace.qpos[0], trace.qpos[min(touchdown + 25, len(trace.t) - 1)], trace.qpos[-1]],
                out / "keyframes.png",
            )
        except Exception as exc:  # no EGL/OSMesa: the numbers and plots are still there
            print(f"[demo] keyframes not rendered ({type(exc).__name__}: {exc}); set MUJOCO_GL=egl")
    print(
        f"[demo] touchdown at t = {trace.t[touchdown]:.3f} s; after {duration:.1f} s the base is at "
        f"{trace.base_height[-1]:.3f} m, CoM at {np.round(trace.p_W_com[-1], 3).tolist()} m"
    )
    print(
        "[demo] heel/toe contact over the last 0.5 s: "
        + ", ".join(f"{n}={'yes' if c else 'no'}" for n, c in summary["contacts_last_0.5s"].items())
    )
    print(
        f"[demo] {'STANDING' if standing else 'NOT STANDING'}; results in {out} ({time.perf_counter() - started:.1f} s)"
    )
    return 0 if standing else 1


def run_graph_part(out_root: Path, duration: float = 5.0) -> int:
    from kuavo_bringup import bag_io
    from kuavo_bringup.ros_scenarios import DisturbanceSpec, HoldScenario, run_hold_scenario

    out = out_root / f"{datetime.now().strftime('%Y%m%d-%H%M%S')}-graph"
    print(
        f"[demo] node graph: sim + estimator + hold controller + recorder, lockstep, {duration:.0f} s, "
        "20 N·m pitch push at t = 2 s"
    )
    push = DisturbanceSpec(start_time=2.0, duration=0.1, torque_W=(0.0, 20.0, 0.0))
    r = run_hold_scenario(HoldScenario(duration=duration, disturbance=push), out)
    s = r.sim_summary
    counts = bag_io.counts_rosbags(r.bag)
    ok = all(rc == 0 for rc in r.exit_codes.values()) and not s.get("fallen", True)
    print(
        f"[demo] {s.get('ticks', 0)} ticks in {r.wall_time:.1f} s wall (sim RTF {s.get('rtf', 0):.2f}), "
        f"command timeouts {s.get('timeouts')}, fallen: {s.get('fall_reason') or 'no'}"
    )
    print(f"[demo] bag {r.bag}: " + ", ".join(f"{t} {n}" for t, n in sorted(counts.items())))
    print(f"[demo] {'STANDING' if ok else 'NOT STANDING'} after the push")
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="kuavo demo", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs"), help="parent folder of the run folder")
    parser.add_argument("--duration", type=float, default=4.0, help="simulated seconds")
    parser.add_argument("--drop-height", type=float, default=0.05, help="[m] above the home posture")
    parser.add_argument("--no-render", action="store_true", help="skip the MuJoCo keyframe picture")
    parser.add_argument("--no-graph", action="store_true", help="skip the node-graph part")
    args = parser.parse_args(argv)
    status = run_demo(args.out, args.duration, args.drop_height, render=not args.no_render)
    if not args.no_graph:
        status = max(status, run_graph_part(args.out))
    return status


if __name__ == "__main__":
    sys.exit(main())
