"""
The paper's references (Table 3) and a hover point, with analytic derivatives.

Contract (docs/plugins.md; the kit's ``check_trajectory`` tests it, every entry of
:data:`TRAJECTORIES` passes it): a :class:`Trajectory` subclass, built with no
arguments, whose ``sample(t)`` returns a :class:`Reference` whose velocity and
acceleration are the exact first and second time derivatives of its position (world
frame, m), and likewise for the yaw (rad). ``t`` is a float or a numpy array of times
(then every field is an array of that shape). The registry is the entry-point group
``quad_smc_nn.trajectories`` (this package's four in setup.py, as a plugin's).
"""

import math
from typing import Dict, NamedTuple, Optional, Tuple, Type

import numpy as np
from quad_smc_nn.core.ops import ops_of
from quad_smc_nn.core.plugins import first_line, load as load_plugins


class Reference(NamedTuple):
    """Desired position, velocity, acceleration (world, m) and yaw with derivatives."""

    position: Tuple
    velocity: Tuple
    acceleration: Tuple
    yaw: object
    yaw_rate: object
    yaw_acceleration: object


def extrapolate(ref: Reference, dt: float) -> Reference:
    """
    Return ``ref`` carried ``dt`` seconds on at its constant acceleration (a second-order hold).

    The controller's stand-in for a reference that has not arrived (realtime, within
    ``controller_node.reference_timeout``): exact for a straight line at constant
    acceleration, and within ``|jerk| dt^3 / 6`` of any smooth path.
    """
    half = 0.5 * dt * dt
    return Reference(
        tuple(p + v * dt + a * half for p, v, a in zip(ref.position, ref.velocity,
                                                       ref.acceleration)),
        tuple(v + a * dt for v, a in zip(ref.velocity, ref.acceleration)),
        tuple(ref.acceleration),
        ref.yaw + ref.yaw_rate * dt + ref.yaw_acceleration * half,
        ref.yaw_rate + ref.yaw_acceleration * dt, ref.yaw_acceleration)


class Trajectory:
    """Base class: subclasses set ``name`` and ``doc`` and implement :meth:`sample`."""

    name = ''
    doc = ''

    def sample(self, t) -> Reference:
        """Return the reference at time t (s)."""
        raise NotImplementedError


class Circle(Trajectory):
    """x = 0.5 cos(pi t/20), y = 0.5 sin(pi t/20), z = 3 - 2 cos(pi t/20), psi = sin(pi t/20)."""

    name = 'circle'
    doc = 'Table 3 circle: radius 0.5 m, climbing 1-5 m, period 40 s'
    rate = math.pi / 20.0

    def sample(self, t):
        m, w = ops_of(t), self.rate
        c, s = m.cos(w * t), m.sin(w * t)
        w2 = w * w
        return Reference((0.5 * c, 0.5 * s, 3.0 - 2.0 * c),
                         (-0.5 * w * s, 0.5 * w * c, 2.0 * w * s),
                         (-0.5 * w2 * c, -0.5 * w2 * s, 2.0 * w2 * c),
                         s, w * c, -w2 * s)


class Spiral(Trajectory):
    """x = sin(0.1 t), y = cos(0.1 t), z = 1 + t/10, psi = 0."""

    name = 'spiral'
    doc = 'Table 3 spiral: radius 1 m, climbing 0.1 m/s'
    rate = 0.1

    def sample(self, t):
        m, w = ops_of(t), self.rate
        c, s = m.cos(w * t), m.sin(w * t)
        zero = 0.0 * t
        return Reference((s, c, 1.0 + t / 10.0),
                         (w * c, -w * s, zero + 0.1),
                         (-w * w * s, -w * w * c, zero),
                         zero, zero, zero)


class Lemniscate(Trajectory):
    """x = 10 - 10 cos(2 pi t/23), y = 5 sin(4 pi t/23), z = 3, psi = 0."""

    name = 'lemniscate'
    doc = 'Table 3 lemniscate: 20 m x 10 m figure eight at 3 m, period 23 s'
    rate = 2.0 * math.pi / 23.0

    def sample(self, t):
        m, w = ops_of(t), self.rate
        c1, s1 = m.cos(w * t), m.sin(w * t)
        c2, s2 = m.cos(2.0 * w * t), m.sin(2.0 * w * t)
        zero = 0.0 * t
        return Reference((10.0 - 10.0 * c1, 5.0 * s2, zero + 3.0),
                         (10.0 * w * s1, 10.0 * w * c2, zero),
                         (10.0 * w * w * c1, -20.0 * w * w * s2, zero),
                         zero, zero, zero)


