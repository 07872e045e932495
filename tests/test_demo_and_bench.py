"""The demo and the benchmark command, as library calls and as programs (Drake spong_sim style)."""

import json
import subprocess

import pytest

from kuavo_bringup.demo import run_demo

from workspace import REPO_ROOT

RECORD_KEYS = {"name", "unit", "median", "p99", "n", "paper", "reference_median", "notes"}


def test_demo_function_stands_and_writes_results(tmp_path):
    assert run_demo(tmp_path, duration=2.0, render=False) == 0
    (run,) = tmp_path.iterdir()
    summary = json.loads((run / "summary.json").read_text())
    assert summary["standing"] is True
    assert abs(summary["total_mass_kg"] - 34.5) < 1e-9
    assert (run / "drop.png").stat().st_size > 10_000


@pytest.mark.ros
def test_demo_program(tmp_path):
    result = subprocess.run(
        [str(REPO_ROOT / "kuavo"), "demo", "--out", str(tmp_path)], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "STANDING after the push" in result.stdout
    drop = next(tmp_path.glob("*-drop"))
    assert {"summary.json", "drop.png"} <= {p.name for p in drop.iterdir()}
    graph = next(tmp_path.glob("*-graph"))
    assert (graph / "bag" / "metadata.yaml").is_file()
    assert (graph / "sim_summary.json").is_file()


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


def test_bench_rejects_unknown_names():
    result = subprocess.run(
        [str(REPO_ROOT / "kuavo"), "bench", "warp-drive"], capture_output=True, text=True, timeout=120
    )
    assert result.returncode != 0
    assert "unknown benchmark" in result.stderr
