"""
The scenario of a command line, one precedence for every command.

Built-in defaults (the parameter tables, and a command's own defaults such as the
robustness study's 40 s flights) < the ``--vehicle`` preset < the ``--scenario`` file <
the flags given explicitly on the command line. A flag left out never overrides the file.
``quad_bringup run``, ``quad_bringup study`` and ``quad_study`` all build their
scenario here; a bad value anywhere is a :class:`ParameterError` with one line.
"""

import argparse
from typing import Any, Dict, Mapping, Optional

from quad_smc_nn import scenario_file
from quad_smc_nn.core.params import ParameterError, short
from quad_smc_nn.core.scenario import Scenario, SECTIONS
import yaml

# --with KIND=VALUE: the stronger disturbances (SPEC 7), each off by default.
WITH_KINDS = {
    'wind': lambda v: {'wind_x': v},
    'gust': lambda v: {'gust_std': v},
    'payload': lambda v: {'payload_mass': v},
    'mass_mismatch': lambda v: {'mass_mismatch': v},
    'inertia_mismatch': lambda v: {'inertia_mismatch': v},
    'noise': lambda v: {'noise_position': 0.01 * v, 'noise_velocity': 0.02 * v,
                        'noise_angle': 0.005 * v, 'noise_rate': 0.02 * v},
}


def parse_with(text: str):
    """Return (kind, value) of ``KIND=VALUE``."""
    kind, _, value = text.partition('=')
    if kind not in WITH_KINDS:
        raise ParameterError(f'--with {short(text)}: unknown kind (known: '
                             f'{", ".join(WITH_KINDS)})')
    try:
        return kind, float(value)
    except ValueError:
        raise ParameterError(f'--with {short(text)}: {short(value)} is not a number') from None


def parse_set(text: str):
    """Return (section, field, value) of ``section.field=value`` (value parsed as YAML)."""
    name, sep, value = text.partition('=')
    section, dot, field = name.partition('.')
    if not (sep and dot and field):
        raise ParameterError(f'--set {short(text)}: expected section.field=value')
    if section not in SECTIONS:
        raise ParameterError(f'--set {short(text)}: unknown section {section!r} (known: '
                             f'{", ".join(SECTIONS)})')
    try:
        parsed = yaml.safe_load(value)
    except yaml.YAMLError as err:
        raise ParameterError(f'--set {short(text)}: the value is not YAML ('
                             f'{str(err).splitlines()[0]})') from None
    return section, field, parsed


def add_scenario_options(parser: argparse.ArgumentParser, duration_default: str):
    """Add --scenario, --set, --with, --duration and the rates (every default None)."""
    parser.add_argument('--scenario', default=None, metavar='FILE',
                        help='YAML scenario (sections vehicle, sim, disturbance, controller, '
                        'trajectory); flags given on the command line override it')
    parser.add_argument('--vehicle', default=None, metavar='NAME',
                        help='a vehicle preset (quad_bringup vehicles lists them): its values '
                        'under the --scenario file and the flags')
    parser.add_argument('--set', action='append', metavar='SECTION.FIELD=VALUE',
                        help='set any scenario parameter, e.g. smc.eps_z=2 (repeatable)')
    parser.add_argument('--with', dest='with_', action='append', metavar='KIND=VALUE',
                        help=f'add a stronger disturbance: {", ".join(WITH_KINDS)} '
                        '(repeatable)')
    parser.add_argument('--duration', type=float, default=None,
                        help="sim seconds per flight (default: the scenario's, else "
                        f'{duration_default})')
    parser.add_argument('--physics-rate', type=float, default=None, help='physics rate, Hz')
    parser.add_argument('--control-rate', type=float, default=None, help='control rate, Hz')


def flag_sections(args) -> Dict[str, Dict[str, Any]]:
    """Return the sections the flags given explicitly set (in the order they apply)."""
    sections: Dict[str, Dict[str, Any]] = {}

    def put(section: str, field: str, value: Any):
        sections.setdefault(section, {})[field] = value

    for flag, field in (('duration', 'duration'), ('physics_rate', 'physics_rate'),
                        ('control_rate', 'control_rate')):
        if getattr(args, flag, None) is not None:
            put('sim', field, getattr(args, flag))
    if getattr(args, 'controller', None):
        put('controller', 'kind', args.controller)
    if getattr(args, 'trajectory', None):
        put('trajectory', 'kind', args.trajectory)
    if getattr(args, 'gains', None) is not None:
        for k in 'abcd':
            put('disturbance', f'gain_{k}', args.gains)
    for text in getattr(args, 'with_', None) or []:
        kind, value = parse_with(text)
        for field, v in WITH_KINDS[kind](value).items():
            put('disturbance', field, v)
    for text in getattr(args, 'set', None) or []:
        put(*parse_set(text))
    return sections


def scenario_from_args(args, builtin: Optional[Mapping[str, Mapping]] = None) -> Scenario:
    """
    Return defaults < ``builtin`` (the command's own) < --vehicle < --scenario file < flags.

    The preset of ``--vehicle`` sets what it carries (the airframe, its rotor lag, its
    shipped gains); the file and the flags given override it.
    """
    scenario = Scenario().with_(**dict(builtin or {}))
    if getattr(args, 'vehicle', None) is not None:
        scenario = scenario.with_(vehicle={'preset': args.vehicle})
    if getattr(args, 'scenario', None):
        scenario = scenario.with_(**scenario_file.read_sections(args.scenario))
    scenario = scenario.with_(**flag_sections(args))
    sim = scenario.sim
    if sim.duration < sim.control_period:
        raise ParameterError(f'sim.duration: {sim.duration:g} s is shorter than one control '
                             f'period ({sim.control_period:g} s); these commands fly a '
                             'bounded flight (0 = until stopped is for nodes run by hand)')
    return scenario
