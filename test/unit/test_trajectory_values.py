"""
Table 3's references at chosen times against closed-form derivatives written by hand.

Each expected value is SPEC 7's formula and its first and second time
derivatives, differentiated by hand below (position, velocity, acceleration,
yaw, yaw rate, yaw acceleration). Tolerance: relative 1e-12 (the same
trigonometric values; only the order of the products differs), exact for zeros.
"""

import math

import numpy as np
import pytest
from quad_smc_nn.core.params import TrajectoryParams
from quad_smc_nn.core.trajectories import (Circle, Hover, Lemniscate, make_trajectory, Shifted,
                                           Spiral)

REL = 1e-12
TIMES = (0.0, 7.3, 41.9)
PI = math.pi


def circle(t):
    """Return the circle: xd = 0.5 cos(pi t/20), yd = 0.5 sin, zd = 3 - 2 cos, psid = sin."""
    w = PI / 20.0
    return {
        'position': (0.5 * math.cos(w * t), 0.5 * math.sin(w * t), 3.0 - 2.0 * math.cos(w * t)),
        'velocity': (-0.5 * w * math.sin(w * t), 0.5 * w * math.cos(w * t),
                     2.0 * w * math.sin(w * t)),
        'acceleration': (-0.5 * w ** 2 * math.cos(w * t), -0.5 * w ** 2 * math.sin(w * t),
                         2.0 * w ** 2 * math.cos(w * t)),
        'yaw': math.sin(w * t), 'yaw_rate': w * math.cos(w * t),
        'yaw_acceleration': -w ** 2 * math.sin(w * t),
    }


def spiral(t):
    """Return the spiral: xd = sin(0.1 t), yd = cos(0.1 t), zd = 1 + t/10, psid = 0."""
    return {
        'position': (math.sin(0.1 * t), math.cos(0.1 * t), 1.0 + t / 10.0),
        'velocity': (0.1 * math.cos(0.1 * t), -0.1 * math.sin(0.1 * t), 0.1),
        'acceleration': (-0.01 * math.sin(0.1 * t), -0.01 * math.cos(0.1 * t), 0.0),
        'yaw': 0.0, 'yaw_rate': 0.0, 'yaw_acceleration': 0.0,
    }


def lemniscate(t):
    """Return the lemniscate: xd = 10 - 10 cos(2 pi t/23), yd = 5 sin(4 pi t/23), zd = 3."""
    w1, w2 = 2.0 * PI / 23.0, 4.0 * PI / 23.0
    return {
        'position': (10.0 - 10.0 * math.cos(w1 * t), 5.0 * math.sin(w2 * t), 3.0),
        'velocity': (10.0 * w1 * math.sin(w1 * t), 5.0 * w2 * math.cos(w2 * t), 0.0),
        'acceleration': (10.0 * w1 ** 2 * math.cos(w1 * t), -5.0 * w2 ** 2 * math.sin(w2 * t),
                         0.0),
        'yaw': 0.0, 'yaw_rate': 0.0, 'yaw_acceleration': 0.0,
    }


def hover(x, y, z, yaw):
    """Return a fixed point: every derivative zero."""
    return {'position': (x, y, z), 'velocity': (0.0, 0.0, 0.0),
            'acceleration': (0.0, 0.0, 0.0), 'yaw': yaw, 'yaw_rate': 0.0,
            'yaw_acceleration': 0.0}


FIELDS = ('position', 'velocity', 'acceleration', 'yaw', 'yaw_rate', 'yaw_acceleration')
CASES = {'circle': (Circle, circle), 'spiral': (Spiral, spiral),
         'lemniscate': (Lemniscate, lemniscate)}


