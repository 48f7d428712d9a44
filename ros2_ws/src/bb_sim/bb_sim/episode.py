"""When the sim lets go of the body: the hold-until-ready rule, shared by sim_node and the batch path.

A person holds a real robot still until its IMU is calibrated and the controller is running,
then lets go. The sim does the same: the body is held at ``initial_tilt`` from the start of an
episode until every party it waits for (by default the estimator and the controller, through
their ``~/ready`` topics, see :mod:`bb_common.readiness`) is ready, then for ``release_time``
more, then released. Times are episode times [s] (0 at the start or reset of an episode): the
stamp of the sample at which a party became ready, so that a lockstep run releases at the same
sample however late the message arrives (as long as it arrives within ``release_time``).

With no party to wait for the body is released at ``release_time``, as before the handshake.
"""

from __future__ import annotations

from typing import Iterable


class ReleaseGate:
    """The release rule of one episode.

    Parameters
    ----------
    release_time : float
        s held after the last party became ready (>= 0).
    parties : iterable of str
        Names of what the release waits for (topics in the sim node, roles on the batch path).
    """

    def __init__(self, release_time: float, parties: Iterable[str] = ()):
        if not release_time >= 0.0:
            raise ValueError(f'release_time must be >= 0, got {release_time!r}')
        self.release_time = float(release_time)
        self.parties = tuple(parties)
        self.reset()

    def reset(self) -> None:
        """A new episode: nobody is ready yet, the body is held."""
        self._ready_at: dict[str, float | None] = dict.fromkeys(self.parties)
        self._why: dict[str, str] = dict.fromkeys(self.parties, 'not heard yet')
        self.released_at: float | None = None

    @property
    def holds(self) -> bool:
        """Whether the body is held at the start of the episode (released later)."""
        return bool(self.parties) or self.release_time > 0.0

    def update(self, party: str, ready: bool, t: float, why: str = '') -> None:
        """``party`` is ready (or not, because ``why``) as of episode time ``t`` [s].

        Readiness that started before this episode counts from its start (t clipped to 0); a
        party that stops being ready before the release delays it again. A party the gate does
        not wait for is ignored.
        """
        if party not in self._ready_at:
            return
        if ready:
            if self._ready_at[party] is None:
                self._ready_at[party] = max(0.0, float(t))
            self._why[party] = ''
        else:
            self._ready_at[party] = None
            self._why[party] = why or 'not ready'

    def waiting_for(self) -> dict[str, str]:
        """``{party: why}`` of the parties not ready yet (empty when all are)."""
        return {p: self._why[p] for p, t in self._ready_at.items() if t is None}

    def release_at(self) -> float | None:
        """Episode time of the release, or None while some party is not ready."""
        if any(t is None for t in self._ready_at.values()):
            return None
        return max(self._ready_at.values(), default=0.0) + self.release_time

    def due(self, t: float, half_period: float = 0.0) -> bool:
        """Whether a held body is to be released at episode time ``t`` (within half a period)."""
        if self.released_at is not None:
            return False
        at = self.release_at()
        return at is not None and t >= at - half_period

    def mark_released(self, t: float) -> None:
        self.released_at = float(t)

    def describe(self) -> str:
        """What the hold waits for, for a status or a progress line."""
        if self.released_at is not None:
            return f'released at {self.released_at:.3f} s'
        waiting = self.waiting_for()
        if waiting:
            return 'held: waiting for ' + '; '.join(f'{p} ({why})' for p, why in waiting.items())
        return f'held: ready, release at {self.release_at():.3f} s'
