"""The robot parameter file is the report's Table 4, and bad values are refused with the reason."""

import math

import pytest

from bb_description.robot_params import RobotParams, load_robot_params


def test_defaults_are_the_report_table_4():
    p = load_robot_params()
    assert (p.body_mass, p.wheel_mass, p.body_inertia, p.wheel_radius, p.wheel_inertia,
            p.com_height, p.motor_ke, p.motor_km, p.motor_resistance, p.motor_friction,
            p.gravity, p.supply_voltage) == (
        0.987, 0.025, 3.83e-3, 0.04, 4e-5, 0.102, 0.855, 0.316, 7.2, 0.002, 9.81, 12.0)


def test_body_inertia_is_the_homogeneous_box_of_eq_55():
    p = load_robot_params()
    box = p.body_mass / 12.0 * (p.body_height ** 2 + p.body_depth ** 2)
    assert box == pytest.approx(p.body_inertia, rel=2e-3), box
    assert p.com_height == pytest.approx(p.body_height / 2)


def test_motor_figures_follow_from_km_ke_r():
    p = load_robot_params()
    assert p.stall_torque == pytest.approx(0.316 * 12 / 7.2)
    assert p.no_load_speed == pytest.approx(0.316 * 12 / (0.316 * 0.855 + 0.002 * 7.2))


@pytest.mark.parametrize('name,value,reason', [
    ('body_mass', -1.0, '> 0'),
    ('wheel_radius', math.nan, 'finite'),
    ('motor_friction', -0.1, '>= 0'),
    ('com_height', 0.5, 'within the body'),
])
def test_bad_values_are_refused_with_the_reason(name, value, reason):
    with pytest.raises(ValueError, match=reason):
        load_robot_params(**{name: value})


def test_unknown_and_missing_names_are_errors():
    values = load_robot_params().as_dict()
    with pytest.raises(ValueError, match='unknown robot parameter'):
        RobotParams.from_mapping({**values, 'body_mas': 1.0})
    del values['gravity']
    with pytest.raises(ValueError, match='missing robot parameter'):
        RobotParams.from_mapping(values)