class Hover(Trajectory):
    """A fixed point with a fixed yaw."""

    name = 'hover'
    doc = 'a fixed point (trajectory.hover_*)'

    def __init__(self, x=0.0, y=0.0, z=1.0, yaw=0.0):
        self.point, self.yaw = (x, y, z), yaw

    def sample(self, t):
        zero = 0.0 * t
        return Reference(tuple(zero + p for p in self.point), (zero,) * 3, (zero,) * 3,
                         zero + self.yaw, zero, zero)


TRAJECTORIES_GROUP = 'quad_smc_nn.trajectories'
OWN = {cls.name: cls for cls in (Circle, Spiral, Lemniscate, Hover)}
PROBE_TIMES = (0.0, 1.0, 10.0)  # s: where a registered trajectory must give a finite reference


def contract_check(name: str, cls) -> Optional[str]:
    """Return what breaks the trajectory contract in a registry entry, or None."""
    if not (isinstance(cls, type) and issubclass(cls, Trajectory)):
        return f'its object {cls!r} is not a Trajectory subclass'
    if not (isinstance(cls.name, str) and cls.name):
        return 'its class sets no name'
    if cls.name != name:
        return f'its name is {cls.name!r}, not {name!r} as its entry point says'
    try:
        reference = cls().sample(np.array(PROBE_TIMES))
    except Exception as error:  # noqa: B902 - any failure of a plugin's code is its own
        return f'built with no arguments and sampled, it raised {first_line(error)}'
    if not isinstance(reference, Reference):
        return f'sample(t) returned a {type(reference).__name__}, not a Reference'
    values = [*reference.position, *reference.velocity, *reference.acceleration,
              *reference[3:]]
    shapes = {np.shape(v) for v in values}
    if len(values) != 12 or shapes != {(len(PROBE_TIMES),)}:
        return 'sample(t) of an array of times did not give three 3-vectors and three yaw ' \
            'values, each an array of those times'
    if not np.isfinite(np.asarray(values, dtype=float)).all():
        return f'sample(t) is not finite at t = {", ".join(map(str, PROBE_TIMES))} s'
    return None


TRAJECTORIES: Dict[str, Type[Trajectory]]
TRAJECTORIES, PLUGIN_PROBLEMS = load_plugins(TRAJECTORIES_GROUP, contract_check, OWN,
                                             what='trajectory')


class Shifted(Trajectory):
    """A trajectory read at t + offset."""

    def __init__(self, inner: Trajectory, offset: float):
        self.inner, self.offset, self.name = inner, offset, inner.name

    def sample(self, t):
        return self.inner.sample(t + self.offset)


class Blended(Trajectory):
    """
    A smooth take-off: from a rest point into ``inner`` over ``duration`` seconds.

    r = p0 + sigma(t/T) (q(t) - p0) with the quintic smoothstep sigma = 10 u^3 - 15 u^4
    + 6 u^5 (zero slope and curvature at both ends), its exact first and second
    derivatives, and likewise the yaw from 0; from t = T on, r is ``inner``.
    """

    def __init__(self, inner: Trajectory, duration: float, start=(0.0, 0.0, 0.0)):
        self.inner, self.duration, self.start, self.name = inner, duration, start, inner.name

    def sample(self, t):
        ops, big_t = ops_of(t), self.duration
        u = ops.clip(t / big_t, 0.0, 1.0)
        sig = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
        d1 = 30.0 * u * u * (1.0 - u) * (1.0 - u) / big_t
        d2 = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (big_t * big_t)
        q = self.inner.sample(t)
        position = tuple(p0 + sig * (a - p0) for p0, a in zip(self.start, q.position))
        velocity = tuple(d1 * (a - p0) + sig * v
                         for p0, a, v in zip(self.start, q.position, q.velocity))
        acceleration = tuple(d2 * (a - p0) + 2.0 * d1 * v + sig * acc for p0, a, v, acc in zip(
            self.start, q.position, q.velocity, q.acceleration))
        return Reference(position, velocity, acceleration, sig * q.yaw,
                         d1 * q.yaw + sig * q.yaw_rate,
                         d2 * q.yaw + 2.0 * d1 * q.yaw_rate + sig * q.yaw_acceleration)


def make_trajectory(params) -> Trajectory:
    """Build the trajectory that ``params`` select."""
    if params.kind == 'hover':
        trajectory = Hover(params.hover_x, params.hover_y, params.hover_z, params.hover_yaw)
    else:
        trajectory = TRAJECTORIES[params.kind]()
    if params.time_offset:
        trajectory = Shifted(trajectory, params.time_offset)
    if params.takeoff_blend:
        trajectory = Blended(trajectory, params.takeoff_blend)
    return trajectory
