"""
The environment of every ROS process the project starts: own domain, loopback, DDS timings.

One function, :func:`graph_env`, used by the orchestrator, the tests and the benchmarks:
the network rule (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and the graph's own
``ROS_DOMAIN_ID``), the ament prefix of this installation, and the Fast DDS profile
``fastdds_profile.xml`` (faster participant announcements and reliable heartbeats, see
the file) unless the user already chose a profile, and one OpenBLAS thread (unless set).
"""

import os
import sys
from typing import Dict, Mapping, Optional

# The Fast DDS 2.x variable (rmw_fastrtps of Jazzy) and its 3.x spelling; either set by the
# user wins over ours.
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
PROFILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'fastdds_profile.xml')
# The nodes' math is on vectors of 4 to 12: numpy's OpenBLAS thread pool does nothing for
# them but start, and its thread spins at import: importing quad_sim_node.node took 0.32-0.34
# s of CPU here with it, 0.21-0.25 s with one thread (ten starts each).
BLAS_THREADS = {'OPENBLAS_NUM_THREADS': '1'}


def use_profile(env) -> None:
    """Point ``env`` (a dict, or ``os.environ``) at our Fast DDS profile unless one is set."""
    if not any(env.get(name) for name in PROFILE_VARIABLES) and os.path.isfile(PROFILE):
        env[PROFILE_VARIABLES[0]] = PROFILE


def graph_env(domain: int, base: Optional[Mapping[str, str]] = None,
              force_localhost: bool = True) -> Dict[str, str]:
    """
    Return the environment of a graph process in ``domain``.

    ``base`` defaults to this process's environment. With ``force_localhost`` False a
    discovery range the user set is kept (the orchestrator); otherwise it is LOCALHOST.
    """
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(domain)
    if force_localhost:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    else:
        env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    prefixes = [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if sys.prefix not in prefixes and os.path.isdir(os.path.join(sys.prefix, 'share',
                                                                 'ament_index')):
        env['AMENT_PREFIX_PATH'] = os.pathsep.join(prefixes + [sys.prefix])
    env['PYTHONUNBUFFERED'] = '1'
    for name, value in BLAS_THREADS.items():
        env.setdefault(name, value)
    use_profile(env)
    return env
