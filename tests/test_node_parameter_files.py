"""The nodes' parameter files restate the config dataclasses' defaults, never other values.

The in-process loop builds each config from its dataclass defaults, the node graph from
``config/<node>.yaml`` through ``ros_common.declare_config`` (ROS parameter names are the
flattened field names, ``noise.gyro``, under the node's prefix, ``cmik.k_R``); a value changed
in one place only would make the two loops differ. Keys outside the configs are the nodes' own
parameters (``mode``, ``lockstep``, ...).
"""

from pathlib import Path

import pytest
import yaml

from cdm_mpc.problem import MpcConfig
from kuavo_description.typed_config import dotted, flatten
from kuavo_sim_bridge.config import SimConfig
from kuavo_sim_bridge.estimator import EstimatorConfig
from momentum_ik.config import CmikConfig, LandingGains, WbcConfig

SRC = Path(__file__).resolve().parents[1] / "ros2_ws" / "src"
NODES = [  # (package, node, config, parameter prefix), as each node calls declare_config
    ("momentum_ik", "ik_node", CmikConfig, "cmik."),
    ("momentum_ik", "ik_node", LandingGains, "landing."),
    ("momentum_ik", "wbc_node", WbcConfig, "wbc."),
    ("cdm_mpc", "mpc_node", MpcConfig, "mpc."),
    ("kuavo_sim_bridge", "estimator_node", EstimatorConfig, ""),
    ("kuavo_sim_bridge", "sim_node", SimConfig, ""),
]


@pytest.mark.parametrize(("package", "node", "config", "prefix"), NODES, ids=lambda v: getattr(v, "__name__", v))
def test_parameter_file_restates_the_defaults(package, node, config, prefix):
    tree = yaml.safe_load((SRC / package / "config" / f"{node}.yaml").read_text())[node]["ros__parameters"]
    given = dotted(tree)  # nested YAML mappings → ROS parameter names
    defaults = {prefix + name: value for name, value in flatten(config()).items()}
    if prefix:  # every parameter under the config's prefix is one of its fields
        assert {k for k in given if k.startswith(prefix)} <= set(defaults), sorted(set(given) - set(defaults))
    different = {k: (given[k], defaults[k]) for k in given.keys() & defaults.keys() if given[k] != defaults[k]}
    assert different == {}, f"{node}.yaml (value, {config.__name__} default): {different}"
    assert given.keys() & defaults.keys(), f"{node}.yaml sets none of {config.__name__}'s fields"
