"""``./kuavo run``: a scenario in-process over seeds (kuavo_bringup.seed_runs)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pinocchio as pin
import pytest

from cdm_planner.library import TrajectoryLibrary
from kuavo_bringup.seed_runs import parse_seeds, run_seed, run_seeds, scenario_with, summary_table
from kuavo_description.typed_config import ConfigError, parse_assignments

from workspace import REPO_ROOT


def test_seeds_and_ranges_are_parsed():
    assert parse_seeds(["0-3", "7", "2"]) == [0, 1, 2, 3, 7]
    assert parse_seeds(["5"]) == [5]
    for bad in (["a"], ["3-1"], ["1-x"]):
        with pytest.raises(ValueError):
            parse_seeds(bad)


def test_assignments_are_yaml_values_with_dotted_keys():
    assert parse_assignments(["a=1", "b.c=true", "d=held", "e=[1, 2]"]) == {
        "a": 1,
        "b": {"c": True},
        "d": "held",
        "e": [1, 2],
    }
    for bad in (["novalue"], ["=3"], ["a=[1"]):
        with pytest.raises(ConfigError):
            parse_assignments(bad)


def test_overrides_add_to_the_scenario_files_own():
    """case2_held_stance sets cmik_overrides {stance_feet: held}; --set-ik adds a field to it,
    --set changes a plain field, and the rest of the file stays."""
    base = scenario_with("case2_held_stance")
    assert base.cmik_overrides == {"stance_feet": "held"} and base.noise
    s = scenario_with(
        "case2_held_stance",
        {"noise": False, "jumps": ["forward_0.5"], "duration": 1.5},
        {"ik": {"k_R_flight": 2.0}, "wbc": {"w_angular_momentum": 0.1}},
    )
    assert s.cmik_overrides == {"stance_feet": "held", "k_R_flight": 2.0}
    assert s.wbc_overrides == {**base.wbc_overrides, "w_angular_momentum": 0.1}
    assert not s.noise and s.jumps == ("forward_0.5",) and s.duration == 1.5
    assert s.first_jump_at == base.first_jump_at and s.seed == base.seed


def test_the_mpc_overrides_reach_the_mpcs_config_with_the_scenarios_inertia_model():
    """``--set-mpc`` / a scenario's ``mpc_overrides``: MpcConfig fields over the defaults; the
    inertia model stays the scenario's own field (the SRBM baseline of Case 1)."""
    from cdm_mpc.problem import MpcConfig
    from kuavo_bringup.jump_loop import mpc_config

    s = scenario_with("case3", {"inertia_model": "srbm"}, {"mpc": {"swing_step": 0.05}})
    config = mpc_config(s)
    assert config.swing_step == 0.05 and config.inertia.model == "srbm"
    assert mpc_config(scenario_with("case3")) == MpcConfig()
    assert mpc_config(scenario_with("case2_continuous_25ms")).swing_step == 0.05


@pytest.mark.parametrize(
    ("overrides", "parts", "message"),
    [
        ({"nosie": True}, {}, "unknown scenario field"),
        ({"noise": "yes"}, {}, "noise must be true/false"),
        ({"duration": "long"}, {}, "duration"),
        ({"jumps": "in_place"}, {}, "jumps is a list"),
        ({"inertia_model": "lip"}, {}, "inertia model"),
        ({}, {"ik": {"stance_feet": "sometimes"}}, "stance_feet"),
        ({}, {"ik": {"no_such_gain": 1.0}}, "no_such_gain"),
        ({}, {"sim": {"physics_rate_hz": 2000.0}}, "physics_rate_hz"),
        ({}, {"mpc": {"swing_step": -0.05}}, "swing_step must be finite and positive"),
        ({}, {"mpc": {"swing_step": float("nan")}}, "swing_step must be finite and positive"),
        ({}, {"mpc": {"dt": 0.015}}, "not a whole number of control ticks"),
        ({}, {"mpc": {"inertia": {"model": "srbm"}}}, "the scenario's inertia_model"),
        ({}, {"mpc": {"horizon": 1.0}}, "horizon"),
        ({}, {"arms": {"k": 1.0}}, "unknown part"),
    ],
)
def test_a_bad_override_is_an_error_before_anything_runs(overrides, parts, message):
    with pytest.raises(ConfigError, match=message):
        scenario_with("case3", overrides, parts)


