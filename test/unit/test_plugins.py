"""
Controllers from other packages by entry point (quad_smc_nn/core/plugins.py).

The fixtures in test/plugins/ are real distributions on disk (a dist-info with its
entry_points.txt beside its module), found by importlib.metadata once their folder is
on sys.path, as an installed package is: ``good`` registers ``fixture_pd``; ``broken``
claims ``pid`` (this package's), one that does not import, one whose group's default is
out of range and one that is not a Registered.
"""

import importlib.metadata
import os
import sys

import pytest
from quad_smc_nn.core import plugins
from quad_smc_nn.core.cascade import Registered
from quad_smc_nn.core.controllers import (contract_check, CONTROLLERS, CONTROLLERS_GROUP, OWN,
                                          PidController, PidParams, SmcParams)

FIXTURES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'plugins')


@pytest.fixture
def on_path(monkeypatch):
    """Put fixture folders on sys.path for one test (and forget the modules after)."""
    def add(*names):
        for name in names:
            monkeypatch.syspath_prepend(os.path.join(FIXTURES, name))
        importlib.invalidate_caches()
    yield add
    for module in ('quad_fixture_pd', 'quad_fixture_broken'):
        sys.modules.pop(module, None)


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
    assert list(registry) == [*OWN, 'fixture_pd']
    entry = registry['fixture_pd']
    assert entry.label == 'PD (fixture)' and entry.group.GROUP == 'fixture_pd'
    assert issubclass(entry.cls, PidController) and entry.cls.Params is not PidParams


def test_each_broken_plugin_is_left_out_in_one_line_and_the_others_stay(on_path):
    on_path('good', 'broken')
    registry, problems = plugins.load(CONTROLLERS_GROUP, contract_check(), OWN)
    assert list(registry) == ['smc', 'smc_nn', 'ismc_adaptive', 'fixture_pd']
    assert set(problems) == {'pid', 'fixture_broken', 'fixture_bad_default',
                             'fixture_not_registered'}
    assert all('\n' not in line for line in problems.values())
    assert problems['pid'] == ("controller 'pid' is claimed by quad-fixture-clash and "
                               'quad-smc-nn: neither is used (uninstall one of them)')
    assert problems['fixture_broken'].startswith(
        "controller 'fixture_broken' (package quad-fixture-clash, "
        'quad_fixture_broken:ENTRY) cannot be loaded: ImportError: quad_fixture_broken needs')
    assert 'fixture_bad_default.position_kp: -1.0 is below the minimum' in (
        problems['fixture_bad_default'])
    assert problems['fixture_not_registered'].endswith('its object is a type, not a Registered')


def test_without_its_metadata_this_package_registers_its_own_directly():
    registry, problems = plugins.load('quad_smc_nn.no_such_group', contract_check(), OWN)
    assert registry == OWN and problems == {}


@pytest.mark.parametrize('entry, reason', [
    (Registered(dict, 'x', 'y'), "<class 'dict'> is not a CascadedController"),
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
    assert check(OWN['smc']) is None and check(OWN['smc_nn']) is None  # one group, two names
    assert check(entry) == reason


def test_two_names_may_share_one_class_and_its_group():
    check = contract_check()
    assert [check(OWN[n]) for n in OWN] == [None] * 4
    assert OWN['smc'].group is OWN['smc_nn'].group is SmcParams
