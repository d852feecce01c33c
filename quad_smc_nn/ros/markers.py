"""
A vehicle to watch: visualization_msgs/MarkerArray of the quadrotor and its reference.

Every marker is in ``world`` (no TF needed), stamped in sim time, with a stable
namespace and id, so a viewer (RViz, Foxglove) updates it in place:

- ns ``vehicle``: 0 the body (a flat box in the vehicle's pose), 1 the two arms
  (LINE_LIST), 2-5 the rotor discs 1-4 (colour from blue at rest to red at w_max,
  diameter growing with the speed), 6 the thrust arrow along body z (0.5 m at
  hover thrust);
- ns ``reference``: 0 the reference point, 1 its heading (0.3 m along the yaw).

Rotor positions follow from the mixer's signs (eq. 7): U2 = Kp (w3^2 - w1^2) rolls
about +x, so rotor 3 is at +y and rotor 1 at -y; U3 = Kp (w4^2 - w2^2) pitches about
+y, so rotor 4 is at -x and rotor 2 at +x (a moment about +y comes from thrust at -x).
"""

import math
from typing import Sequence

from geometry_msgs.msg import Point
from quad_smc_nn.core.attitude import body_to_world, euler_to_quaternion
from quad_smc_nn.core.state import PHI, PSI, THETA, X, Y, Z
from quad_smc_nn.ros.messages import stamp
from quad_smc_nn.ros.topics import WORLD_FRAME
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

VEHICLE, REFERENCE = 'vehicle', 'reference'
BODY, ARMS, ROTORS, THRUST = 0, 1, 2, 6  # ids; the rotors are 2..5
POINT, HEADING = 0, 1
THRUST_LENGTH = 0.5  # m at hover thrust (U1 = m g)


def rotor_offsets(arm: float):
    """Return the body-frame positions of rotors 1-4 (see the module docstring)."""
    return ((0.0, -arm, 0.0), (arm, 0.0, 0.0), (0.0, arm, 0.0), (-arm, 0.0, 0.0))


def _marker(ns: str, marker_id: int, kind: int, t: float, rgba) -> Marker:
    m = Marker(ns=ns, id=marker_id, type=kind, action=Marker.ADD)
    m.header.frame_id = WORLD_FRAME
    m.header.stamp = stamp(t)
    m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    return m


def _place(m: Marker, position, quaternion) -> Marker:
    p, q = m.pose.position, m.pose.orientation
    p.x, p.y, p.z = (float(v) for v in position)
    q.x, q.y, q.z, q.w = quaternion
    return m


def _point(xyz) -> Point:
    return Point(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def vehicle_markers(state: Sequence[float], speeds: Sequence[float], speed_max: float,
                    thrust: float, weight: float, arm: float, t: float) -> MarkerArray:
    """Return the vehicle's markers for a state, its rotor speeds (rad/s) and thrust U1 (N)."""
    state = [float(v) for v in state]
    center = (state[X], state[Y], state[Z])
    attitude = euler_to_quaternion(state[PHI], state[THETA], state[PSI])
    body = _place(_marker(VEHICLE, BODY, Marker.CUBE, t, (0.2, 0.2, 0.25, 1.0)), center,
                  attitude)
    body.scale.x = body.scale.y = 0.6 * arm
    body.scale.z = 0.08
    rotors = [body_to_world(state, offset) for offset in rotor_offsets(arm)]
    arms = _marker(VEHICLE, ARMS, Marker.LINE_LIST, t, (0.1, 0.1, 0.1, 1.0))
    arms.pose.orientation.w = 1.0
    arms.scale.x = 0.03
    arms.points = [_point(rotors[0]), _point(rotors[2]), _point(rotors[1]), _point(rotors[3])]
    markers = [body, arms]
    for i, (position, w) in enumerate(zip(rotors, speeds)):
        level = min(max(float(w) / speed_max, 0.0), 1.0) if speed_max > 0 else 0.0
        disc = _place(_marker(VEHICLE, ROTORS + i, Marker.CYLINDER, t,
                              (level, 0.2, 1.0 - level, 0.8)), position, attitude)
        disc.scale.x = disc.scale.y = 0.4 * arm * (0.5 + level)
        disc.scale.z = 0.01
        markers.append(disc)
    length = THRUST_LENGTH * max(float(thrust), 0.0) / weight if weight > 0 else 0.0
    arrow = _marker(VEHICLE, THRUST, Marker.ARROW, t, (1.0, 0.6, 0.0, 1.0))
    arrow.pose.orientation.w = 1.0
    arrow.points = [_point(center), _point(body_to_world(state, (0.0, 0.0, length)))]
    arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.02, 0.05, 0.08
    markers.append(arrow)
    return MarkerArray(markers=markers)


def reference_markers(position, yaw: float, t: float) -> MarkerArray:
    """Return the reference point and its heading."""
    point = _place(_marker(REFERENCE, POINT, Marker.SPHERE, t, (0.1, 0.8, 0.1, 0.9)),
                   position, (0.0, 0.0, 0.0, 1.0))
    point.scale.x = point.scale.y = point.scale.z = 0.1
    heading = _marker(REFERENCE, HEADING, Marker.ARROW, t, (0.1, 0.8, 0.1, 0.9))
    heading.pose.orientation.w = 1.0
    tip = (position[0] + 0.3 * math.cos(yaw), position[1] + 0.3 * math.sin(yaw), position[2])
    heading.points = [_point(position), _point(tip)]
    heading.scale.x, heading.scale.y, heading.scale.z = 0.015, 0.04, 0.06
    return MarkerArray(markers=[point, heading])
