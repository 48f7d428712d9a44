"""Bad input the estimators drop and count: free-fall / all-zero frames (bb_kalman.estimator)."""

import math

from bb_kalman.accel_angle import check_sample, accel_limit, gyro_limit
from bb_kalman.estimator import EV_FREEFALL, EV_OUTPUT, EstimatorRunner
from bb_kalman.tilt_kalman import TiltKalman

G = 9.81
PERIOD_NS = 5_000_000


def test_an_all_zero_frame_is_free_fall():
    gl, al = gyro_limit(1000.0), accel_limit(2.0)
    assert check_sample((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), gl, al) == 'freefall'
    assert check_sample((0.0, 0.3, 0.0), (0.5, 0.0, 0.5), gl, al) == 'freefall'  # 0.07 g
    assert check_sample((0.0, 0.0, 0.0), (-G * math.sin(1.2), 0.0, G * math.cos(1.2)),
                        gl, al) is None


def test_zero_frames_while_estimating_are_dropped_counted_and_the_estimate_kept():
    r = EstimatorRunner(TiltKalman(init_samples=20))
    t = 0
    for _ in range(25):
        t += PERIOD_NS
        r.process(t, (0.0, 0.001, 0.0), (-G * math.sin(0.05), 0.0, G * math.cos(0.05)))
    before = r.estimator.angle
    for _ in range(10):
        t += PERIOD_NS
        assert not r.process(t, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        assert r.last_event == EV_FREEFALL
    assert r.counters['dropped_freefall'] == 10 and r.estimator.initialised
    assert r.estimator.angle == before            # nothing reached the filter
    t += PERIOD_NS
    assert r.process(t, (0.0, 0.001, 0.0), (-G * math.sin(0.05), 0.0, G * math.cos(0.05)))
    assert r.last_event == EV_OUTPUT and abs(r.estimator.angle - 0.05) < 0.01


def test_a_tiny_max_gap_is_refused_with_the_reason():
    from bb_kalman.settings import PARAMS
    spec = PARAMS['kalman']['max_gap']
    assert spec.problem(0.1) is None
    reason = spec.problem(1e-9)
    assert reason and '0.01' in reason
    assert 'every sample a gap' in spec.description
