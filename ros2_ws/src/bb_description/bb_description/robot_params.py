"""The robot's physical parameters, read from the one parameter file ``config/robot.yaml``.

Pure Python (no rclpy): the simulator, the model used for the controller design, the design
scripts and the tests all read the robot from here, so that there is exactly one source.

The file is a ROS 2 parameters file (``/**: ros__parameters: robot: {...}``), so the same file
is passed to every node with ``--params-file`` and the nodes declare ``robot.<name>``
parameters from it.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any, Mapping

import yaml

PACKAGE = 'bb_description'
FILE_NAME = 'robot.yaml'
PREFIX = 'robot'


@dataclasses.dataclass(frozen=True)
class RobotParams:
    """Physical parameters of the two-wheeled robot, SI units.

    Attributes follow the report's Table 4: ``body_mass`` M_b [kg], ``com_height`` L [m] (axle to
    the body's centre of mass), ``body_inertia`` J_b [kg m^2] about the body's centre of mass
    (pitch), ``wheel_radius`` r [m], ``wheel_mass`` M_w and ``wheel_inertia`` J_w per wheel,
    ``motor_ke`` K_e [V s/rad] and ``motor_km`` K_m [N m/A] at the wheel, ``motor_resistance``
    R [ohm], ``motor_friction`` b [N m s/rad], ``imu_height`` [m] (IMU above the axle),
    ``supply_voltage`` [V], ``gravity`` g [m/s^2].
    """

    body_mass: float
    body_height: float
    body_depth: float
    body_width: float
    com_height: float
    body_inertia: float
    wheel_radius: float
    wheel_mass: float
    wheel_inertia: float
    wheel_width: float
    wheel_separation: float
    motor_ke: float
    motor_km: float
    motor_resistance: float
    motor_friction: float
    imu_height: float
    supply_voltage: float
    gravity: float

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise TypeError(f'robot.{field.name} must be a number, got {value!r}')
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f'robot.{field.name} must be finite, got {value!r}')
            allowed_zero = field.name == 'motor_friction'
            if value < 0.0 or (value == 0.0 and not allowed_zero):
                raise ValueError(
                    f'robot.{field.name} must be {">= 0" if allowed_zero else "> 0"}, '
                    f'got {value!r}')
            object.__setattr__(self, field.name, value)
        if self.imu_height > self.body_height:
            raise ValueError(
                f'robot.imu_height ({self.imu_height}) must lie within the body '
                f'(body_height {self.body_height})')
        if self.body_height < self.com_height:
            raise ValueError(
                f'robot.com_height ({self.com_height}) must lie within the body '
                f'(body_height {self.body_height})')

    @classmethod
    def names(cls) -> list[str]:
        """Names of the parameters, in declaration order."""
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'RobotParams':
        """Build from a mapping of names (with or without the ``robot.`` prefix) to values.

        Unknown and missing names are errors, so a typo in a parameter file is not silently
        replaced by a default.
        """
        clean = {}
        for key, value in values.items():
            name = key[len(PREFIX) + 1:] if key.startswith(PREFIX + '.') else key
            clean[name] = value
        expected = set(cls.names())
        unknown = sorted(set(clean) - expected)
        missing = sorted(expected - set(clean))
        if unknown:
            raise ValueError(f'unknown robot parameter(s): {", ".join(unknown)}')
        if missing:
            raise ValueError(f'missing robot parameter(s): {", ".join(missing)}')
        return cls(**clean)

    def as_dict(self) -> dict[str, float]:
        """The parameters as a plain ``{name: value}`` dict (no prefix)."""
        return dataclasses.asdict(self)

    def replace(self, **changes: float) -> 'RobotParams':
        """A copy with some parameters changed (validated like the original)."""
        return dataclasses.replace(self, **changes)

    # Derived quantities, so that no caller recomputes them differently.
    @property
    def stall_torque(self) -> float:
        """Stall torque at the supply voltage, N m: K_m V / R."""
        return self.motor_km * self.supply_voltage / self.motor_resistance

    @property
    def no_load_speed(self) -> float:
        """No-load wheel speed at the supply voltage, rad/s: K_m V / (K_m K_e + b R)."""
        return (self.motor_km * self.supply_voltage
                / (self.motor_km * self.motor_ke + self.motor_friction * self.motor_resistance))


def default_path() -> str:
    """Path of the installed ``robot.yaml`` (ament index), else the one in the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = os.path.join(get_package_share_directory(PACKAGE), 'config', FILE_NAME)
        if os.path.isfile(path):
            return path
    except (ImportError, LookupError, ValueError):
        pass
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.join(os.path.dirname(here), 'config', FILE_NAME)


def read_params_file(path: str) -> dict[str, Any]:
    """The ``robot`` parameters of a ROS 2 parameters file, as ``{name: value}``.

    Looks in the ``/**`` section (and, failing that, in any node section) for ``robot``.
    """
    with open(path, encoding='utf-8') as f:
        doc = yaml.safe_load(f) or {}
    if not isinstance(doc, dict):
        raise ValueError(f'{path}: not a ROS 2 parameters file')
    sections = [doc.get('/**')] + [v for k, v in doc.items() if k != '/**']
    for section in sections:
        if isinstance(section, dict):
            params = section.get('ros__parameters', {})
            robot = params.get(PREFIX) if isinstance(params, dict) else None
            if isinstance(robot, dict):
                return dict(robot)
    raise ValueError(f'{path}: no "{PREFIX}" parameters found')


def load_robot_params(path: str | None = None, **overrides: float) -> RobotParams:
    """Load the robot from ``path`` (default: the package's ``robot.yaml``), with overrides."""
    values = read_params_file(path or default_path())
    values.update(overrides)
    return RobotParams.from_mapping(values)