def assert_reference(ref, want, where):
    """Assert every field of a Reference against the hand values."""
    for name in FIELDS:
        got, exp = getattr(ref, name), want[name]
        got, exp = (tuple(got), exp) if isinstance(exp, tuple) else ((got,), (exp,))
        assert len(got) == len(exp), (where, name)
        for i, (g, e) in enumerate(zip(got, exp)):
            assert math.isclose(g, e, rel_tol=REL, abs_tol=0.0), (
                f'{where} {name}[{i}]: got {g!r}, by hand {e!r}')


@pytest.mark.parametrize('name', sorted(CASES))
@pytest.mark.parametrize('t', TIMES)
def test_table3_values(name, t):
    cls, hand = CASES[name]
    assert_reference(cls().sample(t), hand(t), f'{name} t={t}')


@pytest.mark.parametrize('t', TIMES)
def test_hover_values(t):
    assert_reference(Hover(1.5, -2.0, 4.0, 0.3).sample(t), hover(1.5, -2.0, 4.0, 0.3),
                     f'hover t={t}')


def test_hover_default_is_one_metre_up():
    assert_reference(Hover().sample(3.0), hover(0.0, 0.0, 1.0, 0.0), 'hover()')


@pytest.mark.parametrize('name', sorted(CASES))
@pytest.mark.parametrize('t', TIMES)
def test_shifted_reads_at_t_plus_offset(name, t):
    cls, hand = CASES[name]
    offset = 12.5
    assert_reference(Shifted(cls(), offset).sample(t), hand(t + offset),
                     f'{name} shifted t={t}')
    built = make_trajectory(TrajectoryParams(kind=name, time_offset=offset))
    assert_reference(built.sample(t), hand(t + offset), f'{name} make_trajectory t={t}')


def test_make_trajectory_hover_point_with_offset():
    params = TrajectoryParams(kind='hover', hover_x=0.5, hover_y=-1.0, hover_z=2.0,
                              hover_yaw=-0.4, time_offset=3.0)
    assert_reference(make_trajectory(params).sample(1.0), hover(0.5, -1.0, 2.0, -0.4),
                     'hover from params')


@pytest.mark.parametrize('name', sorted(CASES))
def test_array_times_give_the_same_values(name):
    cls, hand = CASES[name]
    ref = cls().sample(np.array(TIMES))
    for k, t in enumerate(TIMES):
        want = hand(t)
        for field in FIELDS:
            got = getattr(ref, field)
            got = tuple(np.broadcast_to(g, len(TIMES))[k] for g in got) if isinstance(
                want[field], tuple) else np.broadcast_to(got, len(TIMES))[k]
            exp = want[field]
            assert np.allclose(got, exp, rtol=REL, atol=0.0), (name, t, field)


def test_extrapolation_is_exact_at_constant_acceleration_and_close_on_the_paths():
    import numpy as np
    from quad_smc_nn.core.trajectories import extrapolate, Reference
    ref = Reference((1.0, -2.0, 3.0), (0.5, 0.25, -1.0), (0.2, -0.4, 0.1), 0.3, 0.05, -0.02)
    moved = extrapolate(ref, 0.5)
    for p, v, a, got in zip(ref.position, ref.velocity, ref.acceleration, moved.position):
        assert got == pytest.approx(p + v * 0.5 + a * 0.125, abs=1e-15)
    assert moved.velocity == pytest.approx((0.6, 0.05, -0.95), abs=1e-15)
    assert moved.yaw == pytest.approx(0.3 + 0.025 - 0.0025, abs=1e-15)
    assert extrapolate(ref, 0.0) == ref
    for kind in ('circle', 'spiral', 'lemniscate'):
        trajectory = make_trajectory(TrajectoryParams(kind=kind))
        for t in np.linspace(0.0, 40.0, 41):
            for dt in (0.004, 0.04, 0.1):
                guess = extrapolate(trajectory.sample(t), dt).position
                true = trajectory.sample(t + dt).position
                # |jerk| dt^3 / 6 with these paths' jerk (a few m/s^3 at most)
                assert np.linalg.norm(np.subtract(guess, true)) < 2.0 * dt ** 3 + 1e-12
