"""Quadrature decoding of the wheel encoders' A/B channels (pure Python, no GPIO).

The channels as a function of the wheel angle in cycles ``u = angle * cycles_per_rev / 2 pi``
(one cycle of A per 4 counts of full quadrature): A high for ``frac(u)`` in [0, 1/2), B a
quarter cycle ahead, high for ``frac(u + 1/4)`` in [0, 1/2). Going forward the state (A, B)
runs 11 -> 10 -> 00 -> 01 -> 11 (a Gray code: one channel changes per edge), and B is high when
A rises, as on the report's robot. This is the signal model bb_imu's encoder tests use.

:class:`QuadratureDecoder` is fed the new (A, B) state at every edge (from GPIO callbacks) and
counts by ``decoding``:

========== ============================================================ ======= ==============
decoding   rule                                                         counts  bb_imu model
========== ============================================================ ======= ==============
``x4``     every edge of A and B, +-1 by the Gray-code order            2248    (2248, 0.0)
``x1``     A rising with B high +1, A falling with B high -1            562     (562, 0.0)
``report`` A rising only: +1 if B high, else -1 (the report's rotary()) 562     (562, 0.5)
========== ============================================================ ======= ==============

(counts per wheel revolution on the report's motor, and the ``(counts_per_rev,
reverse_edge_offset)`` of :class:`bb_imu.encoder.EncoderModel` that counts the same.) A
transition in which both channels changed (an edge was missed) is illegal: it is counted and
changes no count. :func:`edges` makes the edge sequence of a wheel motion (emulation, tests).
"""

from __future__ import annotations

import math

DECODINGS = ('x1', 'x4', 'report')
#: quarter-cycle index (floor(4u) mod 4) -> (A, B)
STATES = ((1, 1), (1, 0), (0, 0), (0, 1))
_ORDER = {s: i for i, s in enumerate(STATES)}


def counts_per_cycle(decoding: str) -> int:
    """Counts per A/B cycle: 4 for x4, 1 otherwise."""
    check_decoding(decoding)
    return 4 if decoding == 'x4' else 1


def model_reverse_edge_offset(decoding: str) -> float:
    """The bb_imu EncoderModel ``reverse_edge_offset`` that counts as ``decoding`` does."""
    check_decoding(decoding)
    return 0.5 if decoding == 'report' else 0.0


def check_decoding(decoding: str) -> None:
    if decoding not in DECODINGS:
        raise ValueError(f'decoding must be one of {DECODINGS}, got {decoding!r}')


def state_at(quarter: int) -> tuple[int, int]:
    """(A, B) in the quarter cycle ``quarter`` (floor(4u))."""
    return STATES[quarter % 4]


class QuadratureDecoder:
    """One encoder's counter (see module docstring). ``count`` starts at 0."""

    def __init__(self, decoding: str = 'x1', state: tuple[int, int] = STATES[0]):
        check_decoding(decoding)
        self.decoding = decoding
        self.state = (int(bool(state[0])), int(bool(state[1])))
        self.count = 0
        self.illegal = 0
        self.edges = 0

    def reset(self, state: tuple[int, int] | None = None) -> None:
        if state is not None:
            self.state = (int(bool(state[0])), int(bool(state[1])))
        self.count = 0
        self.illegal = 0
        self.edges = 0

    def update(self, a, b) -> int:
        """The channels now read (A, B); returns the count change (-1, 0, +1)."""
        new = (int(bool(a)), int(bool(b)))
        old = self.state
        if new == old:
            return 0
        self.state = new
        self.edges += 1
        if new[0] != old[0] and new[1] != old[1]:
            self.illegal += 1          # both changed: an edge was missed, direction unknown
            return 0
        if self.decoding == 'x4':
            step = (_ORDER[new] - _ORDER[old]) % 4   # 1 forward, 3 backward
            delta = 1 if step == 1 else -1
        elif new[0] == old[0]:
            delta = 0                  # a B edge: x1 and report count on A only
        elif self.decoding == 'x1':
            # B high at either A edge: A rising forward (+1), A falling backward (-1)
            delta = (1 if new[0] else -1) if new[1] else 0
        else:  # report: rising edges of A only, B chooses the direction
            delta = (1 if new[1] else -1) if new[0] else 0
        self.count += delta
        return delta

    def edge(self, channel: str, level) -> int:
        """One channel's edge (a GPIO callback: 'a' or 'b', new level)."""
        a, b = self.state
        if channel == 'a':
            a = level
        elif channel == 'b':
            b = level
        else:
            raise ValueError(f"channel must be 'a' or 'b', got {channel!r}")
        return self.update(a, b)


def quarter(angle: float, cycles_per_rev: float) -> int:
    """floor(4u): the quarter cycle the wheel angle [rad] is in."""
    return math.floor(4.0 * angle * cycles_per_rev / (2.0 * math.pi))


def edges(q0: int, q1: int) -> list[tuple[str, int]]:
    """The channel edges ('a' | 'b', new level) between quarter cycles q0 and q1, in order
    (the motion taken as monotonic between the two)."""
    out = []
    step = 1 if q1 > q0 else -1
    q = q0
    while q != q1:
        old = state_at(q)
        q += step
        new = state_at(q)
        ch = 'a' if new[0] != old[0] else 'b'
        out.append((ch, new[0] if ch == 'a' else new[1]))
    return out
