"""quad_tune's pure parts: the search space, the score, the hold-out rows and the tuned file."""

from dataclasses import fields
import math

from hypothesis import given, settings, strategies as st
import pytest
from quad_smc_nn import scenario_file
from quad_smc_nn.analysis import robustness, tuning
from quad_smc_nn.core.controllers import CONTROLLERS, PidParams, SmcParams, TUNING_GROUPS
from quad_smc_nn.core.params import ParameterError


def _numbers(group):
    return [f for f in fields(group) if isinstance(f.default, (int, float))
            and not isinstance(f.default, bool)]


@pytest.mark.parametrize('group', TUNING_GROUPS, ids=lambda g: g.GROUP)
def test_the_space_searches_every_nonzero_number_around_its_value_within_its_range(group):
    space = tuning.Space.of(group)
    expected = [f.name for f in _numbers(group) if f.default != 0]
    assert [d.name for d in space.dims] == expected and not space.fixed
    for d in space.dims:
        meta = group.__dataclass_fields__[d.name].metadata
        value = group.__dataclass_fields__[d.name].default
        assert d.low == max(meta['min'], value / tuning.SPAN)
        assert d.high == min(meta['max'], value * tuning.SPAN)
        assert d.low <= value <= d.high and d.log


def test_a_range_outside_the_parameters_range_or_empty_is_refused_in_one_line():
    with pytest.raises(ParameterError, match='smc.k1: the range 0:20000 is outside the '
                       r"parameter's range \[0, 10000\]"):
        tuning.Space.of(SmcParams, ranges={'k1': (0.0, 2e4)})
    with pytest.raises(ParameterError, match='smc.k1: the range 5:5 is empty'):
        tuning.Space.of(SmcParams, ranges={'k1': (5.0, 5.0)})
    with pytest.raises(ParameterError, match='pid.position_kp: the range -1:3 is outside'):
        tuning.Space.of(PidParams, ranges={'position_kp': (-1.0, 3.0)})


def test_a_range_narrows_a_field_and_a_zero_field_is_searched_only_with_one():
    space = tuning.Space.of(SmcParams, tune=['k4'], ranges={'k5': (0.0, 3.0)})
    assert space.dims == (tuning.Dim('k4', 0.5, 8.0, True), tuning.Dim('k5', 0.0, 3.0, False))
    base = SmcParams(k4=0.0)
    assert 'k4' not in [d.name for d in tuning.Space.of(SmcParams, base=base).dims]
    with pytest.raises(ParameterError, match='smc.k4 is 0: give its range'):
        tuning.Space.of(SmcParams, tune=['k4'], base=base)


def test_frozen_fields_are_held_validated_and_unknown_or_text_fields_refused():
    space = tuning.Space.of(SmcParams, frozen={'k4': 3.0, 'k5': None},
                            base=SmcParams(k5=2.5))
    assert space.fixed == {'k4': 3.0, 'k5': 2.5}
    assert {'k4', 'k5'}.isdisjoint(d.name for d in space.dims)
    with pytest.raises(ParameterError, match='smc.k4: -1 is below the minimum 0.0'):
        tuning.Space.of(SmcParams, frozen={'k4': -1})
    with pytest.raises(ParameterError, match='smc.kp: not a parameter of the group'):
        tuning.Space.of(SmcParams, tune=['kp'])
    with pytest.raises(ParameterError, match='smc.adaptation: only numbers are searched'):
        tuning.Space.of(SmcParams, tune=['adaptation'])
    with pytest.raises(ParameterError, match='nothing left to search'):
        tuning.Space.of(PidParams, frozen={f.name: None for f in fields(PidParams)})
    with pytest.raises(ParameterError, match='span must be above 1'):
        tuning.Space.of(SmcParams, span=1.0)


def test_the_command_lines_ranges_freezes_and_groups_parse_or_say_why():
    assert tuning.parse_range('smc.k1=2:40') == ('k1', 2.0, 40.0)
    assert tuning.parse_range('k1=1e-3:0.5') == ('k1', 1e-3, 0.5)
    for bad in ('smc.k1', 'smc.k1=2', 'smc.k1=a:b'):
        with pytest.raises(ParameterError, match='expected FIELD=LOW:HIGH'):
            tuning.parse_range(bad)
    assert tuning.parse_freeze('smc.k1') == ('k1', None)
    assert tuning.parse_freeze('smc.k1=3') == ('k1', 3)
    tuning.check_group_names(SmcParams, ['smc.k1', 'k2'])
    with pytest.raises(ParameterError, match='pid.kp: the tuned group is smc, not pid'):
        tuning.check_group_names(SmcParams, ['pid.kp'])


def _run(success=True, rmse=0.1, osc=0.0, tv=1.0, finite=True):
    return {'success': success, 'finite': finite, 'rmse_3d': rmse, 'osc_u1': osc,
            'tv_u1': tv}


metric = st.floats(0.0, 1e6)
runs = st.lists(st.builds(_run, st.booleans(), metric, metric, metric), min_size=1,
                max_size=12)


@settings(max_examples=200, deadline=None)
@given(runs, runs)
def test_one_more_success_outranks_any_tracking_effort_or_oscillation(a, b):
    sa, sb = tuning.score(a), tuning.score(b)
    fails_a, fails_b = (sum(not r['success'] for r in x) for x in (a, b))
    assert fails_a <= sa.value < fails_a + 1
    if fails_a < fails_b:
        assert sa.value < sb.value
    assert sa.success_rate == 1 - fails_a / len(a) and sa.flights == len(a)


