"""
Offline flights in short: batches of mixed worlds, log keys, first sample, limits, divergence.

Written for the mutation run (docs/mutation.md) but ordinary fast tests: every
flight here lasts a fraction of a second, the long closed-loop flights live in
test_offline.py. A batch must give, world by world, the logs of flying each
scenario alone (SPEC 11's batched core, docs/model.md).
"""

import math

import numpy as np
import pytest
from quad_smc_nn.core import offline
from quad_smc_nn.core.offline import FlightDiverged, fly, fly_batch, LOG_KEYS
from quad_smc_nn.core.params import ControllerFailed, ParameterError
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.core.trajectories import Circle

PERIOD = 1.0 / 250.0


def short(duration=0.1, name='flight', **sections):
    """Return a scenario of ``duration`` seconds with some sections overridden."""
    return Scenario().with_(name=name, sim={'duration': duration}, **sections)


MIXED = [
    short(controller={'kind': 'smc'}, trajectory={'kind': 'circle'},
          disturbance={'gain_a': 0.8, 'gain_b': 0.8, 'seed': 1}),
    short(controller={'kind': 'pid'}, trajectory={'kind': 'lemniscate'},
          vehicle={'mass': 1.7}, disturbance={'noise_angle': 0.002, 'seed': 2}),
    short(controller={'kind': 'smc_nn'}, trajectory={'kind': 'spiral'},
          disturbance={'gust_std': 0.3, 'mass_mismatch': 0.1, 'seed': 3}),
    short(controller={'kind': 'pid'}, pid={'position_kp': 6.0},
          trajectory={'kind': 'hover', 'hover_z': 0.5, 'hover_yaw': 0.3}),
    short(controller={'kind': 'smc_nn'}, smc={'adaptation': 'continuous'},
          trajectory={'kind': 'circle', 'time_offset': 5.0}, vehicle={'ixx': 0.014}),
]


def assert_same_logs(got, want):
    """Assert two logs have the same keys, shapes and (to rounding) values."""
    assert got.keys() == want.keys()
    for key in want:
        assert got[key].shape == want[key].shape, key
        assert np.allclose(got[key], want[key], rtol=1e-9, atol=1e-9), key


def test_a_mixed_batch_gives_the_logs_of_its_worlds_flown_alone():
    logs = fly_batch(MIXED)
    assert len(logs) == len(MIXED)
    for scenario, log in zip(MIXED, logs):
        alone = fly(scenario)
        assert_same_logs(log, alone)
        keys = set(LOG_KEYS) | {'final_state'}
        if scenario.controller.kind == 'pid':
            keys.remove('gains')  # PID has no adaptive gains
        if scenario.controller.kind != 'ismc_adaptive':
            keys.remove('adaptive')  # only ISMC-A has adaptive states beyond eps and w
        assert set(alone) == keys


def test_a_batch_and_a_flight_log_only_the_keys_asked_for():
    keys = ('t', 'position', 'gains', 'rotor_speeds')
    for log in fly_batch(MIXED[:2], keys=keys) + [fly(MIXED[0], keys=keys),
                                                  fly(MIXED[1], keys=keys)]:
        wanted = set(keys) | {'final_state'}
        assert set(log) in (wanted, wanted - {'gains'})
        assert log['t'].shape == (25,) and log['position'].shape == (25, 3)
    assert 'gains' not in fly(MIXED[1], keys=keys)  # PID has no adaptive gains
    assert fly_batch([]) == []


def test_the_controller_sees_the_logged_reference_from_the_first_sample():
    log = fly(short(duration=PERIOD, trajectory={'kind': 'circle'}))
    # At t = 0 the vehicle rests at the origin; Table 3's circle starts at (0.5, 0, 1)
    # with yaw 0 and yaw rate pi/20.
    assert np.array_equal(log['t'], [0.0])
    ref = Circle().sample(0.0)
    assert log['position_ref'][0] == pytest.approx(ref.position, rel=1e-15)
    assert log['velocity_ref'][0] == pytest.approx(ref.velocity, rel=1e-15)
    e_z, e_phi, e_theta, e_psi, e_x, e_y = log['errors'][0]
    assert (e_z, e_psi, e_x, e_y) == pytest.approx((1.0, 0.0, 0.5, 0.0), abs=1e-15)
    s_psi = log['surfaces'][0][3]  # s = e' + w e with e = 0
    assert s_psi == pytest.approx(math.pi / 20.0, rel=1e-12)
    assert log['yaw_ref'][0] == 0.0 and log['state'][0].tolist() == [0.0] * 12


def test_the_controller_sees_the_hover_yaw():
    log = fly(short(duration=2 * PERIOD, trajectory={'kind': 'hover', 'hover_yaw': 0.5}))
    assert log['errors'][0][3] == pytest.approx(0.5, rel=1e-15)
    assert np.all(log['yaw_ref'] == 0.5)


def test_the_final_state_is_the_state_one_period_after_the_last_sample():
    shorter, longer = fly(short(duration=0.02)), fly(short(duration=0.024))
    assert shorter['t'].size == 5 and longer['t'].size == 6
    assert shorter['final_state'].dtype == float
    assert np.array_equal(shorter['final_state'], longer['state'][-1])


def test_one_control_period_is_the_shortest_flight():
    log = fly(short(duration=PERIOD))
    assert log['t'].shape == (1,) and log['state'].shape == (1, 12)
    with pytest.raises(ParameterError, match=r'^sim\.duration: 0\.001 s holds no control '
                                             r'sample: an offline flight needs at least one '
                                             r'control period$'):
        fly(short(duration=0.001))


def test_a_batch_must_share_its_sim_parameters():
    with pytest.raises(ValueError, match=r'^a batch must share its sim parameters \(rates, '
                                         r'duration, ground\)$'):
        fly_batch([short(duration=0.1), short(duration=0.2)])


# --- Divergence ----------------------------------------------------------------------------

# SPEC 4's roll drag a2 x2^2 = -(Kfax/Ix) p^2 pushes a negative roll rate further down;
# with Kfax at the top of its range the vehicle spins up and its state overflows.
@pytest.mark.parametrize('vehicle', [{'kfax': 1.0}, {'kfax': 1.0, 'kfay': 1.0}],
                         ids=['in the physics', 'in the controller'])
def test_a_diverging_flight_is_a_one_line_error_naming_the_scenario(vehicle):
    scenario = short(duration=1.0, name='spinner', vehicle=vehicle)
    with pytest.raises(FlightDiverged) as err:
        fly(scenario)
    message = str(err.value)
    assert message.startswith('spinner: the flight diverged') and '\n' not in message
    assert 0.0 < float(message.split('t = ')[1].split(' s')[0]) < 1.0


def test_a_controller_bug_on_a_finite_state_is_not_called_a_divergence(monkeypatch):
    class Broken:
        def __init__(self, *args):
            pass

        def gains(self):
            return ()

        def compute(self, x, ref):
            raise ValueError('a bug, not a divergence')

    monkeypatch.setattr(offline, 'make_controller', Broken)
    with pytest.raises(ControllerFailed) as failed:  # a failure of the controller, said so
        fly(short())
    assert str(failed.value) == ("controller 'smc_nn' (package quad-smc-nn) raised at t = "
                                 '0.000 s: ValueError: a bug, not a divergence')
