"""
Tests of the quad_lee_se3 plugin: the contract kit, the waypoint path, offline flights.

Offline but for the last test, which flies the real graph (quad_bringup run: its nodes
over DDS kept on this machine) through the kit. Run from the repository root with this
package installed (README.md): ``.venv/bin/python -m pytest examples/quad_lee_se3/tests``.
"""

import math
import random

import numpy as np
import pytest
from quad_lee_se3.controller import ENTRY, LeeParams, LeeSE3
from quad_lee_se3.waypoints import POINTS, TIMES, Waypoints, YAWS
from quad_smc_nn.analysis.flight_metrics import flight_metrics, SUCCESS_BOUND, TRANSIENT
from quad_smc_nn.core import trajectories as registry
from quad_smc_nn.core.cascade import Registered
from quad_smc_nn.core.controllers import controller_params, CONTROLLERS, make_controller
from quad_smc_nn.core.offline import fly
from quad_smc_nn.core.params import DisturbanceParams, SimParams, VehicleParams
from quad_smc_nn.core.plant import Quadrotor
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.testing import (check_controller, check_graph_flight, check_trajectory, CHECKS,
                                 ContractError)

PAPER = ('circle', 'spiral', 'lemniscate')
GAINS = (0.0, 0.8)  # the paper's disturbance A = B = C = D, off and on
# The 3D RMSE after the transient stays within this (measured: at most 4e-3 m, the
# lemniscate; SMC-NN 1.7e-2 m there): comparable with the built-in controllers.
RMSE_BOUND = 0.02


def _fields(ref):
    """Return the twelve fields of a Reference, flat."""
    return [*ref.position, *ref.velocity, *ref.acceleration, ref.yaw, ref.yaw_rate,
            ref.yaw_acceleration]


def test_contract_kit_passes_every_check():
    """The contract kit passes on lee_se3, with its batched form."""
    assert check_controller('lee_se3') == list(CHECKS)


def test_registered_by_its_entry_points():
    """Both entry points are found: the controller and its group, and the trajectory."""
    assert CONTROLLERS['lee_se3'] is ENTRY
    assert ENTRY.cls is LeeSE3 and ENTRY.group is LeeParams and LeeParams.GROUP == 'lee_se3'
    assert LeeSE3.BATCHED
    assert 'waypoints' not in registry.PLUGIN_PROBLEMS, registry.PLUGIN_PROBLEMS['waypoints']
    assert registry.TRAJECTORIES['waypoints'] is Waypoints


def test_group_fields_have_units_and_ranges():
    """Every gain has a unit, a range holding its default, and a meaning."""
    for name, default, unit, low, high, _, doc in LeeParams.describe():
        assert unit and doc and low is not None and high is not None, name
        assert low <= default <= high, name


def test_waypoints_passes_the_trajectory_kit():
    """Registered, built with no arguments, exact derivatives, floats as arrays (the kit)."""
    assert check_trajectory('waypoints') == ['contract', 'derivatives', 'scalar']


def test_waypoints_arrays_of_any_shape_equal_floats():
    """An array of times, of any shape, gives element by element the floats of each time."""
    path = Waypoints()
    t = np.array([-1.0, 0.0, 3.0, 4.2, 8.0, 12.5, 17.9, 23.0, 27.99, 28.0, 60.0])
    batch = _fields(path.sample(t))
    for i, time in enumerate(t):
        one = _fields(path.sample(float(time)))
        assert all(type(v) is float for v in one)
        assert [float(v[i]) for v in batch] == one
    grid = t.reshape(1, -1).repeat(2, axis=0)
    assert all(np.shape(v) == grid.shape for v in _fields(path.sample(grid)))


def test_waypoints_pass_their_points_and_hold_the_ends():
    """The path passes each waypoint at its time; it holds the first before, the last after."""
    path = Waypoints()
    for point, yaw, time in zip(POINTS, YAWS, TIMES):
        ref = path.sample(time)
        assert np.allclose(ref.position, point, atol=1e-12) and math.isclose(
            ref.yaw, yaw, abs_tol=1e-12)
    for time, point in ((0.0, POINTS[0]), (TIMES[0], POINTS[0]), (100.0, POINTS[-1])):
        ref = path.sample(time)
        assert ref.position == point
        assert _fields(ref)[3:9] == [0.0] * 6 and ref.yaw_rate == ref.yaw_acceleration == 0.0
    assert Waypoints.name == 'waypoints' and Waypoints.doc