@pytest.mark.slow
def test_seeds_in_worker_processes_give_the_runs_of_this_process():
    """Two seeds of one in-place jump (noise on) in two worker processes: each seed's jumps are
    those of the same run in this process, number for number; different seeds differ."""
    s = scenario_with("case3", {"jumps": ["in_place"]})
    pooled = run_seeds(s, [0, 1], workers=2)
    assert [r.seed for r in pooled] == [0, 1]
    alone = run_seed(s, 1)
    assert pooled[1].jumps == alone.jumps and pooled[1].fallen == alone.fallen
    (jump,) = alone.jumps
    assert jump.name == "in_place" and jump.landed and jump.no_fall and alone.standing_still
    assert 0.08 < jump.com_rise < 0.11 and jump.peak_tilt_deg < 15.0  # the plan's CoM rise is 0.10 m
    assert math.isfinite(jump.takeoff_pitch_momentum) and abs(jump.plan_takeoff_pitch_momentum) < 0.1
    # the plan's torso pitch at its takeoff and touchdown knots (Pinocchio's Z-Y-X pitch of the
    # plan's quaternions); the robot's within 10° of them (measured 12-25, seeds 0 and 1:
    # 0.2° at takeoff against the plan's 2.2°, 1.3-2.4° at touchdown against 2.0°)
    plan = TrajectoryLibrary.load().trajectory("in_place")
    for attr, knot in (("takeoff", plan.spec.takeoff_knot), ("touchdown", plan.spec.touchdown_knot)):
        x, y, z, w = plan.q[knot, 3:7]
        expected = math.degrees(pin.rpy.matrixToRpy(pin.Quaternion(w, x, y, z).matrix())[1])
        assert getattr(jump, f"plan_{attr}_pitch_deg") == pytest.approx(expected, abs=1e-9)
        assert abs(getattr(jump, f"{attr}_pitch_deg") - expected) < 10.0
    assert pooled[0].jumps != pooled[1].jumps  # the noise differs
    table = summary_table(pooled)
    assert "| 1 | in_place | 2/2 | 2/2 |" in table and "all 1 landed: 2 of 2 seeds (0, 1)" in table


def _kuavo_run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "kuavo_bringup.cli", "run", *args],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_the_command_refuses_bad_input_with_the_reason(tmp_path):
    for args, reason in (  # each refused before a run folder exists: --out is never created
        (["case3", "--set-ik", "stance_feet=sometimes"], "stance_feet"),
        (["case3", "--jumps", "no_such_jump"], "no library entry no_such_jump"),
        (["case2_continuous_25ms"], "--extras chained_25ms on a copy of the library"),
        (["no_such_scenario"], "no scenario"),
        (["case3", "--seeds", "4-2"], "empty seed range"),
        (["case3", "--set", "noise"], "expected FIELD=VALUE"),
    ):
        out = _kuavo_run(*args, "--out", str(tmp_path))
        assert not any(tmp_path.iterdir())
        assert out.returncode == 2 and reason in out.stderr, (args, out.stderr[-500:])


@pytest.mark.slow
def test_the_command_runs_a_scenario_and_writes_json(tmp_path):
    path = tmp_path / "run.json"
    out = _kuavo_run(
        "case2_held_stance", "--jumps", "forward_0.5", "--seeds", "3", "--workers", "1", "--json", str(path)
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "[run] seed   3:" in out.stdout and "| 1 | forward_0.5 |" in out.stdout
    record = json.loads(path.read_text())
    assert record["scenario"] == "case2_held_stance" and record["jumps"] == ["forward_0.5"]
    assert record["overrides"]["cmik_overrides"] == {"stance_feet": "held"}
    (seed,) = record["seeds"]
    assert seed["seed"] == 3 and len(seed["jumps"]) == 1
    jump = seed["jumps"][0]
    assert jump["name"] == "forward_0.5" and jump["landed"] and jump["distance"] > 0.15
