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

:class:`VehicleView` publishes the vehicle's markers and its path (nav_msgs/Path in
``world``) at the rates of :class:`quad_smc_nn.protocols.flight.ViewerPacer`.

The arrays are written as CDR bytes (:class:`quad_smc_nn.ros.wire.CdrLayout`): building
the seven Marker objects and having rclpy convert them took 0.34 ms here, 20 times a
wall second in the thread of the sim's 1 kHz loop; the bytes take 32 us.
"""

import math
from typing import Sequence

from nav_msgs.msg import Path
from quad_smc_nn.core.attitude import body_to_world, euler_to_quaternion
from quad_smc_nn.core.state import PHI, PSI, THETA, X, Y, Z
from quad_smc_nn.protocols.flight import ViewerPacer
from quad_smc_nn.ros import topics, wire
from quad_smc_nn.ros.topics import WORLD_FRAME
from visualization_msgs.msg import Marker, MarkerArray

VEHICLE, REFERENCE = 'vehicle', 'reference'
BODY, ARMS, ROTORS, THRUST = 0, 1, 2, 6  # ids; the rotors are 2..5
POINT, HEADING = 0, 1
THRUST_LENGTH = 0.5  # m at hover thrust (U1 = m g)
UNIT = (0.0, 0.0, 0.0, 1.0)  # the identity quaternion (x, y, z, w)


def rotor_offsets(arm: float):
    """Return the body-frame positions of rotors 1-4 (see the module docstring)."""
    return ((0.0, -arm, 0.0), (arm, 0.0, 0.0), (0.0, arm, 0.0), (-arm, 0.0, 0.0))


def _marker_layout(layout: wire.CdrLayout, ns: str, marker_id: int, kind: int, points: int):
    """
    Append one visualization_msgs/Marker: in ``world``, ADD, shown until replaced.

    Its values at encoding: the stamp, then pose, scale and colour (7 + 3 double,
    4 float), then ``points`` points (3 double each) if any. Every other field is
    empty: no lifetime, not frame-locked, no colours, texture, text or mesh.
    """
    layout.var('iI', 4)  # header.stamp
    layout.string(WORLD_FRAME)  # header.frame_id
    layout.string(ns)
    layout.const('iii', marker_id, kind, Marker.ADD, align=4)
    layout.var('10d4f', 8)  # pose (position, orientation), scale, color (r, g, b, a)
    layout.const('iI', 0, 0, align=4)  # lifetime 0: forever
    layout.const('?', False, align=1)  # frame_locked
    layout.const('I', points, align=4)
    if points:
        layout.var(f'{3 * points}d', 8)
    layout.const('I', 0, align=4)  # colors
    layout.string('')  # texture_resource
    layout.const('iI', 0, 0, align=4)  # texture: sensor_msgs/CompressedImage header stamp,
    layout.string('')  # its frame_id,
    layout.string('')  # format
    layout.const('I', 0, align=4)  # and data
    layout.const('I', 0, align=4)  # uv_coordinates
    layout.string('')  # text
    layout.string('')  # mesh_resource
    layout.string('')  # mesh_file.filename
    layout.const('I', 0, align=4)  # mesh_file.data
    layout.const('?', False, align=1)  # mesh_use_embedded_materials


def _array_layout(*markers) -> wire.CdrLayout:
    """Return the layout of a MarkerArray of (ns, id, type, points) markers."""
    layout = wire.CdrLayout()
    layout.const('I', len(markers), align=4)
    for marker in markers:
        _marker_layout(layout, *marker)
    return layout


_VEHICLE = _array_layout((VEHICLE, BODY, Marker.CUBE, 0), (VEHICLE, ARMS, Marker.LINE_LIST, 4),
                         *((VEHICLE, ROTORS + i, Marker.CYLINDER, 0) for i in range(4)),
                         (VEHICLE, THRUST, Marker.ARROW, 2))
_REFERENCE = _array_layout((REFERENCE, POINT, Marker.SPHERE, 0),
                           (REFERENCE, HEADING, Marker.ARROW, 2))


def vehicle_markers(state: Sequence[float], speeds: Sequence[float], speed_max: float,
                    thrust: float, weight: float, arm: float, t: float) -> bytes:
    """Return the serialized MarkerArray of a state, its rotor speeds (rad/s) and U1 (N)."""
    state = [float(v) for v in state]
    stamp = wire.stamp_values(t)
    center = (state[X], state[Y], state[Z])
    attitude = euler_to_quaternion(state[PHI], state[THETA], state[PSI])
    rotors = [tuple(float(c) for c in body_to_world(state, offset))
              for offset in rotor_offsets(arm)]
    groups = [stamp, (*center, *attitude, 0.6 * arm, 0.6 * arm, 0.08, 0.2, 0.2, 0.25, 1.0),
              stamp, (0.0, 0.0, 0.0, *UNIT, 0.03, 0.0, 0.0, 0.1, 0.1, 0.1, 1.0),
              (*rotors[0], *rotors[2], *rotors[1], *rotors[3])]
    for position, w in zip(rotors, speeds):
        level = min(max(float(w) / speed_max, 0.0), 1.0) if speed_max > 0 else 0.0
        size = 0.4 * arm * (0.5 + level)
        groups += [stamp, (*position, *attitude, size, size, 0.01, level, 0.2, 1.0 - level, 0.8)]
    length = THRUST_LENGTH * max(float(thrust), 0.0) / weight if weight > 0 else 0.0
    tip = tuple(float(c) for c in body_to_world(state, (0.0, 0.0, length)))
    groups += [stamp, (0.0, 0.0, 0.0, *UNIT, 0.02, 0.05, 0.08, 1.0, 0.6, 0.0, 1.0),
               (*center, *tip)]
    return _VEHICLE.pack(*groups)


def reference_markers(position, yaw: float, t: float) -> bytes:
    """Return the serialized MarkerArray of the reference point and its heading."""
    stamp = wire.stamp_values(t)
    position = tuple(float(c) for c in position)
    tip = (position[0] + 0.3 * math.cos(yaw), position[1] + 0.3 * math.sin(yaw), position[2])
    return _REFERENCE.pack(
        stamp, (*position, *UNIT, 0.1, 0.1, 0.1, 0.1, 0.8, 0.1, 0.9),
        stamp, (0.0, 0.0, 0.0, *UNIT, 0.015, 0.04, 0.06, 0.1, 0.8, 0.1, 0.9), (*position, *tip))


class VehicleView:
    """
    /quad/markers (the vehicle) and /quad/path (its last ``path_length`` poses) of a node.

    ``vehicle``: the VehicleParams drawn (arm, weight); ``speed_max``: the rotor speed
    drawn red; the rates: ``viz.marker_rate`` (wall) and ``sim_node.path_rate`` (sim).
    """

    def __init__(self, node, vehicle, speed_max: float, marker_rate: float, path_rate: float,
                 path_length: int):
        self.markers, self.path = (node.create_publisher(kind, topic, topics.qos(topic))
                                   for kind, topic in ((MarkerArray, topics.MARKERS),
                                                       (Path, topics.PATH)))
        self.pacer, self.poses = ViewerPacer(marker_rate, path_rate), wire.PathEncoder(path_length)
        self.arm, self.weight = vehicle.arm_length, vehicle.mass * vehicle.gravity
        self.speed_max = speed_max

    def retune(self, viz) -> None:
        """Take a new ``viz.marker_rate``."""
        self.pacer.marker_rate = viz.marker_rate

    def publish(self, plant, t: float, now: float, last: bool) -> None:
        """Publish what is due of the plant's state at sim time ``t``, wall time ``now``."""
        if self.pacer.markers_due(now):
            self.markers.publish(vehicle_markers(
                plant.state, plant.rotor_speeds, self.speed_max, plant.inputs[0], self.weight,
                self.arm, t))
        append, publish = self.pacer.path_due(t, now, last)
        if append:
            self.poses.append(plant.state, t)
        if publish:
            self.path.publish(self.poses.encode(t))
