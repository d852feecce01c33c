"""
Golden regression: the offline study's figures against test/golden/offline_study.json.

A fresh run of the golden scenarios (SMC and SMC-NN with A..D = 0.8, SMC-NN with
A..D = 0, on the circle, the spiral and the lemniscate; the duration is in the
file) must reproduce the stored RMSE 3D and max 3D after the transient to a
relative 1e-9 and the U1 oscillation seconds exactly. The flight is
deterministic, so 1e-9 only leaves room for a different libm; any change of the
model, the controllers, the trajectories or the metrics shows here. When such a
change is intended, regenerate the file (see test/golden/regenerate.py) and say
why in the commit.
"""

import importlib.util
import math
import os

import pytest

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # test/
SCRIPT = os.path.join(HERE, 'golden', 'regenerate.py')
REL = 1e-9


def _load_regenerate():
    spec = importlib.util.spec_from_file_location('golden_regenerate', SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


REGENERATE = _load_regenerate()
GOLDEN = REGENERATE.load()
HINT = (f'if this change of the figures is intended, run `{REGENERATE.COMMAND}` '
        'and say why in the commit')


@pytest.fixture(scope='module')
def fresh():
    return REGENERATE.compute()


def test_golden_file_exists():
    assert GOLDEN is not None, f'test/golden/offline_study.json is missing: run {HINT}'


def test_same_scenarios_and_settings(fresh):
    assert GOLDEN is not None, HINT
    for key in ('duration_s', 'transient_s', 'physics_rate_hz', 'control_rate_hz'):
        assert fresh[key] == GOLDEN[key], f'{key}: {GOLDEN[key]!r} -> {fresh[key]!r}; {HINT}'
    assert sorted(fresh['runs']) == sorted(GOLDEN['runs']), f'the runs differ; {HINT}'


@pytest.mark.parametrize('name', sorted((GOLDEN or {}).get('runs', {})))
def test_figures_match_the_golden_file(fresh, name):
    stored, now = GOLDEN['runs'][name], fresh['runs'].get(name)
    assert now is not None, f'{name}: not flown any more; {HINT}'
    wrong = []
    for key in ('rmse_3d_after_transient_m', 'max_3d_after_transient_m'):
        if not math.isclose(now[key], stored[key], rel_tol=REL, abs_tol=0.0):
            wrong.append(f'{key}: golden {stored[key]!r}, now {now[key]!r}')
    if now['u1_oscillation_s'] != stored['u1_oscillation_s']:
        wrong.append(f'u1_oscillation_s: golden {stored["u1_oscillation_s"]!r}, '
                     f'now {now["u1_oscillation_s"]!r}')
    assert not wrong, f'{name}: ' + '; '.join(wrong) + f'. {HINT}'
