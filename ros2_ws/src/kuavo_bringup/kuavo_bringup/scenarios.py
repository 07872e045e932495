"""Scenario configs (``scenarios/*.yaml``): the paper's cases and the demo's jump as typed data.

ROS-free. A scenario file holds the fields of :class:`~kuavo_bringup.jump_loop.JumpScenario`
plus a ``description``; ``disturbances`` is a list of
:class:`~kuavo_sim_bridge.simulation.Disturbance` fields. Unknown keys are errors.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from kuavo_bringup.jump_loop import JumpScenario
from kuavo_description.typed_config import ConfigError, from_dict, load_yaml
from kuavo_sim_bridge.simulation import Disturbance

PACKAGE = "kuavo_bringup"


def scenario_dir() -> Path:
    """The installed ``share/kuavo_bringup/scenarios`` (ament index), else the source tree's."""
    source = Path(__file__).resolve().parents[1] / "scenarios"
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            share = Path(get_package_share_directory(PACKAGE)) / "scenarios"
            if share.is_dir():
                return share
        except (PackageNotFoundError, OSError):
            pass
    except ImportError:
        pass
    return source


def available() -> list[str]:
    return sorted(p.stem for p in scenario_dir().glob("*.yaml"))


@dataclasses.dataclass(frozen=True)
class NamedScenario:
    name: str
    description: str
    scenario: JumpScenario


def load_scenario(name_or_path: str | Path, **overrides) -> NamedScenario:
    """A scenario by name (``case3``) or file path; ``overrides`` replace JumpScenario fields."""
    path = Path(name_or_path)
    if not path.suffix:
        path = scenario_dir() / f"{name_or_path}.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"no scenario {name_or_path!r}; available: {', '.join(available())}")
    raw = load_yaml(path.read_text()) or {}
    description = str(raw.pop("description", path.stem))
    disturbances = []
    for k, d in enumerate(raw.pop("disturbances", []) or []):
        known = {f.name for f in dataclasses.fields(Disturbance)}
        if not isinstance(d, dict) or set(d) - known or not {"start_time", "duration"} <= set(d):
            raise ConfigError(f"{path.name}: disturbances[{k}] needs start_time, duration (and force_W, torque_W)")
        disturbances.append(
            Disturbance(
                float(d["start_time"]),
                float(d["duration"]),
                tuple(float(x) for x in d.get("force_W", (0.0, 0.0, 0.0))),
                tuple(float(x) for x in d.get("torque_W", (0.0, 0.0, 0.0))),
            )
        )
    scenario = from_dict(JumpScenario, raw, f"{path.name}: ")
    scenario = dataclasses.replace(scenario, jumps=tuple(scenario.jumps), disturbances=tuple(disturbances))
    if overrides:
        scenario = dataclasses.replace(scenario, **overrides)
    return NamedScenario(path.stem, description, scenario)
