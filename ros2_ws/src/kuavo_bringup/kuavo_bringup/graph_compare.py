"""The node graph against the in-process loop on the identical jump (ROS-free: reads bags).

The graph's planner re-solves the commanded jump, so the in-process loop is given the plan
the graph ran (its /planner/reference from the bag) with the same seed, noise and rates;
both bags are then read the same way (:func:`kuavo_bringup.review.load_series`) and
compared tick by tick, per phase of the graph's jump: before takeoff, in flight, after
touchdown.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from cdm_planner import reference_codec
from cdm_planner.kinodynamic import Trajectory
from kuavo_bringup import bag_io
from kuavo_bringup.jump_loop import JumpScenario, run_jumps
from kuavo_bringup.review import detect_jumps, load_series
from kuavo_description.model import KuavoModel, load_kuavo


def plans_from_bag(bag: Path) -> list[tuple[str, Trajectory, float]]:
    """(name, placed plan, t_start) of every jump the graph's planner published, in order."""
    plans = []
    for msg in bag_io.messages(bag, "/planner/reference"):
        trajectory, header = reference_codec.msg_to_trajectory(msg)
        plans.append((trajectory.spec.name, trajectory, header.t_start))
    return plans


@dataclass(frozen=True)
class WindowError:
    start: float  # [s]
    end: float  # [s]
    com: float  # max |Δ p_W_com| [m]
    joints: float  # max |Δ q_joint| [rad]


@dataclass(frozen=True)
class GraphComparison:
    ticks: int
    windows: dict[str, WindowError]  # "launch" (before takeoff), "flight", "landing" (after touchdown)
    first_difference: float | None  # first t [s] where the CoM differs by more than 1e-9 m
    graph: list[dict]  # review summaries of the jumps
    in_process: list[dict]

    def to_dict(self) -> dict:
        return asdict(self)


def compare(graph_bag: Path, in_process_bag: Path, kuavo: KuavoModel | None = None) -> GraphComparison:
    kuavo = kuavo or load_kuavo()
    g, p = load_series(graph_bag, kuavo), load_series(in_process_bag, kuavo)
    common, ig, ip = np.intersect1d(np.round(g.t * 1e9), np.round(p.t * 1e9), return_indices=True)
    t = common * 1e-9
    d_com = np.linalg.norm(g.p_W_com[ig] - p.p_W_com[ip], axis=1)
    d_q = np.max([np.abs(g.joints[n][ig] - p.joints[n][ip]) for n in kuavo.joint_names], axis=0)
    jumps_g, jumps_p = detect_jumps(g), detect_jumps(p)
    takeoff = jumps_g[0].takeoff if jumps_g else np.inf
    touchdown = jumps_g[0].touchdown if jumps_g and jumps_g[0].touchdown is not None else np.inf
    windows = {}
    for name, lo, hi in (("launch", -np.inf, takeoff), ("flight", takeoff, touchdown), ("landing", touchdown, np.inf)):
        mask = (t >= lo) & (t < hi)
        if mask.any():
            windows[name] = WindowError(
                float(t[mask][0]), float(t[mask][-1]), float(d_com[mask].max()), float(d_q[mask].max())
            )
    differs = np.flatnonzero(d_com > 1e-9)
    return GraphComparison(
        ticks=int(common.size),
        windows=windows,
        first_difference=float(t[differs[0]]) if differs.size else None,
        graph=[asdict(j) for j in jumps_g],
        in_process=[asdict(j) for j in jumps_p],
    )


def run_in_process_twin(
    graph_bag: Path, out_bag: Path, scenario: JumpScenario, kuavo: KuavoModel | None = None
) -> GraphComparison:
    """Run the graph's jumps in-process (same seed, noise, rates, model) and compare the two bags."""
    plans = plans_from_bag(graph_bag)
    if not plans:
        raise ValueError(f"{graph_bag} has no /planner/reference: nothing to replay")
    run_jumps(scenario, kuavo=kuavo, bag=out_bag, plans=plans)
    return compare(graph_bag, out_bag, kuavo)
