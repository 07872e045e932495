"""The pieces of the one-command set-up that can be tested: lock file, venv, ./kuavo."""

import re
import subprocess
from importlib import metadata

import pytest

from workspace import REPO_ROOT

LINE = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s=]+)$")


def normalise(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def lock_entries() -> dict[str, str]:
    entries = {}
    for line in (REPO_ROOT / "requirements.lock").read_text().splitlines():
        if not line or line.startswith("#"):
            continue
        m = LINE.match(line)
        assert m, f"requirements.lock line is not an exact pin: {line!r}"
        name = normalise(m.group(1))
        assert name not in entries, f"{name} pinned twice"
        entries[name] = m.group(2)
    return entries


def direct_requirements() -> dict[str, str | None]:
    out = {}
    for line in (REPO_ROOT / "requirements.in").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            m = re.match(r"^([A-Za-z0-9._-]+)(\[[^\]]+\])?(==(\S+))?$", line)
            assert m, f"unexpected requirements.in line {line!r}"
            out[normalise(m.group(1))] = m.group(4)
    return out


def test_every_direct_requirement_is_pinned():
    lock = lock_entries()
    for name, pinned in direct_requirements().items():
        assert name in lock, f"{name} is in requirements.in but not in requirements.lock: run ./kuavo lock"
        if pinned:
            assert lock[name] == pinned


def test_venv_holds_exactly_the_lock():
    lock = lock_entries()
    mismatched = {}
    for name, version in lock.items():
        try:
            have = metadata.version(name)
        except metadata.PackageNotFoundError:
            have = None
        if have != version:
            mismatched[name] = (version, have)
    # ROS wheels are skipped when a system Jazzy provides rclpy (./kuavo's system mode).
    if (REPO_ROOT / ".venv" / "pyvenv.cfg").read_text().find("include-system-site-packages = true") >= 0:
        mismatched = {k: v for k, v in mismatched.items() if not k.startswith("ros-")}
    assert not mismatched, f"installed versions differ from requirements.lock (locked, installed): {mismatched}"


def run_kuavo(*args, timeout=120):
    return subprocess.run([str(REPO_ROOT / "kuavo"), *args], capture_output=True, text=True, timeout=timeout)


def test_second_run_is_a_no_op():
    """Nothing changed since this test session started: no pip, no colcon."""
    result = run_kuavo("env")
    assert result.returncode == 0, result.stderr
    assert "setting up" not in result.stderr and "colcon build" not in result.stderr
    assert "install/setup.bash" in result.stdout


def test_unknown_command_fails_with_usage():
    result = run_kuavo("jump-to-the-moon")
    assert result.returncode != 0
    assert "unknown command" in result.stderr and "usage:" in result.stderr


def test_help_lists_the_contract_commands():
    out = run_kuavo("help").stdout
    for command in ("demo", "test", "bench", "review", "calibrate", "env"):
        assert re.search(rf"^\s+{command}\b", out, re.M), command


@pytest.mark.parametrize("tool", ["ruff check", "ruff format --check"])
def test_ruff_is_clean(tool):
    result = subprocess.run([*tool.split(), "ros2_ws/src", "tests"], cwd=REPO_ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_docker_image_sets_up_through_kuavo_like_ci():
    """No Docker engine runs here; what can be checked is that the image takes CI's path."""
    dockerfile = (REPO_ROOT / "docker" / "Dockerfile").read_text()
    ci = (REPO_ROOT / ".ci" / "run").read_text()
    assert "./kuavo test" in ci
    assert re.search(r"^RUN \./kuavo env\b", dockerfile, re.M)  # venv from the lock + colcon build
    assert re.search(r'^CMD \["\./kuavo", "demo"\]', dockerfile, re.M)
    assert re.search(r"^FROM python:3\.11", dockerfile, re.M)  # the Python of CI's machines
    ignored = (REPO_ROOT / ".dockerignore").read_text().split()
    assert {".venv", "ros2_ws/build", "ros2_ws/install"} <= set(ignored)  # built inside, never copied
