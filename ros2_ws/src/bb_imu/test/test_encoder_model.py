"""Unit tests of the encoder model (bb_imu.encoder) against an independent, edge-level
simulation of the quadrature signals and the two decoders (the report's rising-edge-of-A
interrupt, and full quadrature)."""

import math

import numpy as np
import pytest

from bb_imu.encoder import EncoderConfig, EncoderModel

CYCLES = 562                    # A/B cycles per wheel revolution (48 CPR x 47:1 / 4)
DT = 0.005


def channels(angle):
    """A and B of the encoder at ``angle`` [rad]: A high in the first half of each cycle, B
    a quarter cycle ahead (so B is high when A rises going forward, as on the report's robot)."""
    p = angle * CYCLES / (2 * math.pi)
    a = (p - math.floor(p)) < 0.5
    q = p + 0.25
    b = (q - math.floor(q)) < 0.5
    return a, b


class SeedDecoder:
    """The report's sketch: interrupt on the rising edge of A; counter++ if B high else --."""

    def __init__(self, angle):
        self.a, _ = channels(angle)
        self.count = 0

    def feed(self, angle):
        a, b = channels(angle)
        if a and not self.a:
            self.count += 1 if b else -1
        self.a = a


class QuadratureDecoder:
    """Full quadrature: every transition of (A, B), +1 or -1 by the Gray-code order."""

    ORDER = {(True, True): 0, (True, False): 1, (False, False): 2, (False, True): 3}

    def __init__(self, angle):
        self.state = self.ORDER[channels(angle)]
        self.count = 0

    def feed(self, angle):
        s = self.ORDER[channels(angle)]
        step = (s - self.state) % 4
        assert step != 2, 'decoder skipped a state: the test trajectory is too coarse'
        self.count += {0: 0, 1: 1, 3: -1}[step]
        self.state = s


