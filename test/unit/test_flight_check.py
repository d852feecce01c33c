"""The flight check (quad_smc_nn.core.flight_check): a fall or a lost vehicle, one line."""

import numpy as np
import pytest
from quad_smc_nn.core.flight_check import verdict
from quad_smc_nn.core.params import CheckParams

T = np.arange(0.0, 20.0, 0.004)
CHECK = CheckParams()


def flight(z, offset=0.0):
    position = np.stack([np.zeros_like(T), np.zeros_like(T), z], axis=1)
    reference = position + np.array([offset, 0.0, 0.0])
    return T, position, reference


def test_a_flight_is_a_flight():
    z = np.minimum(T, 2.0)  # climbs to 2 m and holds
    assert verdict(*flight(z, offset=0.01), CHECK) is None


def test_a_fall_after_take_off_is_said_with_its_time():
    z = np.where(T < 8.0, np.minimum(T, 2.0), 0.0)
    line = verdict(*flight(z), CHECK)
    assert line == ('the vehicle fell: back on the ground (z < 0.05 m) at t = 8.00 s after '
                    'it had flown')


def test_a_short_touch_down_is_not_a_fall_and_a_vehicle_that_never_flew_did_not_fall():
    z = np.where((T > 8.0) & (T < 8.4), 0.0, np.minimum(T, 2.0))  # 0.4 s < ground_time
    assert verdict(*flight(z), CHECK) is None
    assert verdict(*flight(np.zeros_like(T)), CHECK) is None


def test_a_lost_vehicle_is_said_and_the_take_off_does_not_count():
    z = np.minimum(T, 2.0)
    t, position, reference = flight(z)
    reference[:, 0] += np.where(T < 10.0, 5.0, 0.0)  # far off during the take-off only
    assert verdict(t, position, reference, CHECK) is None
    reference[:, 0] += np.where(T > 12.0, 1.5, 0.0)  # then 1.5 m off from 12 s on
    line = verdict(t, position, reference, CHECK)
    assert line == ('the vehicle was lost: its 3D error stayed above 1 m for 2 s from '
                    't = 12.00 s')


@pytest.mark.parametrize('field, value', [('enabled', False), ('ground_time', 30.0),
                                          ('airborne_height', 5.0)])
def test_the_bounds_are_parameters(field, value):
    z = np.where(T < 8.0, np.minimum(T, 2.0), 0.0)
    assert verdict(*flight(z), CheckParams().updated(**{field: value})) is None
