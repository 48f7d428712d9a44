"""What the live view draws, as plain numbers: the robot's frames and primitives (no ROS, no SDK).

The transform tree (REP-103, x forward, z up) is the URDF's (:mod:`bb_description.urdf`)
under a ``world`` frame on the ground:

- ``world -> base_link``: the axle, ``wheel_radius`` above the ground, ``x`` = the wheel
  travel ``r (phi + theta)`` (rolling without slip; ``phi`` the mean wheel joint angle, which
  is measured against the body, ``theta`` the tilt), rotated by the tilt about +y.
- ``base_link -> left_wheel / right_wheel``: at ``y = +-wheel_separation / 2``, rotated by
  the wheel's joint angle about +y.

The primitives are the URDF's visuals: the body box centred ``com_height`` above the axle, a
cylinder per wheel (axis along y) and a dark spoke on each wheel so that its turning shows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from bb_common.quaternion import quaternion_from_pitch
from bb_description.robot_params import RobotParams
from bb_description.urdf import WHEEL_JOINTS, WHEEL_LINKS

WORLD_FRAME = 'world'
BASE_FRAME = 'base_link'
# A cylinder primitive's axis is its z axis; a wheel's is y: +90 degrees about x.
_WHEEL_AXIS = (math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4))
_IDENTITY = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Transform:
    """A parent -> child frame transform: translation [m] and rotation quaternion (x, y, z, w)."""

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


@dataclass(frozen=True)
class Primitive:
    """A box (``size`` = x, y, z extents) or cylinder (``size`` = diameter, diameter, length)
    in ``frame``, at ``position`` with ``orientation`` (x, y, z, w), colour ``rgba`` in [0, 1]."""

    kind: str          # 'cube' or 'cylinder'
    frame: str
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    size: tuple[float, float, float]
    rgba: tuple[float, float, float, float]


def wheel_travel(p: RobotParams, phi: float, theta: float) -> float:
    """Ground travel of the axle [m] for the mean wheel joint angle ``phi`` and tilt ``theta``
    [rad]: ``x = r (phi + theta)`` (the joint angle is measured against the body)."""
    return p.wheel_radius * (phi + theta)


def wheel_angles(names, positions) -> tuple[float, float]:
    """(left, right) joint angles [rad] of a JointState's ``name`` / ``position`` lists.

    Raises ``ValueError`` if a wheel joint is missing.
    """
    by_name: Mapping[str, float] = dict(zip(names, positions))
    try:
        return tuple(float(by_name[j]) for j in WHEEL_JOINTS)  # type: ignore[return-value]
    except KeyError as exc:
        raise ValueError(f'joint state without {exc.args[0]!r} (has {list(names)})') from None


def robot_transforms(p: RobotParams, theta: float, left: float, right: float) -> list[Transform]:
    """The frames of the robot at tilt ``theta`` and wheel joint angles ``left``, ``right`` [rad]."""
    x = wheel_travel(p, 0.5 * (left + right), theta)
    half = 0.5 * p.wheel_separation
    out = [Transform(WORLD_FRAME, BASE_FRAME, (x, 0.0, p.wheel_radius),
                     quaternion_from_pitch(theta))]
    for link, y, angle in zip(WHEEL_LINKS, (half, -half), (left, right)):
        out.append(Transform(BASE_FRAME, link, (0.0, y, 0.0), quaternion_from_pitch(angle)))
    return out


def robot_primitives(p: RobotParams) -> list[Primitive]:
    """The robot's shapes, each in its own link frame (they move with the transforms)."""
    d = 2.0 * p.wheel_radius
    shapes = [Primitive('cube', BASE_FRAME, (0.0, 0.0, p.com_height), _IDENTITY,
                        (p.body_depth, p.body_width, p.body_height), (0.2, 0.45, 0.8, 0.9))]
    for link in WHEEL_LINKS:
        shapes.append(Primitive('cylinder', link, (0.0, 0.0, 0.0), _WHEEL_AXIS,
                                (d, d, p.wheel_width), (0.15, 0.15, 0.15, 1.0)))
        # A spoke from the hub to the rim along the wheel's +z: shows the wheel angle.
        shapes.append(Primitive('cube', link, (0.0, 0.0, 0.25 * d), _IDENTITY,
                                (0.1 * d, 1.05 * p.wheel_width, 0.5 * d), (1.0, 0.6, 0.1, 1.0)))
    return shapes