def test_the_score_ranks_rmse_then_oscillation_then_effort_and_a_diverged_flight_worst():
    base = tuning.score([_run()]).value
    assert tuning.score([_run(rmse=0.2)]).value > base
    assert tuning.score([_run(osc=1.0)]).value > base
    assert tuning.score([_run(tv=5.0)]).value > base
    # The weights: the same relative change costs most in RMSE, least in effort.
    assert (tuning.score([_run(rmse=0.2)]).value - base
            > tuning.score([_run(osc=2.0)]).value - tuning.score([_run(osc=1.0)]).value)
    diverged = tuning.score([_run(False, math.inf, math.nan, math.nan, finite=False)])
    assert diverged.value == pytest.approx(2.0) and diverged.rmse_3d is None
    with pytest.raises(ValueError):
        tuning.score([])


def test_the_hold_out_seeds_never_overlap_the_training_seeds():
    train, holdout = tuning.split_seeds(3, 4)
    assert train == [0, 1, 2] and holdout == [3, 4, 5, 6]
    with pytest.raises(ParameterError, match='at least 1 each'):
        tuning.split_seeds(0, 4)


def test_the_flights_of_a_trial_are_the_cells_of_the_robustness_study_with_its_gains():
    base = robustness.Scenario().with_(smc={'k4': 3.0})
    flights = tuning.flights(base, 'smc_nn', [5, 6], ['circle', 'spiral'], ['constant wind'])
    assert len(flights) == 2 * 3 * 2
    assert {f.seed for f in flights} == {5, 6}
    assert {f.condition.kind for f in flights} == {'constant wind'}
    assert all(f.scenario.controller.kind == 'smc_nn' and f.scenario.tuning.k4 == 3.0
               for f in flights)
    winds = {(f.condition.magnitude, f.seed): f.scenario.disturbance for f in flights
             if f.trajectory == 'circle'}
    assert winds[(4.0, 5)].wind_x != winds[(4.0, 6)].wind_x  # the seed turns the wind


def _cell(trajectory='circle', kind='constant wind', magnitude=4.0):
    return robustness.Flight('SMC-NN', trajectory, robustness.Condition(kind, magnitude, 'N'),
                             0, None)


@pytest.mark.parametrize('hand, tuned, good', [
    ((1.0, 0.10), (1.0, 0.105), True),   # RMSE 5 % higher: as good
    ((1.0, 0.10), (1.0, 0.106), False),  # 6 % higher
    ((1.0, 0.10), (0.5, 0.01), False),   # a lower success rate, however precise
    ((0.5, 0.10), (1.0, 0.50), False),   # more successes but five times the RMSE
    ((0.0, math.inf), (0.5, 0.7), True),  # hand-set diverged everywhere
])
def test_a_cell_is_as_good_when_success_is_not_lower_and_rmse_at_most_5_percent_up(
        hand, tuned, good):
    flights = [_cell(), _cell()]

    def runs(rate, rmse):
        return [_run(success=i < 2 * rate, rmse=rmse, finite=math.isfinite(rmse))
                for i in range(2)]

    rows = tuning.compare(flights, runs(*hand), runs(*tuned))
    assert len(rows) == 1 and rows[0]['better_or_equal'] is good
    assert rows[0]['hand']['success_rate'] == hand[0]
    assert f'in {int(good)} of 1 cells' in tuning.compare_markdown(rows)


def test_the_comparison_keeps_one_row_per_trajectory_and_condition():
    flights = [_cell('circle'), _cell('spiral'), _cell('circle', magnitude=2.0), _cell('spiral')]
    rows = tuning.compare(flights, [_run()] * 4, [_run(rmse=0.05)] * 4)
    assert [(r['trajectory'], r['magnitude'], r['flights']) for r in rows] == [
        ('circle', 4.0, 1), ('spiral', 4.0, 2), ('circle', 2.0, 1)]


@pytest.mark.parametrize('kind', sorted(CONTROLLERS))
def test_the_tuned_file_is_a_scenario_and_a_ros_parameters_file_with_its_provenance(
        kind, tmp_path):
    group = CONTROLLERS[kind].group
    values = {name: float(value) * 1.5 + 0.125 for name, value in group().as_dict().items()
              if isinstance(value, float)}
    text = tuning.tuned_file(kind, values, ['study s, trial 7', 'hold-out seeds 2..5'])
    assert text.startswith('# study s, trial 7\n# hold-out seeds 2..5\n/**:\n  ros__parameters:')
    path = tmp_path / 'tuned.yaml'
    path.write_text(text)
    sections = scenario_file.read_sections(str(path))
    assert sections == {'controller': {'kind': kind}, group.GROUP: values}
    # A whole number is written as a float (2.0, not 2): ROS types it double, as declared.
    assert all(type(v) is float for v in sections[group.GROUP].values())
    assert '2.0\n' in tuning.tuned_file('pid', {'position_kp': 2.0}, [])


def test_only_a_parameters_file_of_one_node_entry_is_unwrapped():
    inner = {'ros__parameters': {'sim': {'duration': 2.0}}}
    assert scenario_file.unwrapped({'/**': inner}) == {'sim': {'duration': 2.0}}
    two = {'/**': inner, 'x': inner}
    assert scenario_file.unwrapped(two) is two
    other = {'sim': {'duration': 2.0}}
    assert scenario_file.unwrapped(other) is other