def trajectory(n, seed=0):
    """A wheel wandering back and forth: smooth random motion, many direction changes,
    amplitudes from a fraction of a tick to tens of ticks [rad]."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    angle = np.zeros(n)
    for _ in range(6):
        amp = rng.uniform(0.002, 0.15)
        angle += amp * np.sin(2 * math.pi * rng.uniform(0.2, 3.0) * t + rng.uniform(0, 6.3))
    return angle + 0.3  # start between edges


def fine(angles, sub=50):
    """The same trajectory linearly interpolated ``sub`` times finer (monotonic between the
    model's samples, as the model assumes)."""
    x = np.arange(len(angles))
    xf = np.linspace(0, len(angles) - 1, (len(angles) - 1) * sub + 1)
    return np.interp(xf, x, angles)


@pytest.mark.parametrize('decoder,cpr,offset', [(SeedDecoder, 562, 0.5),
                                                (QuadratureDecoder, 2248, 0.0)])
def test_counts_equal_an_edge_level_decoder_in_both_directions(decoder, cpr, offset):
    angles = trajectory(1500)
    sub = 100
    dense = fine(angles, sub)
    model = EncoderModel(EncoderConfig(counts_per_rev=cpr, reverse_edge_offset=offset), n=1)
    dec = decoder(dense[0])
    p0, _ = model.update([angles[0]])
    c0 = round(p0[0] * cpr / (2 * math.pi))
    mismatches = 0
    for k in range(1, len(angles)):
        for x in dense[(k - 1) * sub + 1:k * sub + 1]:
            dec.feed(x)
        pos, _ = model.update([angles[k]], DT)
        count = round(pos[0] * cpr / (2 * math.pi))
        mismatches += (count - c0) != dec.count
    reversals = int(np.sum(np.diff(np.sign(np.diff(angles))) != 0))
    assert mismatches == 0, (f'{mismatches} of {len(angles) - 1} samples differ from the edge '
                             f'decoder ({reversals} direction changes)')


def test_full_quadrature_count_is_floor_of_the_angle_in_ticks():
    cpr = 2248
    tick = 2 * math.pi / cpr
    model = EncoderModel(EncoderConfig(counts_per_rev=cpr, reverse_edge_offset=0.0), n=2)
    ticks = [0.0, 0.5, 1.0, 1.999, 2.0, 7.25, 3.0, 2.9999, -0.5, -1.0, -1.0001, -7.5, 4.0]
    for i, u in enumerate(ticks):
        pos, _ = model.update([u * tick, -u * tick], None if i == 0 else DT)
        expected = [math.floor(u + 1e-12), math.floor(-u + 1e-12)]
        # exact ticks: the angle u * tick round-trips to u up to 1 ulp, hence the 1e-12
        assert np.allclose(pos / tick, expected), f'u={u}: {pos / tick} vs {expected}'


def test_report_decoder_exact_ticks_forward_backward_and_dither():
    tick = 2 * math.pi / 562
    m = EncoderModel(EncoderConfig(), n=1)
    seq = [  # (ticks, expected count)
        (0.2, 0), (0.9, 0), (1.0, 1), (3.7, 3),    # forward: steps up at integers
        (3.6, 3), (3.5, 3), (3.4, 2), (1.6, 1),    # backward: steps down at n + 1/2
        (1.3, 0),                                  # crossed 1.5
    ]
    counts = []
    for i, (u, _) in enumerate(seq):
        pos, _ = m.update([u * tick], None if i == 0 else DT)
        counts.append(round(pos[0] / tick))
    expected = [c for _, c in seq]
    assert counts == expected, counts
    # dither across the edge at 1.5 that is not counted going forward: each swing back loses
    # a count; dither across the integer 2 gains one per swing forward
    for _ in range(3):
        m.update([1.6 * tick], DT)
        m.update([1.4 * tick], DT)
    pos, _ = m.update([1.4 * tick], DT)
    assert round(pos[0] / tick) == 0 - 3, round(pos[0] / tick)
    m.update([2.1 * tick], DT)         # forward across 1.5 (nothing) and 2 (+1): -2
    for _ in range(3):
        m.update([1.9 * tick], DT)
        m.update([2.1 * tick], DT)
    pos, _ = m.update([2.1 * tick], DT)
    assert round(pos[0] / tick) == -2 + 3, round(pos[0] / tick)


@pytest.mark.parametrize('speed', [3.0, -3.0, 0.37, 25.0])
@pytest.mark.parametrize('window', [1, 10])
def test_speed_at_constant_speed_is_within_one_tick_per_window(speed, window):
    cfg = EncoderConfig(speed_window=window)
    model = EncoderModel(cfg, n=2)
    worst = 0.0
    for k in range(400):
        t = k * DT
        _, vel = model.update([0.1 + speed * t, -0.1 - speed * t], None if k == 0 else DT)
        if k == 0:
            assert np.all(vel == 0.0)
            continue
        span = min(k, window) * DT
        bound = cfg.tick / span            # one tick over the window's elapsed time
        err = np.abs(vel - np.array([speed, -speed]))
        assert np.all(err <= bound * (1 + 1e-9)), (
            f'sample {k}: speed {vel} vs {speed} rad/s, bound {bound:.3f} rad/s')
        if k >= window:
            worst = max(worst, float(err.max()))
    assert worst <= cfg.tick / (window * DT) * (1 + 1e-9), worst


def test_speed_window_uses_the_elapsed_time_of_the_window():
    cpr = 1000
    tick = 2 * math.pi / cpr
    model = EncoderModel(EncoderConfig(counts_per_rev=cpr, reverse_edge_offset=0.0,
                                       speed_window=3), n=1)
    dts = [None, 0.01, 0.02, 0.01, 0.03]
    ticks = [0, 2, 6, 8, 14]      # exact integer tick positions (+0.5 to stay off the edges)
    out = [model.update([(u + 0.5) * tick], dt)[1][0] for u, dt in zip(ticks, dts)]
    # eq. 41: omega = 2 pi N / (N_PPR T), over the last 3 intervals (fewer at the start)
    expected = [0.0, 2 * tick / 0.01, 6 * tick / 0.03, 8 * tick / 0.04, 12 * tick / 0.06]
    assert np.allclose(out, expected), (out, expected)


def test_reset_and_validation():
    m = EncoderModel(EncoderConfig(), n=2)
    m.update([1.0, 1.0])
    m.update([2.0, 2.0], DT)
    m.reset()
    pos, vel = m.update([0.0, 0.0])
    assert np.all(pos == 0.0) and np.all(vel == 0.0)
    for bad_dt in (0.0, -DT, float('nan'), float('inf'), None):
        with pytest.raises(ValueError, match='dt'):
            m.update([0.0, 0.0], bad_dt)
    with pytest.raises(ValueError, match='finite'):
        m.update([0.0, float('nan')], DT)
    with pytest.raises(ValueError, match='2 elements'):
        m.update([0.0], DT)
    for kwargs in ({'counts_per_rev': 0}, {'reverse_edge_offset': 1.0},
                   {'speed_window': 0}, {'counts_per_rev': 2.5}):
        with pytest.raises(ValueError, match=next(iter(kwargs))):
            EncoderConfig(**kwargs)
