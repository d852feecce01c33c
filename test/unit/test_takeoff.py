"""Take-off options (issue 16): start on the path, a smooth blend, and the paper's default."""

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from quad_smc_nn.analysis import beyond
from quad_smc_nn.core.offline import fly
from quad_smc_nn.core.params import DisturbanceParams, SimParams, TrajectoryParams, VehicleParams
from quad_smc_nn.core.plant import Quadrotor
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.core.trajectories import Lemniscate, make_trajectory

BLEND = 4.0


@settings(max_examples=100, deadline=None)
@given(t=st.floats(0.01, BLEND - 0.01), kind=st.sampled_from(['circle', 'spiral', 'lemniscate']))
def test_blend_derivatives_are_exact(t, kind):
    traj = make_trajectory(TrajectoryParams(kind=kind, takeoff_blend=BLEND))
    h = 1e-5
    lo, mid, hi = traj.sample(t - h), traj.sample(t), traj.sample(t + h)
    for i in range(3):
        assert mid.velocity[i] == pytest.approx((hi.position[i] - lo.position[i]) / (2 * h),
                                                abs=1e-6)
        assert mid.acceleration[i] == pytest.approx(
            (hi.velocity[i] - lo.velocity[i]) / (2 * h), abs=1e-5)
    assert mid.yaw_rate == pytest.approx((hi.yaw - lo.yaw) / (2 * h), abs=1e-6)
    assert mid.yaw_acceleration == pytest.approx((hi.yaw_rate - lo.yaw_rate) / (2 * h), abs=1e-5)


def test_blend_starts_at_rest_at_the_origin_and_ends_on_the_reference():
    traj = make_trajectory(TrajectoryParams(kind='lemniscate', takeoff_blend=BLEND))
    start = traj.sample(0.0)
    assert start.position == (0.0, 0.0, 0.0) and start.velocity == (0.0, 0.0, 0.0)
    assert start.acceleration == (0.0, 0.0, 0.0)
    for t in (BLEND, BLEND + 3.3, 40.0):
        assert traj.sample(t) == Lemniscate().sample(t)


def test_on_path_start_hovers_at_the_reference():
    vehicle, sim = VehicleParams(), SimParams(start='on_path')
    ref = make_trajectory(TrajectoryParams(kind='spiral')).sample(0.0)
    plant = Quadrotor(vehicle, sim, DisturbanceParams())
    plant.start_on(ref)
    assert (plant.state[6], plant.state[8], plant.state[10]) == ref.position
    assert (plant.state[7], plant.state[9], plant.state[11]) == ref.velocity
    assert plant.inputs[0] == pytest.approx(vehicle.mass * vehicle.gravity, rel=1e-12)
    z0, vz0 = plant.state[10], plant.state[11]
    plant.step(100)  # 0.1 s: hovering, it drifts only by the reference's velocity
    assert plant.state[10] == pytest.approx(z0 + 0.1 * vz0, abs=1e-4)


@pytest.mark.parametrize('option', [{'sim': {'start': 'on_path'}},
                                    {'trajectory': {'takeoff_blend': 5.0}}])
@pytest.mark.parametrize('kind', ['smc_nn', 'ismc_adaptive'])
def test_take_off_options_need_no_clipping(option, kind):
    """Unlike the paper's take-off (U1 demand ~10x the cap), no rotor clips and tilt stays low."""
    scenario = Scenario().with_(sim={'duration': 12.0, **option.get('sim', {})},
                                trajectory={'kind': 'lemniscate', **option.get('trajectory', {})},
                                controller={'kind': kind})
    log = fly(scenario)
    top = scenario.vehicle.rotor_speed_max
    assert not beyond.saturated_samples(log, top)[1:].any()
    assert log['demand'][:, 0].max() < 4 * scenario.vehicle.thrust_coefficient * top ** 2
    assert beyond.tilt_degrees(log['state']).max() < scenario.controller.tilt_limit
    paper = fly(scenario.with_(sim={'start': 'ground'}, trajectory={'takeoff_blend': 0.0}))
    assert beyond.saturated_samples(paper, top).sum() > 0.2 * scenario.sim.control_rate


def test_the_paper_stays_the_default():
    s = Scenario()
    assert (s.sim.start, s.trajectory.takeoff_blend, s.controller.mixer) == ('ground', 0.0, 'clip')
    log = fly(s.with_(sim={'duration': 0.1}), keys=('t', 'state'))
    assert np.all(log['state'][0] == 0.0)  # at rest on the ground
