"""
Scenario files: YAML with one optional section per parameter group, and a name.

``vehicle``, ``sim``, ``disturbance``, ``controller``, ``trajectory`` (each a mapping
of field: value) and ``name``, as :meth:`Scenario.as_dict` writes them. A bag's
``scenario.yaml`` also says which ``conventions`` its streams follow
(:data:`quad_smc_nn.ros.topics.CONVENTIONS`). Errors are one line that names the file.
"""

from typing import Any, Dict

from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.files import atomic_write
import yaml

CONVENTIONS_KEY = 'conventions'


def read_sections(path: str) -> Dict[str, Any]:
    """Return the sections a scenario file sets (validated against the defaults)."""
    try:
        with open(path, encoding='utf-8') as stream:
            values = yaml.safe_load(stream)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise ParameterError(f'{path}: cannot read the scenario ({err})'.splitlines()[0])
    if values is None:
        return {}
    values = dict(_mapping(values))
    values.pop(CONVENTIONS_KEY, None)
    try:
        Scenario().with_(**values)
    except ParameterError as err:
        raise ParameterError(f'{path}: {err}') from None
    return values


def conventions(path: str, default: int = 1) -> int:
    """Return the stream conventions a bag's scenario file records (``default`` if none)."""
    try:
        with open(path, encoding='utf-8') as stream:
            values = yaml.safe_load(stream)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise ParameterError(f'{path}: cannot read the scenario ({err})'.splitlines()[0])
    found = values.get(CONVENTIONS_KEY, default) if isinstance(values, dict) else default
    if found not in (1, 2):
        raise ParameterError(f'{path}: conventions {found!r} are not known (1 or 2)')
    return found


def _mapping(values: Any) -> Dict[str, Any]:
    if not isinstance(values, dict) or not all(isinstance(k, str) for k in values):
        raise ParameterError(f'a scenario file is a mapping of sections, got {values!r}'[:120])
    return values


def load(path: str) -> Scenario:
    """Return the Scenario of a file: the defaults with its sections."""
    return Scenario().with_(**read_sections(path))


def write(scenario: Scenario, path: str, conventions: int) -> None:
    """Write a scenario as YAML (every field, so the file alone says what flew), whole or not."""
    atomic_write(path, yaml.safe_dump({CONVENTIONS_KEY: conventions, **scenario.as_dict()},
                                      sort_keys=False))
