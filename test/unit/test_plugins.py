"""
Controllers and trajectories from other packages by entry point (quad_smc_nn/core/plugins.py).

The fixtures in test/plugins/ are real distributions on disk (a dist-info with its
entry_points.txt beside its module), found by importlib.metadata once their folder is
on sys.path, as an installed package is: ``good`` registers ``fixture_pd`` and
``fixture_line``; ``broken`` claims ``pid`` and ``circle`` (this package's), and registers
one that does not import, one whose group's default is out of range, one that is not a
Registered, and trajectories misnamed, not finite or not a Trajectory.
"""

import importlib.metadata
import os
import sys

import pytest
from quad_smc_nn.core import plugins
from quad_smc_nn.core.cascade import CascadedController, Registered
from quad_smc_nn.core.controllers import (contract_check, CONTROLLERS, CONTROLLERS_GROUP, OWN,
                                          PidController, PidParams, SmcParams)
from quad_smc_nn.core.trajectories import (contract_check as trajectory_check,
                                           OWN as TRAJECTORY_OWN, Reference, TRAJECTORIES,
                                           TRAJECTORIES_GROUP, Trajectory)

FIXTURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'plugins')


@pytest.fixture
def on_path(monkeypatch):
    """Put fixture folders on sys.path for one test (and forget the modules after)."""
    def add(*names):
        for name in names:
            monkeypatch.syspath_prepend(os.path.join(FIXTURES, name))
        importlib.invalidate_caches()
    yield add
    for module in ('quad_fixture_pd', 'quad_fixture_line', 'quad_fixture_broken'):
        sys.modules.pop(module, None)


def _ours(registry):
    """Return the names of this package's entries and the fixtures' (not other installed)."""
    return [n for n in registry if n in OWN or n in TRAJECTORY_OWN or n.startswith('fixture')]


def test_this_package_registers_its_controllers_through_its_own_entry_points():
    entries = {e.name: e for e in importlib.metadata.entry_points(group=CONTROLLERS_GROUP)
               if plugins.normalized(e.dist.name) == plugins.OWN}
    assert set(entries) == set(OWN)
    assert all(entries[name].load() is OWN[name] for name in OWN)
    assert list(CONTROLLERS)[:4] == list(OWN)


def test_a_plugin_on_the_path_is_registered_after_the_packages_own(on_path):
    on_path('good')
    registry, problems = plugins.load(CONTROLLERS_GROUP, contract_check(), OWN)
    assert problems == {}
    assert _ours(registry) == [*OWN, 'fixture_pd']
    entry = registry['fixture_pd']
    assert entry.label == 'PD (fixture)' and entry.group.GROUP == 'fixture_pd'
    assert issubclass(entry.cls, PidController) and entry.cls.Params is not PidParams


def test_each_broken_plugin_is_left_out_in_one_line_and_the_others_stay(on_path):
    on_path('good', 'broken')
    registry, problems = plugins.load(CONTROLLERS_GROUP, contract_check(), OWN)
    assert _ours(registry) == [*OWN, 'fixture_pd', 'fixture_raises']  # (it raises in flight)
    assert registry['pid'] is OWN['pid']  # a name of this package's stays its own
    assert set(problems) == {'pid (quad-fixture-clash)', 'fixture_broken', 'fixture_bad_default',
                             'fixture_not_registered'}
    assert all('\n' not in line for line in problems.values())
    assert problems['pid (quad-fixture-clash)'] == (
        "controller 'pid' is claimed by quad-fixture-clash and quad-smc-nn: quad-smc-nn's is "
        "used, quad-fixture-clash's is left out (rename it)")
    assert problems['fixture_broken'].startswith(
        "controller 'fixture_broken' (package quad-fixture-clash, "
        'quad_fixture_broken:ENTRY) cannot be loaded: ImportError: quad_fixture_broken needs')
    assert 'fixture_bad_default.position_kp: -1.0 is below the minimum' in (
        problems['fixture_bad_default'])
    assert problems['fixture_not_registered'].endswith('its object is a type, not a Registered')


def test_a_name_two_other_packages_claim_is_used_by_neither(on_path, tmp_path):
    for package in ('one', 'two'):
        info = tmp_path / package / f'quad_fixture_{package}-0.1.dist-info'
        info.mkdir(parents=True)
        (info / 'METADATA').write_text(f'Metadata-Version: 2.1\nName: quad-fixture-{package}\n'
                                       'Version: 0.1\n')
        (info / 'entry_points.txt').write_text(
            f'[{CONTROLLERS_GROUP}]\ntwin = quad_fixture_pd:ENTRY\n')
        on_path(str(tmp_path / package))
    on_path('good')
    registry, problems = plugins.load(CONTROLLERS_GROUP, contract_check(), OWN)
    assert 'twin' not in registry and 'fixture_pd' in registry
    assert problems == {'twin': "controller 'twin' is claimed by quad-fixture-one and "
                        'quad-fixture-two: neither is used (uninstall one of them)'}


