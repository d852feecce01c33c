"""
Turn a recorded bag of the graph into the flight log the metrics and figures take.

:func:`flight_log` reads a bag (directory or .mcap file) and aligns its streams in
SIM time by their header stamps (never by the recorder's wall-clock log time): one
sample per distinct ``/quad/odom`` stamp t_k, joined with the messages stamped t_k
of ``/quad/reference`` (the sample's own stamp, although the trajectory node sends
it a control period ahead), ``/quad/control_inputs`` (the applied U1..U4 in force
from t_k), ``/quad/rotor_command`` (the command answering the state of t_k) and
``/quad/controller/telemetry`` (its ``stamp`` field; adaptive gains by label). The
result has the keys of :data:`quad_smc_nn.analysis.metrics.LOG_SHAPES` (plus ``state``,
``velocity_ref`` and the telemetry sections), like :func:`quad_smc_nn.core.offline.fly`.

The scenario (vehicle mass, rotor limit, controller, trajectory, disturbance gains)
is not in the bag: ``/parameter_events`` carries only runtime changes, and the
events of the nodes' start are sent before the recorder has matched them. It comes
from ``scenario.yaml`` in the bag directory (``Scenario.as_dict()`` as YAML, written
by whoever starts the flight), from a file given by the caller, or the defaults.
docs/evaluation.md describes the contract.
"""

import math
import os
import struct
from typing import Any, Dict, List, Optional, Tuple

import numpy as np
from quad_smc_nn import scenario_file
from quad_smc_nn.bag.reader import iter_raw, mcap_file, message_class, record
from quad_smc_nn.bag.schema import BagError
from quad_smc_nn.core import controllers
from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.core.state import POSITION, PSI
from quad_smc_nn.ros import messages, topics, wire
from trajectory_msgs.msg import MultiDOFJointTrajectory

SCENARIO_FILE = 'scenario.yaml'
# Streams every sample needs (topic -> message type as recorded).
REQUIRED = {
    topics.ODOM: 'nav_msgs/msg/Odometry',
    topics.REFERENCE: 'trajectory_msgs/msg/MultiDOFJointTrajectory',
    topics.CONTROL_INPUTS: 'geometry_msgs/msg/WrenchStamped',
    topics.COMMAND: 'sensor_msgs/msg/JointState',
}
# Needed for the gains (absent for PID: the labels have no gain section).
OPTIONAL = {topics.TELEMETRY: 'std_msgs/msg/Float64MultiArray'}


class EvaluationError(Exception):
    """A bag cannot be evaluated (the message is one line for the user)."""


def scenario_path(bag_path: str) -> Optional[str]:
    """Return the ``scenario.yaml`` stored with a bag, or None when there is none."""
    directory = bag_path if os.path.isdir(bag_path) else os.path.dirname(bag_path)
    candidate = os.path.join(directory or '.', SCENARIO_FILE)
    return candidate if os.path.isfile(candidate) else None


def load_scenario(path: str, record: bool = False) -> Scenario:
    """Return the Scenario of a YAML file (``record``: a bag's, read as scenario_file does)."""
    try:
        return scenario_file.load(path, record)
    except ParameterError as exc:
        raise EvaluationError(str(exc).splitlines()[0]) from None


def bag_scenario(bag_path: str, override: Optional[str] = None) -> Tuple[Scenario, str]:
    """
    Return (scenario, where it came from) for a bag.

    ``override`` (a YAML file) wins; else the bag's ``scenario.yaml``; else the
    defaults (``Scenario()``, i.e. ``VehicleParams()`` etc.), named after the bag.
    """
    if override:
        return load_scenario(override), override
    found = scenario_path(bag_path)
    if found:
        return load_scenario(found, record=True), found
    name = os.path.basename(os.path.normpath(bag_path))
    if name.endswith('.mcap'):
        name = name[:-len('.mcap')]
    return Scenario(name=name or 'flight'), 'defaults'


def bag_conventions(bag_path: str) -> int:
    """
    Return the conventions of a bag's streams (:data:`quad_smc_nn.ros.topics.CONVENTIONS`).

    As its ``scenario.yaml`` records them; one without the key is of conventions 1 (the
    graph before REP 105); a bag without a scenario file is read as standard (the current).
    """
    found = scenario_path(bag_path)
    if found is None:
        return topics.CONVENTIONS
    try:
        return scenario_file.conventions(found)
    except ParameterError as exc:
        raise EvaluationError(str(exc)) from None


def plant_rotor_speed_max(scenario: Scenario) -> float:
    """Return the plant's w_max (rad/s): the vehicle with the scenario's mass/inertia mismatch."""
    d = scenario.disturbance
    plant = scenario.vehicle.scaled(1.0 + d.mass_mismatch, 1.0 + d.inertia_mismatch)
    return plant.rotor_speed_max


def _telemetry_fast(data: bytes):
    label, values = wire.float64_array_cdr(data)
    return label, values


def _telemetry_slow(msg):
    return (msg.layout.dim[0].label if msg.layout.dim else ''), tuple(msg.data)


def _ns(msg) -> int:
    return messages.nanoseconds(msg.header.stamp)


