"""The DC gearmotor model against its closed forms: torque line, dead zone, PWM steps, backlash."""

import math

import pytest

from bb_description.robot_params import load_robot_params

from bb_sim.motor import GearMotor

REPORT_DATASHEET_STALL_TORQUE = 0.611  # N m, Pololu 47:1 datasheet figure quoted by the report


def make_motor(**kw):
    p = load_robot_params()
    return GearMotor(p.motor_km, p.motor_ke, p.motor_resistance, p.motor_friction,
                     p.supply_voltage, **kw), p


def test_stall_torque_and_no_load_speed_follow_from_km_ke_r():
    m, p = make_motor()
    stall = m.torque(m.voltage(1.0), 0.0)
    assert stall == pytest.approx(p.motor_km * 12.0 / p.motor_resistance, rel=1e-12)
    no_load = m.no_load_speed
    assert m.torque(12.0, no_load) == pytest.approx(0.0, abs=1e-12)
    expected = p.motor_km * 12.0 / (p.motor_km * p.motor_ke
                                    + p.motor_friction * p.motor_resistance)
    assert no_load == pytest.approx(expected, rel=1e-12)
    # The figures beside the report's datasheet (reported, not required to agree: the report's
    # K_m, K_e, R were estimated separately and give a lower stall torque than the datasheet).
    ratio = stall / REPORT_DATASHEET_STALL_TORQUE
    msg = (f'stall torque K_m V/R = {stall:.4f} N m vs datasheet '
           f'{REPORT_DATASHEET_STALL_TORQUE} N m '
           f'(ratio {ratio:.3f}); no-load speed {no_load:.2f} rad/s = '
           f'{no_load * 60 / (2 * math.pi):.1f} rpm')
    print(msg)
    assert 0.5 < ratio < 1.0, msg


def test_torque_is_km_v_minus_ke_w_over_r_minus_b_w():
    m, p = make_motor()
    for v, w in ((6.0, 3.0), (-4.0, 10.0), (0.0, -7.0)):
        expected = p.motor_km * (v - p.motor_ke * w) / p.motor_resistance - p.motor_friction * w
        assert m.torque(v, w) == pytest.approx(expected, rel=1e-12)
    tw, tb = m.step(0.5, 2.0, 1e-3)
    assert tw == pytest.approx(m.torque(6.0, 2.0)) and tb == -tw


def test_duty_is_clipped_and_dead_zone_gives_no_voltage():
    m, _ = make_motor(dead_zone=0.1)
    assert m.voltage(0.099) == 0.0 and m.voltage(-0.099) == 0.0
    assert m.voltage(0.1) == pytest.approx(1.2) and m.voltage(-0.5) == pytest.approx(-6.0)
    assert m.voltage(3.0) == pytest.approx(12.0) and m.voltage(-3.0) == pytest.approx(-12.0)
    # In the dead zone the shorted motor still brakes by its back-EMF.
    tw, _ = m.step(0.05, 5.0, 1e-3)
    assert tw == pytest.approx(-m.damping * 5.0)


def test_8_bit_pwm_rounds_the_duty_to_k_over_255():
    m, _ = make_motor(pwm_bits=8)
    for duty in (0.3001, -0.7777, 0.001, 0.999):
        k = round(duty * 255)
        assert m.voltage(duty) == pytest.approx(k / 255 * 12.0, rel=1e-12), duty
    assert m.voltage(0.0019) == 0.0  # below half a step
    steps = {m.quantise(d / 1000) for d in range(-1000, 1001)}
    assert len(steps) == 511, len(steps)


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match='dead_zone'):
        make_motor(dead_zone=1.0)
    with pytest.raises(ValueError, match='pwm_bits'):
        make_motor(pwm_bits=3.5)
    with pytest.raises(ValueError, match='backlash'):
        make_motor(backlash=-0.01)


def run_until_contact(m, duty, wheel_speed, dt, max_steps=1000):
    """Steps until the wheel gets torque; returns (steps, torques)."""
    torques = []
    for k in range(max_steps):
        tw, tb = m.step(duty, wheel_speed, dt)
        torques.append((tw, tb))
        if tw != 0.0:
            return k + 1, torques
    raise AssertionError('no contact')


def test_backlash_transmits_nothing_until_the_band_is_crossed():
    band = 0.03
    m, _ = make_motor(backlash=band, motor_inertia=4e-6, substeps=100)
    dt = 1e-4
    steps, torques = run_until_contact(m, 1.0, 0.0, dt)
    # Free rotor side from rest at the centre: phi(t) = w_inf (t - tau (1 - exp(-t / tau))).
    w_inf, tau = m.no_load_speed, m.motor_inertia / m.damping
    t = 0.0
    while w_inf * (t - tau * (1 - math.exp(-t / tau))) < band / 2:
        t += 1e-7
    t_contact = steps * dt
    assert t - dt <= t_contact <= t + dt, (t_contact, t)
    # Meanwhile the body carried the stator reaction of the accelerating rotor side.
    assert all(tw == 0.0 and tb < 0.0 for tw, tb in torques[:-1])
    assert m.side == 1 and m.gap == pytest.approx(band / 2)
    # Once in contact the wheel (held still) gets the stall torque.
    tw, tb = m.step(1.0, 0.0, dt)
    assert tw == pytest.approx(m.stall_torque) and tb == pytest.approx(-m.stall_torque)
    # Reversing the duty opens the contact; the rotor side crosses the whole band.
    steps_back, _ = run_until_contact(m, -1.0, 0.0, dt)
    assert m.side == -1 and m.gap == pytest.approx(-band / 2)
    assert steps_back > steps, (steps_back, steps)
    tw, _ = m.step(-1.0, 0.0, dt)
    assert tw == pytest.approx(-m.stall_torque)


def test_backlash_impact_hands_over_the_rotor_momentum():
    band = 0.02
    m, _ = make_motor(backlash=band, motor_inertia=4e-6, substeps=50)
    dt = 1e-3
    wheel_impulse = body_impulse = 0.0
    for _ in range(20):
        tw, tb = m.step(0.8, 0.0, dt)
        wheel_impulse += tw * dt
        body_impulse += tb * dt
        if m.side:
            break
    # Angular momentum about the axle: what the stator gave the rotor side (-body_impulse)
    # is in the wheel (wheel_impulse) plus the rotor side (J_m w_m = J_m * 0 after the impact).
    assert m.side == 1
    assert wheel_impulse == pytest.approx(-body_impulse, rel=1e-9), (wheel_impulse, body_impulse)


def test_no_backlash_is_a_direct_drive():
    m, _ = make_motor(backlash=0.0)
    assert m.step(0.3, -1.0, 1e-3) == pytest.approx((m.torque(3.6, -1.0), -m.torque(3.6, -1.0)))
