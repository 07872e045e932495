"""Paths shared by the workspace-level tests (tests/ is on pytest's pythonpath)."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
SRC = REPO_ROOT / "ros2_ws" / "src"
PACKAGES = ("kuavo_description", "cdm_planner", "cdm_mpc", "momentum_ik", "kuavo_sim_bridge", "kuavo_bringup")
