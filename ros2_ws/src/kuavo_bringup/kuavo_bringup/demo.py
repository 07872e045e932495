"""``./kuavo demo``: the workspace's main job.

Everything goes to one run folder, ``runs/<timestamp>-demo/``:

1. ``drop/`` (in-process): drop KUAVO from 5 cm above ``home`` and hold it with the
   joint-PD fallback law (``summary.json``, ``drop.png``, ``keyframes.png``);
2. ``stand-graph/`` (the node graph, each node its own process, lockstep): sim,
   estimator, ik_node, wbc_node and recorder stand 3 s through a 50 N push; the bag
   is reviewed;
3. the jumping node graph (8 processes, lockstep; jumps commanded on /cmd_jump through
   planner_node → supervisor_node → mpc_node → ik_node → wbc_node → sim_node), one folder and
   bag per scenario, each reviewed: ``case3-graph/``, Case 3's three 0.2 m in-place jumps
   (/cmd_jump linear.z) with sensor noise on, whose plans are also run in-process
   (``in-process/bag``) and compared tick by tick (``comparison.json``); ``case2-graph/``,
   Case 2 shortened to the speeds it lands and jumped continuously from two commands:
   /cmd_jump 0.5 m/s keeps the robot jumping (planner ``keep_jumping``, each later jump the
   library's chained entry on the landing before it), 1.0 m/s from the third jump, then
   ~/stop; noise on; ``case1-graph/``,
   Case 1's in-place jump with the 20 N·m pitch torque at the apex (``scenarios/case1.yaml``'s
   disturbance);
4. one folder per jumping scenario (``scenarios/*.yaml``, in-process: planner library →
   CDM-MPC → CMIK + landing → WBC → MuJoCo), each recorded as a bag and reviewed
   (``review.png``, ``review.json``). Default: ``case3``, the paper's three in-place jumps
   with sensor noise on; ``--paper`` adds Cases 2 and 1 in full (Case 2 lands its eight jumps
   at 0.5, 1.0 and 1.5 m/s and falls in its ninth, the first at 2.0 m/s; Case 1 lands);
   ``--scenarios case2_continuous`` jumps Case 2 continuously (chained jumps: 7 land, README).
   Case 1 also runs as its baseline, the identical scenario with SRBM-MPC (``case1-srbm/``,
   :data:`BASELINES`), and ``case1-compare/`` shows both as Fig. 5 does
   (:mod:`kuavo_bringup.compare`).

Prints progress and a summary table (also ``summary.json``). Exit status 0 only if the
robot ends standing in 1 and 2 and every jump of 3 and 4 landed (a baseline's outcome is
reported, not required).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np

from cdm_planner.jumps import IN_PLACE_HIGH
from kuavo_bringup.outcome import STILL_WINDOW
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


def run_drop(out: Path, duration: float = 4.0, drop_height: float = 0.05, render: bool = True) -> dict:
    """Part 1 into ``out``; returns the summary (``standing``)."""
    started = time.perf_counter()
    kuavo = load_kuavo()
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
        "controller": "joint-PD hold (the safe-mode fallback, not the jumping controller)",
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
    return summary


def report_graph_failure(r, reviewed: dict, ok: bool) -> None:
    """Say why a node-graph part failed: the nodes that exited non-zero (with the end of their
    output), the sim's fall, the review's verdict at the end of the bag."""
    if ok:
        return
    for name, rc in r.exit_codes.items():
        if rc != 0:
            tail = "\n".join(f"[demo]     {line}" for line in r.output.get(name, [])[-15:])
            print(f"[demo]   {name} exited with {rc}; its last output:\n{tail}")
    if r.sim_summary.get("fallen", True):
        print(f"[demo]   the sim reports a fall: {r.sim_summary.get('fall_reason') or 'no sim summary'}")
    if not reviewed["standing_still_at_end"]:
        bound = reviewed["bounds"]["still_speed_mps"]
        print(
            f"[demo]   the bag does not end standing still (CoM speed below {bound} m/s and both feet down "
            f"over the last {STILL_WINDOW} s): {reviewed['end_state']}"
        )


def run_graph_part(out: Path, duration: float = 3.0) -> dict:
    """Part 2: the WBC node graph stands through a 50 N push; the bag is reviewed."""
    from kuavo_bringup import bag_io
    from kuavo_bringup.review import review
    from kuavo_bringup.ros_scenarios import DisturbanceSpec, HoldScenario, run_hold_scenario

    print(
        f"[demo] node graph: sim + estimator + ik_node + wbc_node + recorder, lockstep 500 Hz, {duration:.0f} s, "
        "50 N push on the torso at t = 1 s for 0.1 s"
    )
    push = DisturbanceSpec(start_time=1.0, duration=0.1, force_W=(50.0, 0.0, 0.0))
    r = run_hold_scenario(HoldScenario(duration=duration, controller="wbc", disturbance=push), out)
    s = r.sim_summary
    counts = bag_io.counts_rosbags(r.bag)
    processes_ok = all(rc == 0 for rc in r.exit_codes.values())
    print(
        f"[demo] {s.get('ticks', 0)} ticks in {r.wall_time:.1f} s wall (sim RTF {s.get('rtf', 0):.2f}), "
        f"command timeouts {s.get('timeouts')}, fallen: {s.get('fall_reason') or 'no'}"
    )
    print(f"[demo] bag {r.bag}: " + ", ".join(f"{t} {n}" for t, n in sorted(counts.items())))
    reviewed = review(r.bag, quiet=True)[str(r.bag)]
    ok = processes_ok and not s.get("fallen", True) and reviewed["standing_still_at_end"]
    print(f"[demo] {'STANDING' if ok else 'NOT STANDING'} after the push")
    report_graph_failure(r, reviewed, ok)
    return {"scenario": "stand-graph", "ok": ok, "wall_s": r.wall_time, "rtf": s.get("rtf"), "review": reviewed}


@dataclass(frozen=True)
class GraphJumps:
    """One jumping scenario of the demo's node-graph part.

    Attributes:
        name: the part's folder and row in the summary.
        description: what it is, for the progress line.
        velocities: the /cmd_jump forward velocities, one jump each [m/s].
        apex_rise: the in-place jumps' CoM apex rise [m] (/cmd_jump linear.z; 0: ``in_place``).
        rest: standing time after the last plan [s].
        noise: sensor noise on.
        disturbance: the scenario file whose (single) disturbance to apply, or None.
        compare: also run the graph's plans in-process and compare tick by tick.
        chain: continuous jumping (the planner's ``chain_jumps``).
        keep: one command per change of velocity (the planner's ``keep_jumping``).
        chained_plans: the planner's ``chained_plans`` ("solve" or "library").
    """

    name: str
    description: str
    velocities: tuple[float, ...]
    apex_rise: float = 0.0
    rest: float = 0.8
    noise: bool = True
    disturbance: str | None = None
    compare: bool = False
    chain: bool = False
    keep: bool = False
    chained_plans: str = "solve"


GRAPH_JUMPS = (
    GraphJumps(
        "case3-graph",
        f"Case 3: three {IN_PLACE_HIGH.apex_rise:g} m in-place jumps, sensor noise on",
        (0.0, 0.0, 0.0),
        apex_rise=IN_PLACE_HIGH.apex_rise,  # scenarios/case3.yaml's jump
        compare=True,
    ),
    GraphJumps(
        "case2-graph",
        "Case 2, shortened: jumping on from one /cmd_jump, 0.5 then 1.0 m/s, sensor noise on",
        (0.5, 0.5, 1.0),
        keep=True,
        chained_plans="library",
    ),
    GraphJumps(
        "case1-graph",
        "Case 1: in-place jump, 20 N·m pitch torque on the torso for 0.1 s at the apex (CDM-MPC)",
        (0.0,),
        rest=1.0,
        noise=False,
        disturbance="case1",
    ),
)
"""The jumping node graph's scenarios: Case 3, Case 2 up to the speeds it lands, continuously
from one command per speed (`tests/test_graph_chain.py` runs the same speeds with one command
per jump and re-solved chained jumps; the 2.0 m/s relaunch fails in-process too), Case 1 from
its scenario file (``scenarios/case1.yaml``)."""


def graph_scenario(part: GraphJumps):
    """The :class:`JumpGraphScenario` of ``part``, its disturbance read from the scenario file."""
    from kuavo_bringup.ros_scenarios import DisturbanceSpec, JumpGraphScenario
    from kuavo_bringup.scenarios import load_scenario

    disturbance = None
    if part.disturbance is not None:
        (d,) = load_scenario(part.disturbance).scenario.disturbances
        disturbance = DisturbanceSpec(d.start_time, d.duration, tuple(d.force_W), tuple(d.torque_W))
    return JumpGraphScenario(
        velocities=part.velocities,
        apex_rise=part.apex_rise,
        chain=part.chain,
        keep=part.keep,
        chained_plans=part.chained_plans,
        rest=part.rest,
        noise=part.noise,
        disturbance=disturbance,
    )


def run_jump_graph_part(part: GraphJumps, out: Path) -> dict:
    """Part 3: one jumping scenario through the jumping node graph, reviewed (and, with
    ``part.compare``, compared with the same plans in-process)."""
    from kuavo_bringup.graph_compare import run_in_process_twin
    from kuavo_bringup.jump_loop import JumpScenario
    from kuavo_bringup.review import review
    from kuavo_bringup.ros_scenarios import run_jump_graph

    scenario = graph_scenario(part)
    n = len(scenario.velocities)
    commands = ", ".join(f"{v:g}" for v in scenario.velocities) + " m/s"
    if scenario.apex_rise:
        commands += f" (in place: apex rise {scenario.apex_rise:g} m)"
    print(
        f"[demo] jumping node graph, {part.description}: sim + estimator + planner + supervisor + mpc + ik + wbc + "
        f"recorder, lockstep 500 Hz; /cmd_jump v_x = {commands}, the first jump starts at t = {scenario.start} s "
        f"({scenario.duration:.1f} s of sim time; the planner re-solves each jump)"
    )
    r = run_jump_graph(scenario, out)
    s = r.sim_summary
    processes_ok = all(rc == 0 for rc in r.exit_codes.values())
    print(
        f"[demo] {s.get('ticks', 0)} ticks in {r.wall_time:.1f} s wall (sim RTF {s.get('rtf', 0):.2f}), "
        f"command timeouts {s.get('timeouts')}, disturbances {s.get('disturbances')}, "
        f"fallen: {s.get('fall_reason') or 'no'}"
    )
    reviewed = review(r.bag, quiet=True)[str(r.bag)]
    row = {"scenario": part.name}
    if part.compare:
        twin = JumpScenario(
            rest=scenario.rest,
            noise=scenario.noise,
            seed=scenario.seed,
            sim_overrides=scenario.sim_overrides,
            estimator_overrides=scenario.estimator_overrides,
        )
        comparison = run_in_process_twin(r.bag, out / "in-process" / "bag", twin)
        (out / "comparison.json").write_text(json.dumps(comparison.to_dict(), indent=2) + "\n")
        errors = ", ".join(f"{k} {w.com:.1e} m" for k, w in comparison.windows.items())
        print(f"[demo] graph vs in-process, largest CoM difference per phase: {errors}")
        row["comparison"] = comparison.to_dict()
    landed = sum(j["landed"] for j in reviewed["jumps"])
    disturbed = scenario.disturbance is None or s.get("disturbances") == 1
    ok = processes_ok and disturbed and not s.get("fallen", True) and landed == n and reviewed["standing_still_at_end"]
    print(
        f"[demo] {part.name}: {landed}/{n} jumps landed, {'LANDED' if ok else 'FAILED'}; review: {out / 'review.png'}"
    )
    report_graph_failure(r, reviewed, ok)
    return row | {
        "ok": ok,
        "planned": n,
        "landed": int(landed),
        "fall": s.get("fall_reason", ""),
        "wall_s": r.wall_time,
        "rtf": s.get("rtf"),
        "review": reviewed,
    }


BASELINES: dict[str, tuple[str, dict]] = {"case1": ("case1-srbm", {"inertia_model": "srbm"})}
"""Scenarios the demo also runs as a baseline, (its name, the JumpScenario fields replaced),
and compares with (:mod:`kuavo_bringup.compare`): Case 1 with the SRBM-MPC of the paper's Fig. 5."""


def run_jump_scenario(name: str, out: Path, label: str | None = None, **overrides) -> dict:
    """Part 4: one scenario in-process (``overrides``: JumpScenario fields), recorded and reviewed."""
    from kuavo_bringup.jump_loop import run_jumps
    from kuavo_bringup.review import review
    from kuavo_bringup.scenarios import load_scenario

    named = load_scenario(name, **overrides)
    name = label or name
    print(f"[demo] {name}: {named.description} ({len(named.scenario.jumps)} jump(s), in-process)")
    started = time.perf_counter()
    last = [started]

    def progress(t: float, phase: str, jump: int) -> None:
        if time.perf_counter() - last[0] > 5.0:
            last[0] = time.perf_counter()
            print(f"[demo]   {name}: t = {t:5.2f} s, jump {jump}, {phase}", flush=True)

    trace = run_jumps(named.scenario, bag=out / "bag", progress=progress)
    wall = time.perf_counter() - started
    reviewed = review(out / "bag", quiet=True)[str(out / "bag")]
    landed = sum(j.landed for j in trace.jumps)
    ok = bool(trace.jumps) and landed == len(named.scenario.jumps) and not trace.fallen
    print(
        f"[demo] {name}: {landed}/{len(named.scenario.jumps)} jumps landed"
        + (f", fell at t = {trace.t[-1]:.2f} s ({trace.reason})" if trace.fallen else "")
        + f"; {wall:.0f} s wall (RTF {trace.t[-1] / wall:.2f}); review: {out / 'review.png'}"
    )
    return {
        "scenario": name,
        "ok": ok,
        "planned": len(named.scenario.jumps),
        "landed": int(landed),
        "fall": trace.reason if trace.fallen else "",
        "wall_s": wall,
        "rtf": float(trace.t[-1] / wall),
        "review": reviewed,
    }


def run_baseline(name: str, out: Path) -> dict:
    """The baseline of scenario ``name`` (:data:`BASELINES`), run beside it and compared with it
    in ``<name>-compare/``, the scenario's disturbances shaded."""
    from kuavo_bringup.compare import compare
    from kuavo_bringup.scenarios import load_scenario

    label, overrides = BASELINES[name]
    row = run_jump_scenario(name, out / label, label=label, **overrides)
    row["baseline"] = True
    disturbances = load_scenario(name).scenario.disturbances
    span = (
        (min(d.start_time for d in disturbances), max(d.start_time + d.duration for d in disturbances))
        if disturbances
        else None
    )
    result = compare(
        [out / name / "bag", out / label / "bag"], out / f"{name}-compare", labels=[name, label], span=span, quiet=True
    )
    d = result["runs"][label]["difference_from_first"]
    print(
        f"[demo] {name} against {label}: torso pitch apart by up to {d['torso_pitch_deg']:.1f}° "
        f"(t = {d['torso_pitch_peak_at_s']:.2f} s), CoM height by {d['com_height_m'] * 100:.1f} cm; "
        f"{out / f'{name}-compare' / 'compare.png'}"
    )
    return row


def summary_table(rows: list[dict]) -> str:
    """One line per part: jumps planned / landed (the loop's supervisor), and from the bag's
    review the highest CoM rise and foot clearance of its flights, the distance and peak tilt."""

    def num(value: float, fmt: str) -> str:
        return "-" if value is None or not np.isfinite(value) else format(value, fmt)

    lines = [
        f"{'part':<12} {'jumps':>5} {'landed':>6} {'CoM rise [m]':>12} {'clearance [m]':>13} "
        f"{'distance [m]':>12} {'peak tilt':>9} {'RTF':>5}  result"
    ]
    for row in rows:
        flights = row["review"]["jumps"] if "review" in row else []
        rise = max((j["com_rise"] for j in flights), default=None)
        clearance = max((j["foot_clearance"] for j in flights), default=None)
        distance = sum(j["distance"] for j in flights) if flights else None
        tilt = row["review"]["peak_tilt_deg"] if "review" in row else None
        fall = f" ({row['fall']})" if row.get("fall") else ""
        if row.get("baseline"):
            result = "baseline: " + ("landed" if row["ok"] else "did not land" + fall)
        else:
            result = "ok" if row["ok"] else "FAILED" + fall
        lines.append(
            f"{row['scenario']:<12} {row.get('planned', 0):>5} {row.get('landed', 0):>6} {num(rise, '.3f'):>12} "
            f"{num(clearance, '.3f'):>13} {num(distance, '+.3f'):>12} {num(tilt, '.1f'):>8}° "
            f"{num(row.get('rtf'), '.2f'):>5}  {result}"
        )
    return "\n".join(lines)


def run_demo(
    out_root: Path, scenarios: list[str], graph: bool = True, render: bool = True, drop_duration: float = 4.0
) -> int:
    started = time.perf_counter()
    out = out_root / f"{datetime.now().strftime('%Y%m%d-%H%M%S')}-demo"
    print(f"[demo] results go to {out}")
    drop = run_drop(out / "drop", duration=drop_duration, render=render)
    rows = [{"scenario": "drop", "ok": drop["standing"]}]
    if graph:
        rows.append(run_graph_part(out / "stand-graph"))
        for part in GRAPH_JUMPS:
            rows.append(run_jump_graph_part(part, out / part.name))
    for name in scenarios:
        rows.append(run_jump_scenario(name, out / name))
        if name in BASELINES:
            rows.append(run_baseline(name, out))
    table = summary_table(rows)
    (out / "summary.json").write_text(json.dumps(rows, indent=2) + "\n")
    (out / "summary.txt").write_text(table + "\n")
    print(table)
    ok = all(r["ok"] for r in rows if not r.get("baseline"))
    print(
        f"[demo] {'ALL OK' if ok else 'SOME SCENARIOS FAILED'} in {time.perf_counter() - started:.0f} s; "
        f"results in {out}"
    )
    return 0 if ok else 1


PAPER_CASES = ("case3", "case2", "case1")


def main(argv: list[str] | None = None) -> int:
    from kuavo_bringup.scenarios import available

    parser = argparse.ArgumentParser(prog="kuavo demo", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs"), help="parent folder of the run folder")
    parser.add_argument(
        "--scenarios", nargs="*", default=["case3"], choices=available(), help="jumping scenarios (default: case3)"
    )
    parser.add_argument("--paper", action="store_true", help=f"also run the paper's {', '.join(PAPER_CASES)}")
    parser.add_argument("--drop-duration", type=float, default=4.0, help="simulated seconds of the drop part")
    parser.add_argument("--no-render", action="store_true", help="skip the MuJoCo keyframe picture")
    parser.add_argument("--no-graph", action="store_true", help="skip the node-graph part")
    args = parser.parse_args(argv)
    scenarios = list(args.scenarios) + [c for c in PAPER_CASES if args.paper and c not in args.scenarios]
    return run_demo(
        args.out, scenarios, graph=not args.no_graph, render=not args.no_render, drop_duration=args.drop_duration
    )


if __name__ == "__main__":
    sys.exit(main())
