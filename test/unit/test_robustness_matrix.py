"""The robustness matrix without processes: its size, its conditions, its seeds."""

import math

import pytest
from quad_smc_nn.analysis import robustness as rb


def test_default_matrix_has_at_least_a_thousand_flights():
    flights = rb.matrix()
    assert len(flights) >= 1000
    names = [f.scenario.name for f in flights]
    assert len(set(names)) == len(names)
    assert {f.controller for f in flights} == set(rb.CONTROLLERS)
    assert {f.trajectory for f in flights} == set(rb.TRAJECTORIES)
    magnitudes = {f.condition.kind: [] for f in flights}
    for f in flights:
        magnitudes[f.condition.kind].append(f.condition.magnitude)
    assert max(abs(m) for m in magnitudes['mass mismatch']) == pytest.approx(0.3)
    assert max(magnitudes['paper A..D']) == 5.0


@pytest.mark.parametrize('kind, magnitude, section, check', [
    ('paper A..D', 2.0, 'disturbance', lambda d: d.gain_a == d.gain_d == 2.0),
    ('constant wind', 3.0, 'disturbance', lambda d: math.hypot(d.wind_x, d.wind_y) == (
        pytest.approx(3.0))),
    ('gusts', 1.0, 'disturbance', lambda d: d.gust_std == 1.0),
    ('payload step', 0.5, 'disturbance', lambda d: d.payload_mass == 0.5),
    ('mass mismatch', -0.3, 'disturbance', lambda d: d.mass_mismatch == -0.3),
    ('inertia mismatch', 0.3, 'disturbance', lambda d: d.inertia_mismatch == 0.3),
    ('motor lag', 0.05, 'sim', lambda s: s.motor_time_constant == 0.05),
    ('sensor noise', 2.0, 'disturbance', lambda d: d.noise_position == pytest.approx(0.02)),
])
def test_each_condition_sets_its_disturbance(kind, magnitude, section, check):
    scenario = rb.apply_condition(rb.Scenario(), rb.Condition(kind, magnitude, ''), 3, 20.0)
    assert check(getattr(scenario, section))
    assert scenario.disturbance.seed == 3 and scenario.sim.duration == 20.0


def test_wind_direction_is_seeded():
    def wind(seed):
        d = rb.apply_condition(rb.Scenario(), rb.Condition('constant wind', 1.0, 'N'), seed,
                               10.0).disturbance
        return (d.wind_x, d.wind_y)
    assert wind(1) == wind(1) and wind(1) != wind(2)
