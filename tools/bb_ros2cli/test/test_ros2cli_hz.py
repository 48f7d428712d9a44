"""``ros2 topic hz`` of a 50 Hz publisher: ros2cli's printout, rate within 2 %."""

import re

from bb_common import testing as bbt

REPORT = re.compile(r'average rate: (\d+\.\d{3})\n'
                    r'\tmin: (\d+\.\d{3})s max: (\d+\.\d{3})s std dev: (\d+\.\d{5})s '
                    r'window: (\d+)\n')


def test_hz_reports_50_hz_within_2_percent(ros_env, cli):
    with cli.start_talker(ros_env, '/bb_rate', 'std_msgs/msg/Float64', '{data: 1.0}', 50.0):
        with cli.start_ros2(['topic', 'hz', '/bb_rate', '--window', '100'], ros_env) as hz:
            bbt.wait_for(lambda: len(REPORT.findall(hz.output())) >= 3, 20.0,
                         describe=lambda: hz.output(), processes=[hz])
            status = hz.stop()
    reports = REPORT.findall(cli.log_text(hz))
    rate, min_dt, max_dt, std, window = reports[-1]
    assert abs(float(rate) - 50.0) <= 1.0, f'measured {rate} Hz, expected 50 Hz +-2 %'
    assert int(window) == 100, reports
    assert float(min_dt) <= 0.020 <= float(max_dt), reports[-1]
    # Only reports and nothing else (no traceback at Ctrl-C), exit status 0.
    assert REPORT.sub('', cli.log_text(hz)) == '', cli.log_text(hz)
    assert status == 0, cli.log_text(hz)