def _decoders(conventions: int):
    """
    Return topic -> (raw little-endian CDR -> (key, value), message -> (key, value)).

    The key is the stamp in ns, for the telemetry its label (its stamp is a field). The
    odometry's angular twist is the body rates in conventions 2, Euler rates in 1.
    """
    body = conventions >= 2
    return {
        topics.ODOM: (lambda d: wire.odometry_cdr_to_state(d, body),
                      lambda m: (_ns(m), messages.odometry_to_state(m, body))),
        topics.REFERENCE: (lambda d: wire.trajectory_cdr_to_reference(d, MultiDOFJointTrajectory),
                           lambda m: (_ns(m), messages.trajectory_to_reference(m))),
        topics.CONTROL_INPUTS: (wire.wrench_cdr, lambda m: (_ns(m), messages.wrench_values(m))),
        topics.COMMAND: (wire.joint_state_cdr_velocities,
                         lambda m: (_ns(m), tuple(m.velocity))),
        topics.TELEMETRY: (_telemetry_fast, _telemetry_slow),
    }


def paper_inputs(wrench, arm: float, conventions: int):
    """Return the paper's (U1, U2, U3, U4) of an applied wrench (fx, fy, fz, tx, ty, tz)."""
    _, _, fz, tx, ty, tz = wrench
    if conventions >= 2:  # moments d U2, d U3 in N m
        return fz, tx / arm, ty / arm, tz
    return fz, tx, ty, tz


def _decode(decoders, topic: str, type_name: str, data: bytes):
    """Return (key, value) of a raw message: our CDR walkers, else rclpy's deserializer."""
    fast, slow = decoders[topic]
    if data[:2] == b'\x00\x01':
        try:
            return fast(data)
        except (ValueError, struct.error, TypeError):
            pass  # another layout (e.g. several trajectory points): the general decoder
    from rclpy.serialization import deserialize_message
    return slow(deserialize_message(data, message_class(type_name)))


def _read(bag_path: str, conventions: int):
    """Return {topic: {stamp ns: decoded value}} (first per stamp), counts and labels."""
    decoders = _decoders(conventions)
    wanted = {**REQUIRED, **OPTIONAL}
    by_stamp: Dict[str, Dict[int, Any]] = {t: {} for t in wanted}
    counts = dict.fromkeys(wanted, 0)
    labels = None
    try:
        mcap_file(bag_path)
        for raw in iter_raw(bag_path, list(wanted), ordered=False):
            topic = raw.topic
            if raw.type_name != wanted[topic]:
                raise EvaluationError(f'{bag_path}: {topic} has type {raw.type_name}, '
                                      f'expected {wanted[topic]}')
            counts[topic] += 1
            key, value = _decode(decoders, topic, raw.type_name, raw.data)
            if topic == topics.TELEMETRY:
                if not key:
                    continue
                if labels is None:
                    labels = key.split(',')
                elif key.split(',') != labels:
                    counts['telemetry_other_layouts'] = counts.get(
                        'telemetry_other_layouts', 0) + 1
                    continue  # another controller's layout on the topic: not this flight's
                value = dict(zip(key.split(','), value))
                if 'stamp' not in value:
                    continue
                key = int(round(value['stamp'] * 1e9))
            # Lockstep resends a state (and its cached answer) while it waits: keep one.
            by_stamp[topic].setdefault(key, value)
    except BagError as exc:
        raise EvaluationError(str(exc).splitlines()[0]) from None
    except EvaluationError:
        raise
    except Exception as exc:  # noqa: B902 - a corrupt file can fail anywhere in decoding
        raise EvaluationError(f'{bag_path}: unreadable bag ({type(exc).__name__}: {exc})'
                              .splitlines()[0]) from None
    return by_stamp, counts, labels or []


def sample_gaps(t: np.ndarray, period: float) -> List[Dict]:
    """Return the stretches where samples are missing: [{'after_s', 'before_s', 'missing'}]."""
    if t.size < 2:
        return []
    steps = np.rint(np.diff(t) / period).astype(np.int64)
    return [{'after_s': float(t[i]), 'before_s': float(t[i + 1]), 'missing': int(steps[i] - 1)}
            for i in np.flatnonzero(steps > 1)]


def bag_record(bag_path: str) -> Optional[Dict]:
    """Return what the recorder wrote about the bag's completeness (None: none, unreadable)."""
    try:
        return record(bag_path)
    except (BagError, OSError):
        return None


def gap_text(info: Dict) -> str:
    """Return a few words on what the log lacks: '' when it lacks nothing."""
    gaps, parts = info['gaps'], []
    if gaps:
        missing = sum(g['missing'] for g in gaps)
        where = ', '.join(f't = {g["after_s"]:.2f}-{g["before_s"]:.2f} s' for g in gaps[:3])
        more = f' and {len(gaps) - 3} more' if len(gaps) > 3 else ''
        parts.append(f'{missing:,} samples missing in {len(gaps)} '
                     f'{"gap" if len(gaps) == 1 else "gaps"} ({where}{more})')
    end, duration = info['t_end'], info.get('duration') or 0.0
    if duration and end < duration - 1.5 * info['sample_period']:
        parts.append(f'the log ends at t = {end:.2f} s of a {duration:g} s flight')
    return '; '.join(parts) + ': metrics over what is there' if parts else ''


