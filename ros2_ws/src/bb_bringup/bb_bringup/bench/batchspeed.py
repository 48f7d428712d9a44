"""What bounds the batch path's speed: the plant replaying the batch run's own trajectory.

``simspeed`` compares the batch path with the plant alone (``step_sensor_period`` +
``sample`` with zero duty, the robot standing still). A balancing robot costs PyBullet more
per step than one at rest, so the batch path cannot reach the plant alone's speed even with
cores that cost nothing. :func:`replay` measures that bound: a fresh plant held and released
as in the batch run and driven with the batch run's duties, i.e. the batch run's physics with
no sensor model, estimator, controller or episode around it. The replay must end in the
batch run's final state (``same_trajectory``), or it measured another motion.
"""

from __future__ import annotations

import time


def replay(robot, cfg, result) -> dict:
    """Replay the plant of one batch run (:class:`bb_bringup.batch.BatchResult` of ``cfg``,
    without pushes or rig): ``{'realtime_factor', 'wall_s', 'same_trajectory'}``."""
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
        t0 = time.perf_counter()
        for d in duties:
            if plant.held and released is not None and plant.t >= released - half:
                plant.hold(False)            # the episode's release, at the same step
            plant.sample()
            plant.step_sensor_period(d, d)
        wall = time.perf_counter() - t0
        final = plant.sample()
    same = (final.tilt == result.final_state['tilt'] and final.x == result.final_state['x'])
    return {'realtime_factor': len(duties) / cfg.sensor_rate / wall, 'wall_s': wall,
            'same_trajectory': bool(same)}
