"""
A parameter group per controller: the registry's groups, the old flat names, the carry-over.

The contract a controller class keeps (quad_smc_nn/core/controllers.py): its own
``Params`` group, named by ``Params.GROUP``, with no name prefixed by the controller;
``retuned(params, tuning)`` carries the state it declares (``CARRIES``, ``RESTARTS``)
and nothing else, so a retune that changes nothing changes no command.
"""

from dataclasses import fields
import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from quad_smc_nn.core.controllers import (controller_params, ControllerParams, CONTROLLERS,
                                          IsmcParams, make_controller, PidParams, SmcParams,
                                          TUNING_GROUPS)
from quad_smc_nn.core.params import ParameterError, VehicleParams
from quad_smc_nn.core.scenario import GROUPS, Scenario, SECTIONS
from quad_smc_nn.core.trajectories import Circle

VEHICLE = VehicleParams()
PERIOD = 0.004
KINDS = tuple(CONTROLLERS)


def _state(t: float) -> list:
    """Return a state near the reference that moves with t (no loop saturates)."""
    ref = Circle().sample(t)
    (x, y, z), (vx, vy, vz), yaw, yaw_rate = ref[0], ref[1], ref[3], ref[4]
    return [0.02 * math.sin(3 * t), 0.05, -0.02, 0.03 * math.cos(2 * t),
            yaw + 0.005 * math.sin(t), yaw_rate, x + 0.05 * math.sin(t), vx + 0.02, y - 0.04,
            vy - 0.03, z + 0.03 * math.cos(t), vz + 0.01]


def _fly(controller, samples: int, start: int = 0) -> list:
    reference = Circle()
    return [tuple(controller.compute(_state(k * PERIOD), reference.sample(k * PERIOD)))
            for k in range(start, start + samples)]


def test_every_controller_has_its_own_group_and_the_common_group_is_small():
    for kind, entry in CONTROLLERS.items():
        group = entry.group
        assert group in TUNING_GROUPS and SECTIONS[group.GROUP] is group, kind
        common = set(ControllerParams.__dataclass_fields__)
        assert not common & {f.name for f in fields(group)}, kind
        for f in fields(group):  # nothing prefixed by the controller it belongs to
            assert not f.name.startswith(('pid_', 'ismc_', 'smc_', group.GROUP + '_')), f.name
    assert len({g.GROUP for g in TUNING_GROUPS}) == len(TUNING_GROUPS)
    assert len(fields(ControllerParams)) <= 8
    assert set(GROUPS) >= set(TUNING_GROUPS)


@pytest.mark.parametrize('old, new', sorted(ControllerParams.RENAMED.items()))
def test_an_old_flat_name_is_refused_in_one_line_naming_the_new_one(old, new):
    group, name = new.split('.')
    assert name in SECTIONS[group].__dataclass_fields__  # the new name exists
    before = Scenario()
    with pytest.raises(ParameterError) as error:
        before.with_(controller={old: 1.0})
    message = str(error.value)
    assert f'controller.{old}' in message and new in message and '\n' not in message
    with pytest.raises(ParameterError, match=new):
        ControllerParams.from_mapping({old: 1.0})
    assert Scenario() == before


def test_the_old_names_are_every_field_of_the_house_controllers():
    expected = {'adaptation', 'k1', 'eps_z', 'pid_position_kp', 'pid_integral_limit',
                'ismc_lambda_z', 'ismc_thrust_filter', 'ismc_error_limit_xy'}
    assert expected <= set(ControllerParams.RENAMED)
    assert len(ControllerParams.RENAMED) == sum(len(fields(g)) for g in (SmcParams, PidParams,
                                                                         IsmcParams))


def test_a_scenario_flies_the_selected_controllers_group():
    scenario = Scenario().with_(controller={'kind': 'pid'}, pid={'position_kp': 4.0},
                                smc={'k1': 3.0})
    assert scenario.tuning == scenario.section('pid') and scenario.tuning.position_kp == 4.0
    assert scenario.section('smc').k1 == 3.0  # kept, not flown
    assert Scenario.from_mapping(scenario.as_dict()) == scenario.with_(name='flight')
    with pytest.raises(ParameterError, match='unknown section'):
        scenario.section('lqr')


def test_controller_params_splits_the_names_and_refuses_a_stranger():
    params, own = controller_params('pid', tilt_limit=20.0, position_kp=6.0)
    assert (params.kind, params.tilt_limit, own.position_kp) == ('pid', 20.0, 6.0)
    with pytest.raises(ParameterError, match='position_kp'):
        controller_params('smc', position_kp=6.0)


@pytest.mark.parametrize('kind', KINDS)
def test_a_controller_refuses_another_controllers_group(kind):
    params, own = controller_params(kind)
    stranger = next(g for g in TUNING_GROUPS if g is not type(own))()
    with pytest.raises(ValueError, match=type(own).__name__):
        make_controller(VEHICLE, params, stranger, PERIOD)


@pytest.mark.parametrize('kind', KINDS)
def test_a_retune_that_changes_nothing_changes_no_command(kind):
    """Every state the next samples depend on is carried (a missing CARRIES entry fails)."""
    params, own = controller_params(kind)
    alone = make_controller(VEHICLE, params, own, PERIOD)
    twin = make_controller(VEHICLE, params, own, PERIOD)
    _fly(alone, 300)
    _fly(twin, 300)
    twin = twin.retuned(params, own)
    assert _fly(twin, 200, 300) == _fly(alone, 200, 300)
    fresh = make_controller(VEHICLE, params, own, PERIOD)  # (the state does matter)
    assert _fly(fresh, 5, 500) != _fly(alone, 5, 500)


