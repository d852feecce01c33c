"""
Check a recorded flight: every control sample of every per-sample stream is in the bag.

Counted by unique sample stamps, not by messages (the sim and the trajectory node
resend while lockstep waits, so raw counts overstate). Sample k is the instant
k / control_rate; N = duration x control_rate is the last. In lockstep every
per-sample topic holds samples 0..N-1, and those published before the command of
N is due (the sim's state, clock and disturbance, the reference sent a period
ahead) hold N too. In realtime the trajectory node follows a best-effort /clock
and the controller answers the states it gets, as on a robot: there only the
sim's own reliable streams must be complete, 0..N.
"""

import struct
from typing import Dict, List, Optional, Set, Tuple

from quad_smc_nn.bag import reader
from quad_smc_nn.core.params import SimParams
from quad_smc_nn.core.state import X, Y, Z
from quad_smc_nn.ros import topics, wire
from trajectory_msgs.msg import MultiDOFJointTrajectory

# topic -> the last required sample, relative to N
LOCKSTEP = {topics.ODOM: 0, topics.CLOCK: 0, topics.DISTURBANCE: 0, topics.REFERENCE: 0,
            topics.COMMAND: -1, topics.TELEMETRY: -1, topics.CONTROL_INPUTS: -1}
REALTIME = {topics.ODOM: 0, topics.CONTROL_INPUTS: 0, topics.DISTURBANCE: 0}


class MissingSamples(Exception):
    """Some stream lacks a sample (the message names the topic and the first missing stamp)."""


def _sample_ns(topic: str, data: bytes) -> int:
    """Return the sim time (ns) a message stands for."""
    if topic == topics.TELEMETRY:  # its first field is the stamp, in s
        return int(round(wire.float64_array_cdr(data)[1][0] * 1e9))
    return wire.header_stamp_ns(data)


def sample_indices(bag_dir: str, names, rate: float) -> Dict[str, Set[int]]:
    """Return the distinct sample indices of each topic in a bag (read in file order)."""
    found: Dict[str, Set[int]] = {t: set() for t in names}
    for message in reader.iter_raw(bag_dir, topics=names, ordered=False):
        try:
            found[message.topic].add(topics.sample_index(
                _sample_ns(message.topic, message.data), rate))
        except (ValueError, IndexError):
            continue  # not a sample of ours (a foreign layout): it cannot stand in for one
    return found


def missing_samples(bag_dir: str, sim: SimParams, time_mode: str
                    ) -> Tuple[Dict[str, int], List[str]]:
    """Return the distinct samples per topic and one line per topic that lacks some."""
    required = REALTIME if time_mode == 'realtime' else LOCKSTEP
    last = int(round(sim.duration * sim.control_rate))
    found = sample_indices(bag_dir, tuple(required), sim.control_rate)
    gaps: List[str] = []
    for topic, offset in required.items():
        want = range(0, last + offset + 1)
        missing = [k for k in want if k not in found[topic]]
        if missing:
            k = missing[0]
            gaps.append(f'{topic} lacks the sample of t = {k / sim.control_rate:.3f} s '
                        f'(k = {k}; {len(missing)} of samples 0..{want[-1]} missing)')
    return {t: len(v) for t, v in found.items()}, gaps


def check_samples(bag_dir: str, sim: SimParams, time_mode: str) -> Dict[str, int]:
    """Return the distinct samples per topic; raise MissingSamples naming the first gap."""
    found, gaps = missing_samples(bag_dir, sim, time_mode)
    if gaps:
        raise MissingSamples('the bag lacks samples: ' + '; '.join(gaps))
    return found


def judge_flight(bag_dir: str, scenario) -> Optional[str]:
    """Return the one-line verdict of a recorded flight's failure, or None (a flight)."""
    from quad_smc_nn.core.flight_check import verdict
    states, references = {}, {}
    for message in reader.iter_raw(bag_dir, topics=(topics.ODOM, topics.REFERENCE),
                                   ordered=False):
        try:
            if message.topic == topics.ODOM:
                ns, state = wire.odometry_cdr_to_state(message.data)
                states.setdefault(ns, (state[X], state[Y], state[Z]))
            else:
                ns, reference = wire.trajectory_cdr_to_reference(message.data,
                                                                 MultiDOFJointTrajectory)
                references.setdefault(ns, reference.position)
        except (ValueError, struct.error):
            continue
    stamps = sorted(ns for ns in states if ns in references)
    return verdict([ns * 1e-9 for ns in stamps], [states[ns] for ns in stamps],
                   [references[ns] for ns in stamps], scenario.check)
