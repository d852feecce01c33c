"""Parameter tables: defaults valid, every bad value refused with a one-line reason."""

from dataclasses import fields
import math

import pytest
from quad_smc_nn.core.controllers import ControllerParams, PidParams, SmcParams
from quad_smc_nn.core.ismc import IsmcParams
from quad_smc_nn.core.params import ParameterError, SimParams, TrajectoryParams, VehicleParams
from quad_smc_nn.core.scenario import GROUPS, Scenario


@pytest.mark.parametrize('group', GROUPS, ids=[g.GROUP for g in GROUPS])
def test_defaults_are_valid_and_documented(group):
    instance = group()
    for name, default, unit, lo, hi, choices, doc in group.describe():
        assert doc, name
        assert getattr(instance, name) == default
        if lo is not None and not isinstance(default, str):
            assert lo <= default <= hi, name


def _bad_values(f):
    meta = f.metadata
    if isinstance(f.default, bool):
        return [1, 'yes']
    if isinstance(f.default, str):
        return [3, 'no-such-choice']
    bad = ['1.0', None, math.nan, math.inf, True]
    if meta['min'] is not None:
        bad.append(meta['min'] - max(1.0, abs(meta['min'])))
    if meta['max'] is not None:
        bad.append(meta['max'] + max(1.0, abs(meta['max'])))
    if isinstance(f.default, int):
        bad.append(1.5)
    return bad


CASES = [(g, f.name, v) for g in GROUPS for f in fields(g) for v in _bad_values(f)]


@pytest.mark.parametrize('group, name, value', CASES,
                         ids=[f'{g.GROUP}.{n}={v!r}' for g, n, v in CASES])
def test_every_bad_value_is_refused_with_a_one_line_reason(group, name, value):
    with pytest.raises(ParameterError) as err:
        group().updated(**{name: value})
    message = str(err.value)
    assert message.startswith(f'{group.GROUP}.{name}:') and '\n' not in message


def test_unknown_name_is_refused():
    with pytest.raises(ParameterError, match='unknown parameter'):
        VehicleParams().updated(mas=3.0)


@pytest.mark.parametrize('physics, control, ok', [
    (1000.0, 250.0, True), (1000.0, 1000.0, True), (1000.0, 300.0, False),
    (1000.0, 2000.0, False), (2000.0, 400.0, True)])
def test_control_rate_must_divide_the_physics_rate(physics, control, ok):
    if ok:
        sim = SimParams(physics_rate=physics, control_rate=control)
        assert sim.steps_per_control == round(physics / control)
        assert sim.control_period == pytest.approx(1.0 / control)
    else:
        with pytest.raises(ParameterError, match='divide'):
            SimParams(physics_rate=physics, control_rate=control)


def test_projection_bounds_must_be_ordered():
    with pytest.raises(ParameterError, match=r'^smc\.eps_min: 5\.0 exceeds eps_max 1\.0$'):
        SmcParams(eps_min=5.0, eps_max=1.0)
    with pytest.raises(ParameterError, match=r'^smc\.w_min: 5\.0 exceeds w_max 1\.0$'):
        SmcParams(w_min=5.0, w_max=1.0)


# The one flat controller group of before: each name now lives in its controller's group.
MOVED = [('k1', SmcParams, 'k1'), ('adaptation', SmcParams, 'adaptation'),
         ('eps_position', SmcParams, 'eps_position'),
         ('pid_position_kp', PidParams, 'position_kp'),
         ('pid_integral_limit', PidParams, 'integral_limit'),
         ('ismc_lambda_z', IsmcParams, 'lambda_z'),
         ('ismc_error_limit_xy', IsmcParams, 'error_limit_xy')]


@pytest.mark.parametrize('old, group, name', MOVED, ids=[m[0] for m in MOVED])
def test_a_flat_controller_name_is_refused_naming_its_group(old, group, name):
    value = getattr(group(), name)
    message = f'controller.{old} is now {group.GROUP}.{name} ('
    for update in (lambda: ControllerParams().updated(**{old: value}),
                   lambda: Scenario().with_(controller={old: value})):
        with pytest.raises(ParameterError) as err:
            update()
        assert str(err.value).startswith(message) and '\n' not in str(err.value)
    # The new name is accepted in its own group and section.
    assert getattr(group().updated(**{name: value}), name) == value
    assert getattr(Scenario().with_(**{group.GROUP: {name: value}}).section(group.GROUP),
                   name) == value


@pytest.mark.parametrize('blend, valid', [(0.0, True), (1e-3, True), (2.5, True),
                                          (5e-4, False), (7.6e-261, False)])
def test_a_takeoff_blend_is_none_or_at_least_a_millisecond(blend, valid):
    # 7.6e-261 s (found by test_cli_properties) squared is 0: the blend divided by it.
    if valid:
        TrajectoryParams(takeoff_blend=blend)
    else:
        with pytest.raises(ParameterError, match='takeoff_blend.*give 0') as err:
            TrajectoryParams(takeoff_blend=blend)
        assert '\n' not in str(err.value)


def test_rotor_limit_follows_thrust_to_weight():
    v = VehicleParams(thrust_to_weight=2.0)
    assert v.rotor_speed_max == pytest.approx(math.sqrt(2.0) * v.hover_speed)
    assert 4 * v.thrust_coefficient * v.rotor_speed_max ** 2 == pytest.approx(
        2.0 * v.mass * v.gravity)
