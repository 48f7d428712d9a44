"""Declare the robot's physical parameters on a node (the rclpy side of robot_params).

Every node that needs the robot calls :func:`declare_robot_params`; the defaults come from the
installed ``robot.yaml``, and a ``--params-file`` passed to the node overrides them, so all nodes
of a graph started with one parameter file see the same robot. The parameters are a
:class:`bb_common.parameters.ParamTable` like every other (read-only; its cross-check is
``RobotParams`` itself).
"""

from __future__ import annotations

from bb_common.node_params import NodeParameters
from bb_common.parameters import Param, ParamTable
from bb_description.robot_params import PREFIX, RobotParams, load_robot_params


def _robot_problem(values: dict) -> str | None:
    try:
        RobotParams.from_mapping(values)
    except (TypeError, ValueError) as exc:
        return str(exc)
    return None


def robot_table(robot: RobotParams | None = None) -> ParamTable:
    """The ``robot.*`` parameters with ``robot``'s values (default: the installed robot.yaml)."""
    defaults = (robot or load_robot_params()).as_dict()
    return ParamTable(
        (Param(f'{PREFIX}.{name}', float(value),
               f'robot physical parameter {name} (SI units), see robot.yaml', read_only=True)
         for name, value in defaults.items()),
        validate=_robot_problem)


def declare_robot_params(node) -> RobotParams:
    """Declare ``robot.*`` on ``node`` (read-only) and return the validated parameters.

    Raises ``ValueError`` with the reason if the values given to the node are not a valid robot.
    """
    return RobotParams.from_mapping(NodeParameters(node, robot_table()).values)
