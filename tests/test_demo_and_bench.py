"""The demo and the benchmark command, as library calls and as programs (Drake spong_sim style)."""

import json
import subprocess

import numpy as np
import pytest
import yaml

from kuavo_bringup.demo import run_drop
from kuavo_bringup.graph_compare import plans_from_bag

from workspace import REPO_ROOT

RECORD_KEYS = {"name", "unit", "median", "p99", "n", "paper", "reference_median", "notes"}


def test_demo_drop_part_stands_and_writes_results(tmp_path):
    assert run_drop(tmp_path / "drop", duration=2.0, render=False)["standing"] is True
    summary = json.loads((tmp_path / "drop" / "summary.json").read_text())
    assert summary["standing"] is True
    assert abs(summary["total_mass_kg"] - 34.5) < 1e-9
    assert (tmp_path / "drop" / "drop.png").stat().st_size > 10_000


@pytest.mark.slow
def test_demo_runs_case1_beside_its_srbm_baseline_and_compares_them(tmp_path):
    """``./kuavo demo --scenarios case1``: the identical scenario with SRBM-MPC beside it (a
    baseline, reported but not required) and the Fig. 5 comparison of the two bags."""
    from kuavo_bringup.demo import run_demo

    assert run_demo(tmp_path, ["case1"], graph=False, render=False, drop_duration=2.0) == 0
    (run,) = tmp_path.glob("*-demo")
    rows = {row["scenario"]: row for row in json.loads((run / "summary.json").read_text())}
    assert rows["case1"]["ok"] and not rows["case1"].get("baseline")  # CDM lands (measured 21.8° peak tilt)
    assert rows["case1-srbm"]["baseline"] is True
    compared = json.loads((run / "case1-compare" / "compare.json").read_text())
    assert compared["span_s"] == pytest.approx([1.344, 1.444])  # scenarios/case1.yaml's torque
    for name in ("case1", "case1-srbm"):
        assert compared["runs"][name]["summary"] == rows[name]["review"]
    # The runs differ (the override reaches the MPC), but little: measured 0.039° of torso pitch
    # (at the takeoff, 1.206 s) and 0.09 mm of CoM height at most. Until the WBC tracked the
    # planned momentum (w_angular_momentum) they differed by 0.74° (in the flight, 1.454 s)
    # and 1.15 cm (in the landing): the MPC's inertia model now reaches the torso less.
    d = compared["runs"]["case1-srbm"]["difference_from_first"]
    assert 0.01 < d["torso_pitch_deg"] < 5.0, d
    assert (run / "case1-compare" / "compare.png").stat().st_size > 10_000


