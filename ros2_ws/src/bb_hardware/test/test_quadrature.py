"""The GPIO quadrature decoder fed with edge sequences counts as bb_imu's encoder model does."""

import math

import numpy as np
import pytest

from bb_hardware.quadrature import (QuadratureDecoder, counts_per_cycle, edges,
                                    model_reverse_edge_offset, quarter, state_at)
from bb_imu.encoder import EncoderConfig, EncoderModel

CYCLES = 562      # A/B cycles per wheel revolution on the report's motor
DT = 0.005


def wandering(n, seed):
    """Wheel angle [rad]: smooth random motion with many reversals, dithers of under a tick
    and excursions of tens of ticks, at most a few edges per sample."""
    rng = np.random.default_rng(seed)
    speed = np.cumsum(rng.normal(0.0, 0.6, n))
    speed -= np.linspace(0, 1, n) * speed[-1]
    angle = np.cumsum(np.clip(speed, -15, 15) * DT)
    return angle


def drive(decoder, angles):
    """Feed the edges of a motion through the decoder; counts after each sample."""
    q = quarter(angles[0], CYCLES)
    out = []
    for a in angles:
        q1 = quarter(a, CYCLES)
        for ch, level in edges(q, q1):
            decoder.edge(ch, level)
        q = q1
        out.append(decoder.count)
    return np.array(out)


@pytest.mark.parametrize('decoding', ['x1', 'x4', 'report'])
def test_counts_equal_the_encoder_model_over_a_wandering_wheel(decoding):
    angles = wandering(4000, seed=3)
    reversals = int(np.sum(np.diff(np.sign(np.diff(angles))) != 0))
    assert reversals > 30
    decoder = QuadratureDecoder(decoding, state_at(quarter(angles[0], CYCLES)))
    counts = drive(decoder, angles)
    model = EncoderModel(EncoderConfig(counts_per_rev=CYCLES * counts_per_cycle(decoding),
                                       reverse_edge_offset=model_reverse_edge_offset(decoding)),
                         n=1)
    expected = [model.update([angles[0]])[0][0]]
    for a in angles[1:]:
        expected.append(model.update([a], DT)[0][0])
    expected = np.rint(np.array(expected) / model.config.tick).astype(int)
    assert np.array_equal(counts, expected - expected[0])
    assert decoder.illegal == 0


def test_decodings_differ_as_the_model_says_on_a_dither_across_the_half_cycle():
    # 0.4 -> 0.6 -> 0.4 cycles, ten swings: A rises at 0.5 going back, falls at 0.5 going on
    base = 2 * math.pi / CYCLES
    angles = [0.4 * base, 0.6 * base] * 10 + [0.4 * base]
    report = drive(QuadratureDecoder('report', state_at(quarter(angles[0], CYCLES))), angles)
    x1 = drive(QuadratureDecoder('x1', state_at(quarter(angles[0], CYCLES))), angles)
    assert report[-1] == -10      # the report's decoder loses a count per swing
    assert x1[-1] == 0


def test_full_quadrature_counts_every_edge_and_one_revolution_is_2248_counts():
    d = QuadratureDecoder('x4')
    for ch, level in edges(0, 4 * CYCLES):
        d.edge(ch, level)
    assert d.count == 2248 and d.edges == 2248
    for ch, level in edges(4 * CYCLES, 0):
        d.edge(ch, level)
    assert d.count == 0


def test_illegal_transitions_are_counted_and_change_nothing():
    d = QuadratureDecoder('x4', (1, 1))
    assert d.update(1, 0) == 1
    assert d.update(0, 1) == 0 and d.illegal == 1     # both changed: a missed edge
    assert d.count == 1
    assert d.update(0, 1) == 0 and d.edges == 2       # no change, no edge
    with pytest.raises(ValueError):
        QuadratureDecoder('x2')
