"""Message stamps as integer nanoseconds, the one conversion every node and tool uses.

Integer nanoseconds are exact: two stamps of the same sample compare equal, and a difference
of stamps is a duration without float rounding. No rclpy import: works on any object with
``sec`` and ``nanosec`` (builtin_interfaces/Time, or a plain stand-in in a test).
"""

from __future__ import annotations

NS_PER_S = 1_000_000_000


def stamp_ns(stamp) -> int:
    """A builtin_interfaces/Time (``sec``, ``nanosec``) as integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def sec_nanosec(ns: int) -> tuple[int, int]:
    """Integer nanoseconds as the ``(sec, nanosec)`` pair of a builtin_interfaces/Time."""
    return divmod(int(ns), NS_PER_S)


def to_stamp(ns: int, msg=None):
    """``ns`` written into ``msg`` (a builtin_interfaces/Time, new if None), which is returned."""
    if msg is None:
        from builtin_interfaces.msg import Time
        msg = Time()
    msg.sec, msg.nanosec = sec_nanosec(ns)
    return msg


def clock_ns(clock) -> int:
    """An rclpy Clock's present time as integer nanoseconds: ``clock.now().nanoseconds``
    without building the ``rclpy.time.Time`` (about 1 us instead of 2 per call)."""
    handle = clock.handle
    with handle:
        return handle.get_now().nanoseconds
