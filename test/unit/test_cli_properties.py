"""
Property-based: any scenario file, --set or --with gives a valid scenario or one line.

In process, as the three command lines build their scenario (quad_bringup run,
quad_bringup study, quad_study --offline and --robustness): the result is a
Scenario that flies (a short offline flight raises nothing), or a ParameterError
whose message is one line. Never another exception.
"""

import math

from bringup_scripts import bringup, study
from bringup_scripts.scenario_args import WITH_KINDS
from hypothesis import event, given, HealthCheck, settings, strategies as st
import pytest
from quad_smc_nn import scenario_file
from quad_smc_nn.core.offline import FlightDiverged, fly
from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.core.scenario import Scenario, SECTIONS
import yaml

FIELDS = sorted({f'{s}.{name}' for s, cls in SECTIONS.items() for name, *_ in cls.describe()})
NUMBERS = st.one_of(st.integers(-10**30, 10**30), st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0, 1, -1, 0.5, 1e300, -1e300, 2**63, math.nan]))
SCALARS = st.one_of(st.none(), st.booleans(), NUMBERS, st.text(max_size=12),
                    st.sampled_from(['smc', 'smc_nn', 'pid', 'circle', 'hover', 'lockstep']))
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=6)
SPECS = {section: {name: (default, lo, hi, choices)
                   for name, default, _, lo, hi, choices, _ in cls.describe()}
         for section, cls in SECTIONS.items()}


def _in_range(section: str, name: str):
    """Values of the field's own type, mostly within its declared range."""
    default, lo, hi, choices = SPECS[section][name]
    if choices:
        return st.sampled_from(choices)
    if isinstance(default, bool):
        return st.booleans()
    if isinstance(default, int):
        return st.integers(int(lo), int(hi))
    if lo is not None and hi is not None:
        return st.one_of(st.floats(lo, hi), st.sampled_from([lo, hi, default]))
    return st.just(default)


def _section(section: str):
    fields = {name: st.one_of(_in_range(section, name), _in_range(section, name), VALUES)
              for name in SPECS[section]}
    names = st.lists(st.sampled_from(sorted(fields)), max_size=4, unique=True)
    known = names.flatmap(lambda keys: st.fixed_dictionaries({k: fields[k] for k in keys}))
    return st.one_of(known, st.dictionaries(st.text(max_size=8), VALUES, max_size=2), VALUES)


SECTION_NAMES = st.lists(st.sampled_from(sorted(SECTIONS)), max_size=4, unique=True)
DOCUMENTS = st.one_of(
    SECTION_NAMES.flatmap(lambda keys: st.fixed_dictionaries({k: _section(k) for k in keys})),
    SECTION_NAMES.flatmap(lambda keys: st.fixed_dictionaries({k: _section(k) for k in keys})),
    st.dictionaries(st.text(max_size=8), VALUES, max_size=3), VALUES)
SETTINGS = settings(max_examples=400, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])


def _short_flight(scenario: Scenario):
    """Fly a few control samples of a valid scenario: it flies, or says in one line it diverged."""
    sim = scenario.sim
    samples = 3 / sim.control_rate
    try:
        fly(scenario.with_(sim={'duration': min(sim.duration, samples)}), keys=('t', 'position'))
    except FlightDiverged as err:
        assert '\n' not in str(err) and 'diverged' in str(err)
        event('valid scenario, diverged in one line')


def _outcome(build, flies=True):
    """Return 'ok' after flying what ``build`` returns, or the one-line ParameterError."""
    try:
        scenarios = build()
    except ParameterError as err:
        text = str(err)
        assert text and '\n' not in text, repr(text)
        event('one-line error')
        return text
    for scenario in scenarios if isinstance(scenarios, list) else [scenarios]:
        assert isinstance(scenario, Scenario)
        if flies:
            _short_flight(scenario)
    event('valid scenario, flown')
    return 'ok'


def _set_texts():
    fields = [f.split('.') for f in FIELDS]
    typed = st.sampled_from(fields).flatmap(lambda sf: st.builds(
        lambda v: f'{sf[0]}.{sf[1]}=' + yaml.safe_dump(v, default_flow_style=True)
        .replace('\n...', '').strip(), st.one_of(_in_range(*sf), VALUES)))
    return st.lists(st.one_of(typed, typed, st.text(max_size=20)), max_size=3)


def _with_texts():
    typed = st.builds(lambda k, v: f'{k}={v}', st.sampled_from(sorted(WITH_KINDS)),
                      st.one_of(NUMBERS, st.text(max_size=5)))
    return st.lists(st.one_of(typed, st.text(max_size=12)), max_size=2)


def _argv(sets, withs):
    argv = []
    for text in sets:
        argv += [f'--set={text}']
    for text in withs:
        argv += [f'--with={text}']
    return argv


@SETTINGS
@given(document=DOCUMENTS)
def test_any_scenario_file_is_a_scenario_or_one_line(tmp_path, document):
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump(document))
    _outcome(lambda: Scenario().with_(**scenario_file.read_sections(str(path))), flies=False)
    _outcome(lambda: bringup.run_scenario(bringup.parse_args(
        ['run', '--scenario', str(path)])))
    _outcome(lambda: study.scenario_from_args(study.parse_args(
        ['--offline', '--scenario', str(path)])))


@SETTINGS
@given(sets=_set_texts(), withs=_with_texts())
def test_any_set_and_with_is_a_scenario_or_one_line(sets, withs):
    extra = _argv(sets, withs)
    _outcome(lambda: bringup.run_scenario(bringup.parse_args(['run', *extra])))
    _outcome(lambda: bringup.study_scenarios(bringup.parse_args(
        ['study', '--paper', '--trajectories', 'circle', *extra])))
    _outcome(lambda: study.scenario_from_args(study.parse_args(['--robustness', *extra]),
                                              builtin={'sim': {'duration': 40.0}}))


def test_the_known_bad_inputs_are_one_line_each(tmp_path):
    not_a_mapping = tmp_path / 'bad.yaml'
    not_a_mapping.write_text('controller: 5\n')
    for build in (
            lambda: bringup.run_scenario(bringup.parse_args(
                ['run', '--scenario', str(not_a_mapping)])),
            lambda: bringup.study_scenarios(bringup.parse_args(
                ['study', '--paper', '--scenario', str(not_a_mapping)])),
            lambda: study.scenario_from_args(study.parse_args(
                ['--offline', '--scenario', str(not_a_mapping)])),
            lambda: bringup.study_scenarios(bringup.parse_args(
                ['study', '--paper', '--set', 'controler.eps_z=3']))):
        with pytest.raises(ParameterError) as error:
            build()
        assert '\n' not in str(error.value)
