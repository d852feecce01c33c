"""
Message objects of the graph: stamps and decoders of foreign layouts.

Our nodes exchange the per-sample messages as CDR bytes (:mod:`.wire`); a subscriber
of ours that gets another layout (another publisher's) deserializes it with rclpy
and reads it with the decoders here. Conventions: docs/graph.md.
"""

import math
from typing import Tuple

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from quad_smc_nn.core import attitude
from quad_smc_nn.core.attitude import quaternion_to_euler
from quad_smc_nn.core.trajectories import Reference
from quad_smc_nn.ros.topics import ROTOR_NAMES
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory


def stamp(t: float) -> Time:
    """Return the builtin_interfaces/Time of sim time t (s), rounded to the nanosecond."""
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def diagnostics(name: str, message: str, warn: bool, values: dict, when: Time) -> DiagnosticArray:
    """Return a /diagnostics array of one status of the graph (hardware_id quad_sim)."""
    status = DiagnosticStatus(level=DiagnosticStatus.WARN if warn else DiagnosticStatus.OK,
                              name=name, hardware_id='quad_sim', message=message,
                              values=[KeyValue(key=k, value=v) for k, v in values.items()])
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = when
    return msg


def nanoseconds(time_msg) -> int:
    """Return a builtin_interfaces/Time as integer nanoseconds."""
    return time_msg.sec * 1_000_000_000 + time_msg.nanosec


def seconds(time_msg) -> float:
    """Return a builtin_interfaces/Time in seconds."""
    return nanoseconds(time_msg) * 1e-9


def odometry_to_state(msg: Odometry, angular_is_body: bool = True) -> list:
    """Return the 12-state of an Odometry (REP 105: twist in the child frame, body rates)."""
    q = msg.pose.pose.orientation
    p, lin, ang = msg.pose.pose.position, msg.twist.twist.linear, msg.twist.twist.angular
    return attitude.pose_twist_to_state(p.x, p.y, p.z, q.x, q.y, q.z, q.w, lin.x, lin.y, lin.z,
                                        ang.x, ang.y, ang.z, angular_is_body=angular_is_body)


def trajectory_to_reference(msg: MultiDOFJointTrajectory) -> Reference:
    """
    Return the Reference of a one-point trajectory message (yaw wrapped to (-pi, pi]).

    Raise ValueError if it has not exactly one point with a transform, a velocity and an
    acceleration (the first of each is used).
    """
    if len(msg.points) != 1:
        raise ValueError(f'one trajectory point needed, got {len(msg.points)}')
    point = msg.points[0]
    if not (point.transforms and point.velocities and point.accelerations):
        raise ValueError('the point needs a transform, a velocity and an acceleration')
    tr, rot = point.transforms[0].translation, point.transforms[0].rotation
    v, a = point.velocities[0], point.accelerations[0]
    return Reference((tr.x, tr.y, tr.z), (v.linear.x, v.linear.y, v.linear.z),
                     (a.linear.x, a.linear.y, a.linear.z),
                     quaternion_to_euler(rot.x, rot.y, rot.z, rot.w)[2], v.angular.z,
                     a.angular.z)


def check_reference(ref: Reference) -> Reference:
    """Return a Reference if every value of it is finite, else raise ValueError."""
    values = (*ref.position, *ref.velocity, *ref.acceleration, ref.yaw, ref.yaw_rate,
              ref.yaw_acceleration)
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f'reference is not finite ({values})')
    return ref


def joint_state_to_rotor_speeds(msg: JointState, speed_max: float) -> Tuple[float, ...]:
    """
    Return the four rotor speeds of a command; raise ValueError with the reason if invalid.

    Valid: names rotor_1..rotor_4 in order, four velocities, each finite and in
    [0, speed_max] rad/s.
    """
    if tuple(msg.name) != ROTOR_NAMES:
        raise ValueError(f'names must be {", ".join(ROTOR_NAMES)}, got {list(msg.name)}')
    speeds = tuple(float(w) for w in msg.velocity)
    if len(speeds) != 4:
        raise ValueError(f'4 velocities needed, got {len(speeds)}')
    return check_rotor_speeds(speeds, speed_max)


def check_rotor_speeds(speeds: Tuple[float, ...], speed_max: float) -> Tuple[float, ...]:
    """Return four rotor speeds if each is finite and in [0, speed_max], else raise ValueError."""
    for name, w in zip(ROTOR_NAMES, speeds):
        if not math.isfinite(w):
            raise ValueError(f'{name} speed is not finite ({w})')
        if w < 0.0 or w > speed_max:
            raise ValueError(f'{name} speed {w} rad/s is outside [0, {speed_max:.6g}]')
    return speeds


def wrench_values(msg: WrenchStamped) -> Tuple[float, ...]:
    """Return (fx, fy, fz, tx, ty, tz) of a WrenchStamped."""
    f, t = msg.wrench.force, msg.wrench.torque
    return (f.x, f.y, f.z, t.x, t.y, t.z)