@pytest.mark.ros
def test_demo_program(tmp_path):
    result = subprocess.run(
        [str(REPO_ROOT / "kuavo"), "demo", "--out", str(tmp_path)], capture_output=True, text=True, timeout=1800
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "STANDING after the push" in result.stdout and "case3: 3/3 jumps landed" in result.stdout
    for part, n in (("case3-graph", 3), ("case2-graph", 3), ("case1-graph", 1)):
        assert f"{part}: {n}/{n} jumps landed, LANDED" in result.stdout, result.stdout
    (run,) = tmp_path.glob("*-demo")
    assert {"summary.json", "drop.png"} <= {p.name for p in (run / "drop").iterdir()}
    assert (run / "stand-graph" / "bag" / "metadata.yaml").is_file()
    assert (run / "stand-graph" / "sim_summary.json").is_file()
    assert (run / "case3" / "bag" / "metadata.yaml").is_file() and (run / "case3" / "review.png").is_file()
    assert (run / "case3-graph" / "comparison.json").is_file()
    for part in ("case3-graph", "case2-graph", "case1-graph"):
        assert (run / part / "bag" / "metadata.yaml").is_file() and (run / part / "review.png").is_file(), part
    rows = {r["scenario"]: r for r in json.loads((run / "summary.json").read_text())}
    assert list(rows) == ["drop", "stand-graph", "case3-graph", "case2-graph", "case1-graph", "case3"]
    assert all(r["ok"] for r in rows.values()), [name for name, r in rows.items() if not r["ok"]]
    jumps = rows["case3"]["review"]["jumps"]
    # in_place_0.2's three jumps (review, this round: CoM rise 0.184-0.187 m); through the graph
    # the same jump from /cmd_jump linear.z = 0.2
    assert len(jumps) == 3 and all(j["landed"] and j["com_rise"] > 0.15 for j in jumps), jumps
    jumps = rows["case3-graph"]["review"]["jumps"]
    assert len(jumps) == 3 and all(j["landed"] and j["com_rise"] > 0.15 for j in jumps), jumps
    plans = [name for name, _, _ in plans_from_bag(run / "case3-graph" / "bag")]
    assert plans == ["in_place_0.2"] * 3, plans
    # the shortened Case 2 goes forward continuously from two commands: 0.5 m/s keeps it jumping,
    # 1.0 m/s from the third jump, each later jump chained to the landing before it, 0.07-0.16 m/s
    # short at takeoff in-process
    cmd_jump = yaml.safe_load((run / "case2-graph" / "bag" / "metadata.yaml").read_text())
    counts = {
        t["topic_metadata"]["name"]: t["message_count"]
        for t in cmd_jump["rosbag2_bagfile_information"]["topics_with_message_count"]
    }
    assert counts["/cmd_jump"] == 2 and counts["/planner/reference"] == 3, counts
    forward = rows["case2-graph"]["review"]
    distances = [j["distance"] for j in forward["jumps"]]
    # a chained jump's predecessor is scored touchdown to touchdown: library chained_0.5 and
    # chained_1.0 (seed 0: 0.183 / 0.210 / 0.494 m)
    assert len(distances) == 3, forward["jumps"]
    assert 0.15 < distances[0] < 0.25 and 0.15 < distances[1] < 0.28 and 0.38 < distances[2] < 0.6, forward["jumps"]
    assert all(-0.25 < e < 0.05 for e in forward["takeoff_velocity_error_mps"]), forward["takeoff_velocity_error_mps"]
    assert "ALL OK" in result.stdout and str(run) in result.stdout


def test_a_failed_graph_part_says_why(capsys):
    from types import SimpleNamespace

    from kuavo_bringup.demo import report_graph_failure

    r = SimpleNamespace(
        exit_codes={"sim_node": 0, "wbc_node": -15},
        output={
            "sim_node": ["fine"],
            "wbc_node": [
                "WBC ready",
                "[graph_runner] still running 10 s later: sent SIGUSR1 (stack dump above), then SIGTERM",
            ],
        },
        sim_summary={"fallen": False},
    )
    reviewed = {
        "standing_still_at_end": False,
        "bounds": {"still_speed_mps": 0.05},
        "end_state": {"max_com_speed_mps": 0.21, "feet_down": {"left": True, "right": False}},
    }
    report_graph_failure(r, reviewed, ok=False)
    said = capsys.readouterr().out
    assert "wbc_node exited with -15" in said and "then SIGTERM" in said and "sim_node" not in said
    assert "does not end standing still" in said and "0.21" in said and "'right': False" in said
    report_graph_failure(r, reviewed, ok=True)
    assert capsys.readouterr().out == ""


def test_review_program_rejects_a_path_without_bags(tmp_path):
    result = subprocess.run(
        [str(REPO_ROOT / "kuavo"), "review", str(tmp_path)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 2 and "no rosbag2 directory" in result.stderr, result.stdout + result.stderr


def test_scenario_files_load_and_typos_are_errors(tmp_path):
    from kuavo_bringup.scenarios import available, load_scenario
    from kuavo_description.typed_config import ConfigError

    assert {"jump", "case1", "case2", "case3"} <= set(available())
    case1 = load_scenario("case1").scenario
    (d,) = case1.disturbances
    assert d.torque_W == (0.0, 20.0, 0.0) and d.duration == 0.1  # the paper's Case 1
    case2 = load_scenario("case2").scenario
    assert len(case2.jumps) >= 10 and case2.noise  # at least 10 consecutive jumps
    case3 = load_scenario("case3").scenario
    assert case3.jumps == ("in_place_0.2",) * 3 and case3.noise
    assert load_scenario("case3_26cm").scenario.estimator_overrides == {"velocity_gate": True}
    bad = tmp_path / "bad.yaml"
    bad.write_text("jumps: [in_place]\nnosie: true\n")
    with pytest.raises(ConfigError, match="nosie"):
        load_scenario(bad)
    bad.write_text("jumps: [in_place]\ndisturbances: [{start_time: 1.0, duration: 0.1, torque: [0, 1, 0]}]\n")
    with pytest.raises(ConfigError, match="disturbances"):
        load_scenario(bad)


def test_a_typo_in_the_estimator_overrides_is_an_error():
    from kuavo_bringup.jump_loop import JumpScenario, run_jumps
    from kuavo_description.typed_config import ConfigError

    with pytest.raises(ConfigError, match="velocity_gates"):
        run_jumps(JumpScenario(estimator_overrides={"velocity_gates": True}, duration=0.01))


def test_the_sim_overrides_reach_the_simulator_and_typos_or_the_scenarios_own_fields_are_errors(tmp_path):
    from kuavo_bringup.scenarios import load_scenario
    from kuavo_bringup.stand_loop import make_sim
    from kuavo_description.model import load_kuavo
    from kuavo_description.typed_config import ConfigError

    kuavo = load_kuavo()
    sim = make_sim(kuavo, 500.0, 1000.0, 3, True, overrides={"sole_contact_timeconst": 0.005})
    assert list(sim.model.pair_solref[sim.sole_pairs, 0]) == [0.005] * 4
    assert sim.config.seed == 3 and sim.config.noise.enabled
    with pytest.raises(ConfigError, match="sole_contact_timeconts"):
        make_sim(kuavo, 500.0, 1000.0, 0, False, overrides={"sole_contact_timeconts": 0.005})
    with pytest.raises(ConfigError, match="seed"):
        make_sim(kuavo, 500.0, 1000.0, 0, False, overrides={"seed": 4})
    firm = tmp_path / "firm.yaml"
    firm.write_text("jumps: [in_place]\nsim_overrides: {sole_contact_timeconst: 0.005}\n")
    assert load_scenario(firm).scenario.sim_overrides == {"sole_contact_timeconst": 0.005}


def test_bench_quick_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    result = subprocess.run(
        [str(REPO_ROOT / "kuavo"), "bench", "model", "--quick", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    records = json.loads(out.read_text())
    assert records and all(set(r) == RECORD_KEYS for r in records)
    assert all(r["median"] > 0 and r["p99"] >= r["median"] for r in records)
    assert "median" in result.stdout


@pytest.mark.slow
def test_planner_and_mpc_benchmarks_run_quick():
    """The solver benchmarks run end to end and give the records the README quotes."""
    from kuavo_bringup.benchmarks import BENCHMARKS

    records = BENCHMARKS["planner"](True) + BENCHMARKS["mpc"](True)
    names = [r.name for r in records]
    assert "planner cold forward_1.0" in names and "planner warm 0.75 m/s" in names
    assert "planner chained 1.0 m/s, library entry (no solve)" in names
    assert "planner in place 0.15 m apex" in names  # /cmd_jump linear.z between the library's rises
    assert "mpc fast real-time iteration cdm" in names and "mpc ipopt reference cdm" in names
    assert all(r.median > 0 and r.p99 >= r.median for r in records)


def test_ik_and_wbc_benchmarks_run_quick():
    from kuavo_bringup.benchmarks import BENCHMARKS

    records = BENCHMARKS["ik"](True) + BENCHMARKS["wbc"](True)
    names = [r.name for r in records]
    assert names == [
        "ik cmik eq19 simplified",
        "ik cmik eq18 instantaneous",
        "ik landing eq22",
        "wbc qp tick",
        "wbc proxqp solve only",
    ]
    assert all(r.median > 0 and r.p99 >= r.median for r in records)
    assert records[3].reference_median > 0  # OSQP on the same QPs


@pytest.mark.ros
def test_dds_benchmark_times_publishes_and_hops_and_stops_its_helpers():
    from kuavo_bringup.benchmarks import BENCHMARKS

    records = BENCHMARKS["dds"](True)
    names = [r.name for r in records]
    assert names == ["dds.publish_joint_state", "dds.publish_odometry", "dds.publish_plan", "dds.hop"]
    assert all(r.unit == "us" and r.n == 100 and 0 < r.median <= r.p99 < 1e6 for r in records)
    helpers = subprocess.run(["pgrep", "-f", "kuavo_bringup.ros_bench"], capture_output=True, text=True)
    assert helpers.stdout == "", f"helper processes left running: {helpers.stdout}"


def test_time_calls_runs_the_untimed_setup_before_every_call():
    from kuavo_bringup.timing import time_calls

    state, seen = {"x": 0}, []

    def step():
        state["x"] += 1
        seen.append(state["x"])

    samples = time_calls(step, 5, warmup=2, setup=lambda: state.update(x=0))
    assert samples.shape == (5,) and np.all(samples >= 0)
    assert seen == [1] * 7  # each call starts from the set-up state (2 warm-up, 5 timed)
    assert time_calls(step, 3, warmup=0).shape == (3,) and seen[-3:] == [2, 3, 4]  # no setup: it carries on


def test_bench_rejects_unknown_names():
    result = subprocess.run(
        [str(REPO_ROOT / "kuavo"), "bench", "warp-drive"], capture_output=True, text=True, timeout=120
    )
    assert result.returncode != 0
    assert "unknown benchmark" in result.stderr
