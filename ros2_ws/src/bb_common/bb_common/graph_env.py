"""The environment of a node process of the graph: where its executable is, which Fast DDS profile.

Used by the launcher (``bb_bringup.launcher.processes``), by the tests' node processes
(:mod:`bb_common.testing`) and by ``scripts/env.sh``'s rule, so that a node started by hand, by
the launcher or by a test runs with the same discovery settings (docs/discovery.md).
"""

from __future__ import annotations

import os


def find_executable(package: str, executable: str) -> str:
    """``<prefix>/lib/<package>/<executable>`` from AMENT_PREFIX_PATH, as ros2run finds it."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if not prefix:
            continue
        path = os.path.join(prefix, 'lib', package, executable)
        if os.path.isfile(path) and os.access(path, os.X_OK):
            return path
    raise FileNotFoundError(
        f'executable {package}/{executable} not found in AMENT_PREFIX_PATH; '
        f'run scripts/setup.sh and source scripts/env.sh')


#: The workspace's Fast DDS profile (docs/discovery.md), below a share folder, and the variable
#: that names it (Fast DDS 2.14, Jazzy).
DDS_PROFILE = os.path.join('bb_common', 'config', 'fastdds.xml')
DDS_PROFILE_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'


def dds_profile_env(env: dict) -> dict:
    """``env`` with the workspace's Fast DDS profile (the installed bb_common's), unless the
    user named a profile file or switched it off (``BB_DDS_PROFILE=off``). The same rule as
    scripts/env.sh."""
    env = dict(env)
    if env.get('BB_DDS_PROFILE', 'on') == 'off':
        if env.get(DDS_PROFILE_VARIABLE, '').endswith(DDS_PROFILE):   # ours, set before
            del env[DDS_PROFILE_VARIABLE]
    elif not env.get(DDS_PROFILE_VARIABLE):
        shares = [os.path.join(p, 'share') for p in env.get('AMENT_PREFIX_PATH', '').split(
            os.pathsep) if p]
        found = next((path for path in (os.path.join(s, DDS_PROFILE) for s in shares)
                      if os.path.isfile(path)), None)
        if found is None:
            raise FileNotFoundError(f'{DDS_PROFILE} not found in AMENT_PREFIX_PATH; run '
                                    'scripts/setup.sh and source scripts/env.sh')
        env[DDS_PROFILE_VARIABLE] = found
    return env
