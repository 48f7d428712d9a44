"""The batch path beside the plant alone, and what bounds it (``scripts/bench.py simspeed``).

:func:`compare` times, in turn and ``repeats`` times each (the fastest of each kept: the
repetition least disturbed by the rest of a shared machine):

- ``plant``: the plant alone, ``step_sensor_period`` + ``sample`` with zero duty (the robot
  standing still);
- ``batch``: the batch path (:class:`bb_bringup.batch.BatchGraph`, the run only);
- ``batch_plant``: :func:`replay`, the batch run's own physics alone. A balancing robot costs
  PyBullet more per step than one at rest, so the batch path cannot reach the plant alone's
  speed even with cores that cost nothing: a fresh plant held and released as in the batch run
  and driven with its duties, with no sensor model, estimator, controller or episode around
  it. The replay must end in the batch run's final state (``same_trajectory``).

Each gives sim seconds per wall second (``realtime_factor``) and per second of this process's
CPU time (``cpu_factor``: on a loaded machine the wall clock also counts the time the process
waited for a core; the CPU time does not).

:func:`pieces` says where a batch run's time goes: each core and the plant timed per call
inside the run, per period.
"""

from __future__ import annotations

import collections
import time


def _timed(fn) -> tuple[float, float, object]:
    """``(wall s, CPU s, result)`` of ``fn()``."""
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - w0, time.process_time() - c0, out


def _figures(sim_s: float, wall: float, cpu: float) -> dict:
    return {'realtime_factor': sim_s / wall, 'wall_s': wall,
            'cpu_factor': sim_s / cpu if cpu > 0 else float('inf'), 'cpu_s': cpu}


def compare(robot, cfg, repeats: int = 3) -> dict:
    """``{'plant', 'batch', 'batch_plant'}`` figures (module docstring) of the batch run ``cfg``
    (no pushes, no rig): the shortest wall and the shortest CPU time of ``repeats`` each."""
    from bb_bringup import batch
    from bb_sim.plant import Plant
    n = int(round(cfg.duration * cfg.sensor_rate))
    times = {'plant': [], 'batch': [], 'batch_plant': []}     # (wall s, CPU s) per repetition
    same = True
    for _ in range(repeats):
        with Plant(robot, physics_rate=cfg.physics_rate, sensor_rate=cfg.sensor_rate) as plant:
            plant.reset(0.0)

            def alone():
                for _ in range(n):
                    plant.step_sensor_period(0.0, 0.0)
                    plant.sample()
            times['plant'].append(_timed(alone)[:2])
        with batch.BatchGraph(cfg, robot) as graph:
            wall, cpu, result = _timed(graph.run)      # the run only (not PyBullet's start-up)
        times['batch'].append((wall, cpu))
        r = replay(robot, cfg, result)
        times['batch_plant'].append((r['wall_s'], r['cpu_s']))
        same = same and r['same_trajectory']
    out = {name: _figures(n / cfg.sensor_rate, min(w for w, _ in t), min(c for _, c in t))
           for name, t in times.items()}
    out['batch_plant']['same_trajectory'] = same
    return out


def replay(robot, cfg, result) -> dict:
    """Replay the plant of one batch run (:class:`bb_bringup.batch.BatchResult` of ``cfg``,
    without pushes or rig): figures as :func:`compare`'s and ``same_trajectory``."""
    from bb_sim.plant import Plant
    if cfg.pushes or cfg.rig is not None:
        raise ValueError('replay: a run without pushes and rig')
    duties = result.duty.tolist()
    released = result.released_at
    with Plant(robot, physics_rate=cfg.physics_rate, sensor_rate=cfg.sensor_rate,
               dead_zone=cfg.dead_zone, backlash=cfg.backlash, pwm_bits=cfg.pwm_bits,
               seed=cfg.seed) as plant:
        plant.reset(cfg.initial_tilt)
        plant.hold(released is None or released > 0.0)
        half = 0.5 * plant.dt

        def run():
            for d in duties:
                if plant.held and released is not None and plant.t >= released - half:
                    plant.hold(False)            # the episode's release, at the same step
                plant.sample()
                plant.step_sensor_period(d, d)
        wall, cpu, _ = _timed(run)
        final = plant.sample()
    same = (final.tilt == result.final_state['tilt'] and final.x == result.final_state['x'])
    return dict(_figures(len(duties) / cfg.sensor_rate, wall, cpu), same_trajectory=bool(same))


#: What :func:`pieces` times: (label, object path in the graph, method). Indented labels are
#: inside the one above (their time is part of it).
PIECES = (
    ('plant: step_sensor_period', 'plant', 'step_sensor_period'),
    ('plant: sample', 'plant', 'sample'),
    ('sensors + estimator (_sense)', '', '_sense'),
    ('  encoder model', 'encoders', 'read'),
    ('  MPU-6050 model', 'imu', 'sample'),
    ('  estimator runner + filter', 'runner', 'process'),
    ('controller (_controller_answer)', '', '_controller_answer'),
    ('  answering rule: joint state', 'rule', 'on_joint_states'),
    ('  answering rule: estimate', 'rule', 'on_estimate'),
    ('    controller core step', 'controller', 'step'),
    ('      state observer', 'controller.observer', 'estimate'),
)


def pieces(robot, cfg, repeats: int = 3) -> dict:
    """Where one batch run's time goes: ``{label: us per period}`` of :data:`PIECES` and
    ``'total'`` (wall clock, the fastest of ``repeats`` runs), ``'loop, episode, records'``
    (the total less the plant and the two top-level pieces).

    Each piece is timed by a wrapper on its bound method (``time.perf_counter_ns``, about
    0.1 us per call more than the run alone); the results are the run's, unchanged.
    """
    from bb_bringup import batch
    n = int(round(cfg.duration * cfg.sensor_rate))
    best = None
    for _ in range(repeats):
        spent = collections.Counter()
        with batch.BatchGraph(cfg, robot) as graph:
            for label, where, name in PIECES:
                obj = graph
                for part in filter(None, where.split('.')):
                    obj = getattr(obj, part)
                setattr(obj, name, _timing(getattr(obj, name), spent, label))
            t0 = time.perf_counter_ns()
            graph.run()
            total = time.perf_counter_ns() - t0
        if best is None or total < best[0]:
            best = (total, spent)
    total, spent = best
    out = {label: spent[label] / n * 1e-3 for label, _, _ in PIECES}
    out['total'] = total / n * 1e-3
    out['loop, episode, records'] = out['total'] - sum(
        out[label] for label, _, _ in PIECES if not label.startswith(' '))
    return out


def _timing(fn, spent: collections.Counter, label: str):
    clock = time.perf_counter_ns

    def timed(*args, **kwargs):
        t0 = clock()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[label] += clock() - t0
    return timed
