"""
Scenario files: YAML with one optional section per parameter group, and a name.

``vehicle``, ``sim``, ``disturbance``, ``controller``, one per controller's group
(``smc``, ``pid``, ``ismc``), ``trajectory``, ``check`` (each a mapping of field: value)
and ``name``, as :meth:`Scenario.as_dict` writes them, at the top or inside one node
entry of a ROS 2 parameters file (``/**: ros__parameters: ...``, as ``quad_tune``
writes its gains, so that one file feeds the nodes and the commands). A bag's
``scenario.yaml`` also says which ``conventions`` its streams follow
(:data:`quad_smc_nn.ros.topics.CONVENTIONS`). Errors are one line that names the file.
"""

from typing import Any, Dict

from quad_smc_nn.core.controllers import ControllerParams, CONTROLLERS
from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.core.scenario import Scenario, SECTIONS
from quad_smc_nn.core.trajectories import TRAJECTORIES
from quad_smc_nn.files import atomic_write
import yaml

CONVENTIONS_KEY = 'conventions'


def read_sections(path: str, record: bool = False) -> Dict[str, Any]:
    """
    Return the sections a scenario file sets (validated against the defaults).

    ``record``: the file is a bag's record, not input; one written before the groups per
    controller (``controller.k1``) is read with each old name in its group (``smc.k1``),
    and the groups of controllers not installed here are left out (:func:`installed`).
    """
    try:
        with open(path, encoding='utf-8') as stream:
            values = yaml.safe_load(stream)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise ParameterError(f'{path}: cannot read the scenario ({err})'.splitlines()[0])
    if values is None:
        return {}
    values = dict(unwrapped(_mapping(values)))
    values.pop(CONVENTIONS_KEY, None)
    if record:
        values = installed(regrouped(values), path)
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


ROS_KEY = 'ros__parameters'


def unwrapped(values: Dict[str, Any]) -> Dict[str, Any]:
    """Return the sections of a ROS 2 parameters file's one node entry, else ``values``."""
    if len(values) == 1:
        inner = next(iter(values.values()))
        if isinstance(inner, dict) and list(inner) == [ROS_KEY]:
            return _mapping(inner[ROS_KEY] or {})
    return values


def _mapping(values: Any) -> Dict[str, Any]:
    if not isinstance(values, dict) or not all(isinstance(k, str) for k in values):
        raise ParameterError(f'a scenario file is a mapping of sections, got {values!r}'[:120])
    return values


def regrouped(values: Dict[str, Any]) -> Dict[str, Any]:
    """Return scenario sections with the old flat controller names moved to their groups."""
    controller = values.get('controller')
    if not isinstance(controller, dict):
        return values
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in values.items()}
    for old, new in ControllerParams.RENAMED.items():
        if old in controller:
            group, name = new.split('.')
            out.setdefault(group, {}).setdefault(name, out['controller'].pop(old))
    return out


def installed(values: Dict[str, Any], path: str) -> Dict[str, Any]:
    """
    Return a record's sections without the groups of controllers not registered here.

    A bag records every registered controller's group; those of a package uninstalled
    since did not fly (they are not the selected one's) and are left out. A bag flown by
    a controller or along a trajectory that is not registered here is one line.
    """
    for what, registry, listing in (('controller', CONTROLLERS, 'controllers'),
                                    ('trajectory', TRAJECTORIES, 'trajectories')):
        kind = values[what].get('kind') if isinstance(values.get(what), dict) else None
        if isinstance(kind, str) and kind not in registry:
            raise ParameterError(f'{path}: flown by {what} {kind!r}, which is not registered '
                                 'here (install the package that registers it; quad_bringup '
                                 f'{listing} lists those that are)')
    return {k: v for k, v in values.items() if k in SECTIONS or k == 'name'}


def load(path: str, record: bool = False) -> Scenario:
    """Return the Scenario of a file: the defaults with its sections (``record``: a bag's)."""
    return Scenario().with_(**read_sections(path, record))


def write(scenario: Scenario, path: str, conventions: int) -> None:
    """Write a scenario as YAML (every field, so the file alone says what flew), whole or not."""
    atomic_write(path, yaml.safe_dump({CONVENTIONS_KEY: conventions, **scenario.as_dict()},
                                      sort_keys=False))
