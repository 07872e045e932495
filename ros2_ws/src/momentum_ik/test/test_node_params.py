"""The nodes' parameter files restate the config dataclasses' defaults, never other values.

The in-process loop builds :mod:`momentum_ik.config` from its defaults and the node graph from
``config/*.yaml``; a value changed in one place only would make the two loops differ.
"""

from dataclasses import fields, is_dataclass
from pathlib import Path

import pytest
import yaml

from momentum_ik.config import CmikConfig, LandingGains, WbcConfig

CONFIG = Path(__file__).resolve().parents[1] / "config"


def _mismatches(section: dict, config) -> list[str]:
    out = []
    for name, value in section.items():
        default = getattr(config, name)
        if is_dataclass(default):
            out += [f"{name}.{m}" for m in _mismatches(value, default)]
        elif value != default:
            out.append(f"{name}: yaml {value!r}, default {default!r}")
    return out


@pytest.mark.parametrize(
    ("node", "section", "config"),
    [("ik_node", "cmik", CmikConfig()), ("ik_node", "landing", LandingGains()), ("wbc_node", "wbc", WbcConfig())],
)
def test_parameter_file_restates_the_defaults(node, section, config):
    params = yaml.safe_load((CONFIG / f"{node}.yaml").read_text())[node]["ros__parameters"][section]
    known = {f.name for f in fields(config)}
    assert set(params) <= known, sorted(set(params) - known)
    assert _mismatches(params, config) == []
