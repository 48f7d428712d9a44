"""Declare the robot's physical parameters on a node (the rclpy side of robot_params).

Every node that needs the robot calls :func:`declare_robot_params`; the defaults come from the
installed ``robot.yaml``, and a ``--params-file`` passed to the node overrides them, so all nodes
of a graph started with one parameter file see the same robot.
"""

from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor

from bb_description.robot_params import PREFIX, RobotParams, load_robot_params


def declare_robot_params(node) -> RobotParams:
    """Declare ``robot.*`` on ``node`` (read-only) and return the validated parameters.

    Raises ``ValueError`` with the reason if the values given to the node are not a valid robot.
    """
    defaults = load_robot_params().as_dict()
    values = {}
    for name, default in defaults.items():
        full = f'{PREFIX}.{name}'
        descriptor = ParameterDescriptor(
            description=f'robot physical parameter {name} (SI units), see robot.yaml',
            read_only=True)
        values[name] = node.declare_parameter(full, float(default), descriptor).value
    return RobotParams.from_mapping(values)
