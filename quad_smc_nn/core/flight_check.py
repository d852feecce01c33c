"""
Was the flight a flight? A crash or a lost vehicle is a failure, said in one line.

Two rules, on the recorded (or flown) positions, with the bounds of :class:`CheckParams`
(a scenario's ``check`` section):

- the vehicle fell: after it had been airborne (above ``airborne_height``) it is back
  below ``ground_height`` for ``ground_time`` before the end;
- the vehicle is lost: after ``transient`` its 3D error exceeds ``error_bound`` for
  ``error_time`` without a break.

A flight flown as intended (the paper's matrix, the robustness replays, a realtime
soak) never trips them; ``check.enabled`` false turns the judge off.
"""

from typing import Optional

import numpy as np


def _first_run(flags, t, duration: float) -> Optional[int]:
    """Return the index where ``flags`` first holds for ``duration`` without a break."""
    start = None
    for i, flag in enumerate(flags):
        if not flag:
            start = None
            continue
        if start is None:
            start = i
        if t[i] - t[start] >= duration:
            return start
    return None


def verdict(t, position, position_ref, check) -> Optional[str]:
    """Return None for a flight, else one line saying what happened and when."""
    if not check.enabled or len(t) == 0:
        return None
    t = np.asarray(t, dtype=float)
    position = np.asarray(position, dtype=float)
    z = position[:, 2]
    airborne = np.nonzero(z > check.airborne_height)[0]
    if len(airborne):
        after = airborne[0]
        down = _first_run(z[after:] < check.ground_height, t[after:], check.ground_time)
        if down is not None:
            return (f'the vehicle fell: back on the ground (z < {check.ground_height:g} m) at '
                    f't = {t[after + down]:.2f} s after it had flown')
    error = np.linalg.norm(position - np.asarray(position_ref, dtype=float), axis=1)
    late = t > check.transient
    lost = _first_run((error > check.error_bound) & late, t, check.error_time)
    if lost is not None:
        return (f'the vehicle was lost: its 3D error stayed above {check.error_bound:g} m for '
                f'{check.error_time:g} s from t = {t[lost]:.2f} s')
    return None