def flight_log(bag_path: str, scenario: Optional[Scenario] = None,
               scenario_file: Optional[str] = None) -> Tuple[Dict[str, np.ndarray], Dict]:
    """
    Return (log, info) of a recorded flight, aligned in sim time by header stamps.

    ``scenario`` (else :func:`bag_scenario` of the bag and ``scenario_file``) gives
    the plant's rotor limit w_max: the rotor speeds of the log are the commands
    answering each state, clipped to [0, w_max], which is what the plant applies
    when it has no motor lag (``sim.motor_time_constant`` = 0; with a lag the
    applied speeds trail the command). Samples lacking a required stream are
    left out and counted in ``info['dropped']``, but for the final state, which has no
    applied input (it is never stepped). ``info['gaps']`` lists the stretches of the
    log with samples missing (start, end, how many), ``info['record']`` what the
    recorder wrote about the bag's completeness (None if nothing). Raise
    :class:`EvaluationError` (one line) for a missing or unreadable bag, or one without
    a required topic (named).
    """
    source = 'argument'
    if scenario is None:
        scenario, source = bag_scenario(bag_path, scenario_file)
    conventions = bag_conventions(bag_path)
    by_stamp, counts, labels = _read(bag_path, conventions)
    for topic in REQUIRED:
        if not counts[topic]:
            raise EvaluationError(f'{bag_path}: no {topic} messages in the bag '
                                  f'(needed: {", ".join(REQUIRED)})')
    sections = [(name, names) for name, names in controllers.TELEMETRY_SECTIONS
                if all(label in labels for label in names)]
    need = list(REQUIRED) + ([topics.TELEMETRY] if sections else [])
    odom = by_stamp[topics.ODOM]
    dropped = {topic: 0 for topic in need if topic != topics.ODOM}
    stamps = []
    final = max(odom) if odom else None
    for ns in sorted(odom):
        missing = [topic for topic in need[1:] if ns not in by_stamp[topic]]
        if ns == final and missing:
            continue  # the final state: never stepped, so no input and no command answer it
        for topic in missing:
            dropped[topic] += 1
        if not missing:
            stamps.append(ns)
    if not stamps:
        raise EvaluationError(f'{bag_path}: no /quad/odom stamp has all of '
                              f'{", ".join(need[1:])}')
    w_max = plant_rotor_speed_max(scenario)
    arm = scenario.vehicle.arm_length
    rows = {k: [] for k in ('state', 'position_ref', 'velocity_ref', 'yaw_ref',
                            'thrust_torques', 'rotor_speeds')}
    rows.update({name: [] for name, _ in sections})
    clipped = 0
    for ns in stamps:
        rows['state'].append(odom[ns])
        ref = by_stamp[topics.REFERENCE][ns]
        rows['position_ref'].append(ref.position)
        rows['velocity_ref'].append(ref.velocity)
        rows['yaw_ref'].append(ref.yaw)
        rows['thrust_torques'].append(paper_inputs(by_stamp[topics.CONTROL_INPUTS][ns], arm,
                                                   conventions))
        command = tuple(float(w) for w in by_stamp[topics.COMMAND][ns])
        speeds = tuple(min(max(w, 0.0), w_max) if math.isfinite(w) else 0.0 for w in command)
        clipped += speeds != command
        rows['rotor_speeds'].append(speeds)
        if sections:
            values = by_stamp[topics.TELEMETRY][ns]
            for name, names in sections:
                rows[name].append([values[label] for label in names])
    log = {key: np.asarray(value, dtype=float) for key, value in rows.items()}
    state = log['state']
    log['rotor_command'] = log['rotor_speeds']  # the applied speeds only without a lag
    log['t'] = np.asarray(stamps, dtype=np.int64) * 1e-9
    log['position'] = state[:, list(POSITION)]
    # Decoding wraps yaw to (-pi, pi]; unwrap both (the metrics wrap the error anyway).
    log['yaw'] = np.unwrap(state[:, PSI])
    log['yaw_ref'] = np.unwrap(log['yaw_ref'])
    dt = np.diff(log['t'])
    info = {
        'bag': bag_path,
        'samples': len(stamps),
        'odom_stamps': len(odom),
        'dropped': {'total': max(dropped.values(), default=0), 'lacking': dropped},
        'messages': counts,
        't_start': float(log['t'][0]),
        't_end': float(log['t'][-1]),
        'sample_period': float(np.median(dt)) if dt.size else None,
        'gaps': sample_gaps(log['t'], 1.0 / scenario.sim.control_rate),
        'duration': scenario.sim.duration,  # the flight's; the log may end sooner
        'record': bag_record(bag_path),
        'rotor_speed_max': w_max,
        'clipped_commands': int(clipped),
        'telemetry_sections': [name for name, _ in sections],
        'has_gains': 'gains' in log,
        'scenario_source': source,
        'conventions': conventions,
    }
    return log, info
