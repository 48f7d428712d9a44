"""The batch path with a loop latency: each answer acts a whole number of periods late; or with
the command path to the motors stalling (:func:`run_stalls`).

What a live graph does on a loaded machine (and a robot's driver chain always does a little):
the controller answers sample k only ``periods`` sensor periods after it was taken, and the
command acts from then on. Here the controller's clock reads ``t_k + periods * T`` when it
steps on sample k (so it measures the estimate's age, as the node does with its clock), and
the sim takes the answer to sample k at period k + ``periods``, keeping the previous command
until then. ``periods = 0`` is the batch path itself (the lockstep graph).

    from bb_bringup.delayed import run_delayed
    result = run_delayed(BatchConfig(initial_tilt=0.15, duration=10), periods=2)
"""

from __future__ import annotations

import collections

from bb_bringup.batch import BatchConfig, BatchGraph, BatchResult


def run_delayed(cfg: BatchConfig, periods: int, compensate: bool = True,
                robot=None) -> BatchResult:
    """One batch run whose every answer acts ``periods`` sensor periods late (see the module
    docstring); ``compensate``: the controller's latency compensation on (its default) or off.
    """
    if int(periods) != periods or periods < 0:
        raise ValueError(f'periods must be an integer >= 0, got {periods!r}')
    periods = int(periods)
    with BatchGraph(cfg, robot=robot) as graph:
        core = graph.controller
        core.latency_compensation = bool(compensate)
        if periods:
            lag_s = periods / cfg.sensor_rate
            core.clock = lambda: graph.sim_time() + lag_s
        # before the first answer arrives the motors are at 0 (the body is held then); a
        # sample the controller did not answer leaves the command before it acting
        late = collections.deque([0.0] * periods)
        steps = graph.periods()
        acting = 0.0
        try:
            period = steps.send(None)
            while True:
                if periods:
                    late.append(None if period.answer is None else period.answer[0])
                    due = late.popleft()
                    acting = acting if due is None else due
                period = steps.send(acting if periods else None)
        except StopIteration:
            pass
        return graph.result


def run_stalls(cfg: BatchConfig, length: int, every: int, start: float = 1.0,
               robot=None) -> BatchResult:
    """One batch run whose command path to the motors stalls: from sim time ``start`` [s], in
    every ``every`` sensor periods the sim receives nothing for ``length`` periods (the motors
    keep the command from before the stall), then the newest answer. The controller answers
    and the estimator hears each command as usual: what was measured live, where the sim's
    command subscription received nothing for 60 ms while the controller sent 12 commands
    (docs/estimation.md, "The graph's default")."""
    if not (int(length) == length and int(every) == every and 0 < length < every):
        raise ValueError(f'need integers 0 < length < every, got {length!r}, {every!r}')
    with BatchGraph(cfg, robot=robot) as graph:
        first = int(round(start * cfg.sensor_rate))
        heard = [None]                  # the command the controller sent for this period
        if hasattr(graph.filter, 'set_command'):
            set_command = graph.filter.set_command
            graph.filter.set_command = lambda duty: set_command(
                duty if heard[0] is None else heard[0])
        steps = graph.periods()
        held = 0.0
        try:
            period = steps.send(None)
            while True:
                answer = None if period.answer is None else period.answer[0]
                heard[0] = answer
                stalled = period.k >= first and (period.k - first) % every < length
                if not stalled and answer is not None:
                    held = answer
                period = steps.send(held if stalled else None)
        except StopIteration:
            pass
        return graph.result
