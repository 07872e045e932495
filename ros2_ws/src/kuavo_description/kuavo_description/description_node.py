"""``description_node``: latches the KUAVO model on /robot_description.

Publishes the generated URDF (or, with ``format:=mjcf``, the MuJoCo robot file)
as ``std_msgs/String`` with transient-local durability, like
robot_state_publisher does, so late joiners (the bag recorder, viewers) get it.
"""

from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from std_msgs.msg import String

from kuavo_description.model import mjcf_path, urdf_path
from kuavo_description.ros_common import LATCHED_QOS, GraphNode, run_node

FORMATS = ("urdf", "mjcf")


class DescriptionNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("description_node")
        self.declare_parameter(
            "format",
            "urdf",
            ParameterDescriptor(description="payload of /robot_description: 'urdf' or 'mjcf'", read_only=True),
        )
        self.add_on_set_parameters_callback(self._validate)
        fmt = self.get_parameter("format").value
        if fmt not in FORMATS:
            raise ValueError(f"parameter format must be one of {FORMATS}, got {fmt!r}")
        path = urdf_path() if fmt == "urdf" else mjcf_path(scene=False)
        self._publisher = self.create_publisher(String, "/robot_description", LATCHED_QOS)
        self._publisher.publish(String(data=path.read_text()))
        self.get_logger().info(f"latched {fmt} from {path} on /robot_description")

    def _validate(self, params: list) -> SetParametersResult:
        for p in params:
            if p.name == "format" and p.value not in FORMATS:
                return SetParametersResult(successful=False, reason=f"format must be one of {FORMATS}")
        return SetParametersResult(successful=True)


def main(args: list[str] | None = None) -> None:
    run_node(DescriptionNode, args)


if __name__ == "__main__":
    main()