def test_this_package_registers_its_trajectories_through_its_own_entry_points():
    entries = {e.name: e for e in importlib.metadata.entry_points(group=TRAJECTORIES_GROUP)
               if plugins.normalized(e.dist.name) == plugins.OWN}
    assert set(entries) == set(TRAJECTORY_OWN) == {'circle', 'spiral', 'lemniscate', 'hover'}
    assert all(entries[name].load() is TRAJECTORY_OWN[name] for name in TRAJECTORY_OWN)
    assert list(TRAJECTORIES)[:4] == list(TRAJECTORY_OWN)


def test_a_trajectory_plugin_is_registered_and_broken_ones_are_left_out(on_path):
    on_path('good')
    registry, problems = plugins.load(TRAJECTORIES_GROUP, trajectory_check, TRAJECTORY_OWN,
                                      what='trajectory')
    assert problems == {} and _ours(registry) == [*TRAJECTORY_OWN, 'fixture_line']
    on_path('broken')
    registry, problems = plugins.load(TRAJECTORIES_GROUP, trajectory_check, TRAJECTORY_OWN,
                                      what='trajectory')
    assert _ours(registry) == [*TRAJECTORY_OWN, 'fixture_line']
    assert registry['circle'] is TRAJECTORY_OWN['circle']
    where = '(package quad-fixture-clash, quad_fixture_line:'
    assert problems == {
        'circle (quad-fixture-clash)': "trajectory 'circle' is claimed by quad-fixture-clash "
        "and quad-smc-nn: quad-smc-nn's is used, quad-fixture-clash's is left out (rename it)",
        'fixture_wrong_name': f"trajectory 'fixture_wrong_name' {where}FixtureLine): its "
        "name is 'fixture_line', not 'fixture_wrong_name' as its entry point says",
        'fixture_not_finite': f"trajectory 'fixture_not_finite' {where}NotFinite): sample(t) "
        'is not finite at t = 0.0, 1.0, 10.0 s',
        'fixture_not_a_trajectory': f"trajectory 'fixture_not_a_trajectory' {where}"
        "NOT_A_CLASS): its object 'a string' is not a Trajectory subclass",
        'fixture_unloadable': "trajectory 'fixture_unloadable' (package quad-fixture-clash, "
        'quad_fixture_broken:Line) cannot be loaded: ImportError: quad_fixture_broken needs a '
        'module that is not installed'}


class _Raises(Trajectory):
    name = 'raises'

    def sample(self, t):
        raise ZeroDivisionError("a plugin's bug\nsecond line")


class _Scalar(Trajectory):
    name = 'scalar'

    def sample(self, t):
        return Reference((0.0,) * 3, (0.0,) * 3, (0.0,) * 3, 0.0, 0.0, 0.0)


@pytest.mark.parametrize('cls, reason', [
    (_Raises, "built with no arguments and sampled, it raised ZeroDivisionError: a plugin's bug"),
    (_Scalar, 'sample(t) of an array of times did not give three 3-vectors and three yaw '
     'values, each an array of those times'),
    (type('Tuple', (_Scalar,), {'sample': lambda self, t: tuple(_Scalar().sample(t))}),
     'sample(t) returned a tuple, not a Reference')])
def test_the_trajectory_check_names_what_is_broken(cls, reason):
    assert trajectory_check(cls.name, cls) == reason
    assert all(trajectory_check(n, c) is None for n, c in TRAJECTORY_OWN.items())


def test_without_its_metadata_this_package_registers_its_own_directly():
    registry, problems = plugins.load('quad_smc_nn.no_such_group', contract_check(), OWN)
    assert registry == OWN and problems == {}


@pytest.mark.parametrize('entry, reason', [
    (Registered(dict, 'x', 'y'), "<class 'dict'> is not a CascadedController"),
    (Registered(type('NoCompute', (CascadedController,), {'Params': PidParams}), 'x', 'y'),
     'NoCompute has no compute(state, reference)'),
    (Registered(type('NoGroup', (PidController,), {'Params': None}), 'x', 'y'),
     'NoGroup.Params is not a ParamGroup with a GROUP name'),
    (Registered(type('Vehicle', (PidController,), {'Params': type(
        'VehicleGroup', (PidParams,), {'GROUP': 'vehicle'})}), 'x', 'y'),
     "its group name 'vehicle' is taken"),
    (Registered(type('Twin', (PidController,), {'Params': type(
        'TwinGroup', (PidParams,), {'GROUP': 'smc'})}), 'x', 'y'),
     "its group name 'smc' is taken")])
def test_the_contract_check_names_what_is_broken(entry, reason):
    check = contract_check()
    assert check('smc', OWN['smc']) is None and check('smc_nn', OWN['smc_nn']) is None  # 1 group
    assert check('x', entry) == reason


def test_two_names_may_share_one_class_and_its_group():
    check = contract_check()
    assert [check(n, OWN[n]) for n in OWN] == [None] * 4
    assert OWN['smc'].group is OWN['smc_nn'].group is SmcParams