@pytest.mark.parametrize('kind, field, attribute, restarted', [
    ('smc_nn', 'eps_z', 'eps', {0}), ('smc_nn', 'w_psi', 'slope', {3}),
    ('smc_nn', 'k1', 'eps', set()), ('ismc_adaptive', 'eps_xy', 'eps', {1, 2}),
    ('ismc_adaptive', 'eps_attitude', 'eps', {3, 4}), ('ismc_adaptive', 'eps_yaw', 'eps', {5}),
    ('ismc_adaptive', 'k_z', 'eps', set())])
def test_a_retuned_initial_gain_restarts_that_gain_only(kind, field, attribute, restarted):
    params, own = controller_params(kind)
    controller = make_controller(VEHICLE, params, own, PERIOD)
    _fly(controller, 400)
    adapted = getattr(controller, attribute)
    changed = own.updated(**{field: getattr(own, field) * 1.5})
    new = controller.retuned(params, changed)
    initial = getattr(make_controller(VEHICLE, params, changed, PERIOD), attribute)
    assert len(getattr(new, attribute)) == len(adapted)
    for i, value in enumerate(getattr(new, attribute)):
        expected = initial[i] if i in restarted else adapted[i]
        assert value == expected, (i, value, expected)
    assert any(a != i for a, i in zip(adapted, initial))  # it had adapted (else: no test)


def test_a_retune_carries_the_pid_integral_and_the_new_gain_acts():
    params, own = controller_params('pid')
    controller = make_controller(VEHICLE, params, own, PERIOD)
    _fly(controller, 100)
    stronger = controller.retuned(params, own.updated(position_ki=own.position_ki * 3))
    assert stronger.integral == controller.integral and any(stronger.integral)
    assert _fly(stronger, 1, 100) != _fly(controller.retuned(params, own), 1, 100)


@settings(max_examples=30, deadline=None)
@given(st.sampled_from(KINDS), st.integers(1, 60),
       st.floats(0.5, 2.0, allow_nan=False))
def test_a_retuned_batch_matches_its_worlds_retuned_alone(kind, samples, scale):
    params, own = controller_params(kind)
    name = fields(own)[-1].name
    other = own.updated(**{name: getattr(own, name) * scale})
    batch = make_controller([VEHICLE] * 2, [params] * 2, [own, other], PERIOD)
    singles = [make_controller(VEHICLE, params, t, PERIOD) for t in (own, other)]
    reference = Circle().sample(0.1)
    x = np.array(_state(0.1))
    for _ in range(samples):
        batch.compute(np.stack([x, x], axis=1), reference)
        for single in singles:
            single.compute(list(x), reference)
    batch = batch.retuned([params] * 2, [other, own])
    singles = [singles[0].retuned(params, other), singles[1].retuned(params, own)]
    out = batch.compute(np.stack([x, x], axis=1), reference)
    for world, single in enumerate(singles):
        np.testing.assert_allclose([o[world] for o in out], single.compute(list(x), reference),
                                   rtol=1e-12, atol=1e-9)


def test_a_bag_recorded_before_the_groups_is_read_with_each_old_name_in_its_group(tmp_path):
    from quad_smc_nn import scenario_file
    from quad_smc_nn.bag import flight_log
    import yaml
    flat = {old: Scenario().section(new.split('.')[0]).as_dict()[new.split('.')[1]]
            for old, new in ControllerParams.RENAMED.items()}  # every field, as it was written
    flat.update(kind='pid', k1=7.5, pid_position_kp=3.0, ismc_k_z=5.0, tilt_limit=20.0)
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump({'conventions': 2, 'name': 'old', 'controller': flat}))
    scenario, where = flight_log.bag_scenario(str(tmp_path / 'bag_0.mcap'))
    assert where == str(path) and scenario.controller.kind == 'pid'
    assert scenario.controller.tilt_limit == 20.0 and scenario.tuning.position_kp == 3.0
    assert scenario.section('smc').k1 == 7.5 and scenario.section('ismc').k_z == 5.0
    with pytest.raises(ParameterError, match='is now'):  # as input, the old names are refused
        scenario_file.load(str(path))
    with pytest.raises(Exception, match='is now'):
        flight_log.bag_scenario(str(tmp_path / 'bag_0.mcap'), override=str(path))


def test_a_bag_read_where_a_plugin_is_not_installed_any_more(tmp_path):
    """Its group ignored when another controller flew; one line when the plugin flew."""
    from quad_smc_nn.bag import flight_log
    import yaml
    written = {'conventions': 2, **Scenario().as_dict(),
               'lee_se3': {'kx_x': 10.0}}  # a plugin's group, recorded, uninstalled since
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump(written))
    scenario, _ = flight_log.bag_scenario(str(tmp_path / 'bag_0.mcap'))
    assert scenario == Scenario().with_(name=written['name'])  # smc_nn flew: read as it was
    written['controller']['kind'] = 'lee_se3'
    path.write_text(yaml.safe_dump(written))
    with pytest.raises(flight_log.EvaluationError) as error:
        flight_log.bag_scenario(str(tmp_path / 'bag_0.mcap'))
    assert str(error.value) == (f"{path}: flown by controller 'lee_se3', which is not "
                                'registered here (install the package that registers it; '
                                'quad_bringup controllers lists those that are)')
    written['controller']['kind'], written['trajectory']['kind'] = 'smc_nn', 'waypoints'
    path.write_text(yaml.safe_dump(written))
    with pytest.raises(flight_log.EvaluationError, match="flown by trajectory 'waypoints'"):
        flight_log.bag_scenario(str(tmp_path / 'bag_0.mcap'))