def test_paper_trajectories_fly_with_success():
    """lee_se3 flies the paper's three trajectories, undisturbed and at A..D = 0.8."""
    scenarios = [Scenario().with_(name=f'{trajectory}-{gain}', controller={'kind': 'lee_se3'},
                                  trajectory={'kind': trajectory},
                                  disturbance={f'gain_{k}': gain for k in 'abcd'})
                 for trajectory in PAPER for gain in GAINS]
    for scenario in scenarios:  # (one by one in floats: faster than a batch of six)
        metrics = flight_metrics(fly(scenario), scenario)
        assert metrics['success'], (scenario.name, metrics)
        assert metrics['rmse_3d'] < RMSE_BOUND, (scenario.name, metrics)


@pytest.mark.parametrize('kind', ['lee_se3', 'smc_nn'])
def test_waypoints_flyable(kind):
    """The waypoint path is flown with success by lee_se3 and the paper's SMC-NN."""
    vehicle, sim = VehicleParams(), SimParams(duration=40.0)
    plant = Quadrotor(vehicle, sim, DisturbanceParams())
    params, tuning = controller_params(kind)
    controller = make_controller(vehicle, params, tuning, sim.control_period)
    path = Waypoints()
    worst = 0.0
    for k in range(int(round(sim.duration * sim.control_rate))):
        plant.command(controller.compute(plant.measure(), path.sample(k * sim.control_period)))
        plant.step(sim.steps_per_control)
        t, x = plant.time, plant.state
        if t >= TRANSIENT:
            worst = max(worst, math.dist((x[6], x[8], x[10]), path.sample(t).position))
    assert worst < SUCCESS_BOUND


def test_the_graph_flies_it_as_the_offline_core_does():
    """Lockstep through the real graph, along its own waypoints: the offline flight (kit)."""
    assert check_graph_flight('lee_se3', 'waypoints', duration=4.0) <= 1e-6


class _Noisy(LeeSE3):
    """Broken: a rotor speed jitters by a random part per million (not deterministic)."""

    def compute(self, x, ref):
        speeds = super().compute(x, ref)
        return (speeds[0] * (1.0 - 1e-6 * random.random()),) + tuple(speeds[1:])


class _Sticky(LeeSE3):
    """Broken: it keeps an integral of the z error that reset() forgets to clear."""

    def reset(self):
        super().reset()
        self.memory = getattr(self, 'memory', 0.0)

    def compute(self, x, ref):
        self.memory = self.memory + 1e-3 * (ref.position[2] - x[10])
        speeds = super().compute(x, ref)
        return (self.ops.clip(speeds[0] - self.memory, 0.0, 1e9),) + tuple(speeds[1:])


class _ScalarOnly(LeeSE3):
    """Broken: says it has the batched form but scales world 0's thrust into every world."""

    def compute(self, x, ref):
        speeds = super().compute(x, ref)
        if not self.batched:
            return speeds
        return tuple(s * (1.0 + 0.0 * s) + 1e-3 * (s - s[0]) for s in speeds)


@pytest.mark.parametrize('cls, check, words', [
    (_Noisy, 'determinism', 'the same flight twice gave other commands'),
    (_Sticky, 'reset', 'after reset() its commands differ'),
    (_ScalarOnly, 'batched', 'its batched form differs from world 1')])
def test_the_kit_fails_a_broken_copy_on_what_it_breaks(cls, check, words):
    """A deliberately broken copy of lee_se3 flies, and fails the kit's check of its flaw."""
    entry = Registered(cls, 'broken Lee', 'a broken copy')
    assert check_controller(entry, checks=['group', 'commands', 'hover'])
    with pytest.raises(ContractError) as failure:
        check_controller(entry, checks=[check])
    message = str(failure.value)
    assert '\n' not in message and message.startswith('broken Lee: ') and words in message
