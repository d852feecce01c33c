"""The trajectory contract, walked for every registered trajectory (RotorPy's pattern)."""

import math

import numpy as np
import pytest
from quad_smc_nn.core.params import ParameterError, TrajectoryParams
from quad_smc_nn.core.trajectories import Hover, make_trajectory, TRAJECTORIES

TIMES = np.linspace(0.0, 60.0, 241)
H = 1e-4


def flat(ref):
    """Return a reference as (position, velocity, acceleration) 4-vectors (x, y, z, yaw)."""
    return (np.array([*ref.position, ref.yaw], dtype=float),
            np.array([*ref.velocity, ref.yaw_rate], dtype=float),
            np.array([*ref.acceleration, ref.yaw_acceleration], dtype=float))


def every_trajectory():
    return [TRAJECTORIES[name]() for name in sorted(TRAJECTORIES)]


@pytest.mark.parametrize('trajectory', every_trajectory(), ids=sorted(TRAJECTORIES))
def test_derivatives_match_finite_differences(trajectory):
    for t in TIMES:
        p, v, a = flat(trajectory.sample(t))
        p_plus, v_plus, _ = flat(trajectory.sample(t + H))
        p_minus, v_minus, _ = flat(trajectory.sample(t - H))
        assert np.allclose((p_plus - p_minus) / (2 * H), v, atol=1e-6), t
        assert np.allclose((v_plus - v_minus) / (2 * H), a, atol=1e-6), t
        assert np.all(np.isfinite(p)) and np.all(np.isfinite(a))


@pytest.mark.parametrize('trajectory', every_trajectory(), ids=sorted(TRAJECTORIES))
def test_array_times_give_the_scalar_samples(trajectory):
    batch = flat(trajectory.sample(TIMES))
    for i, t in enumerate(TIMES[::20]):
        single = flat(trajectory.sample(float(t)))
        for b, s in zip(batch, single):
            assert np.allclose(b[:, i * 20], s, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize('name, start', [
    ('circle', (0.5, 0.0, 1.0, 0.0)),
    ('spiral', (0.0, 1.0, 1.0, 0.0)),
    ('lemniscate', (0.0, 0.0, 3.0, 0.0)),
])
def test_table_3_start_points(name, start):
    p, _, _ = flat(TRAJECTORIES[name]().sample(0.0))
    assert p == pytest.approx(start)


@pytest.mark.parametrize('name, period', [('circle', 40.0), ('lemniscate', 23.0)])
def test_periodic_references_repeat(name, period):
    tr = TRAJECTORIES[name]()
    for t in (0.0, 3.3, 11.1):
        assert flat(tr.sample(t))[0] == pytest.approx(flat(tr.sample(t + period))[0])


def test_spiral_climbs_ten_centimetres_a_second():
    tr = TRAJECTORIES['spiral']()
    assert tr.sample(30.0).position[2] - tr.sample(20.0).position[2] == pytest.approx(1.0)


def test_hover_is_a_fixed_point_from_parameters():
    tr = make_trajectory(TrajectoryParams(kind='hover', hover_x=1.0, hover_y=2.0, hover_z=3.0,
                                          hover_yaw=0.5))
    assert isinstance(tr, Hover)
    p, v, a = flat(tr.sample(17.0))
    assert p == pytest.approx((1.0, 2.0, 3.0, 0.5))
    assert not v.any() and not a.any()


def test_time_offset_shifts_the_reference():
    shifted = make_trajectory(TrajectoryParams(kind='circle', time_offset=5.0))
    plain = make_trajectory(TrajectoryParams(kind='circle'))
    assert flat(shifted.sample(1.0))[0] == pytest.approx(flat(plain.sample(6.0))[0])


def test_unknown_trajectory_is_a_one_line_error():
    with pytest.raises(ParameterError) as err:
        TrajectoryParams(kind='square')
    assert 'trajectory.kind' in str(err.value) and '\n' not in str(err.value)


def test_circle_yaw_is_the_papers():
    tr = TRAJECTORIES['circle']()
    assert tr.sample(10.0).yaw == pytest.approx(math.sin(math.pi / 2))
