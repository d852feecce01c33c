"""
A scenario: everything that defines one flight, one validated section per group.

Sections ``vehicle``, ``sim``, ``disturbance``, ``controller`` (what every controller
shares), one per controller's own group (``smc``, ``pid``, ``ismc``:
:data:`quad_smc_nn.core.controllers.TUNING_GROUPS`), ``trajectory`` and ``check``
(:mod:`quad_smc_nn.core.params`) and a ``name``. Updates are validated: an unknown
section or field, a section that is not a mapping, a value of the wrong type or out
of its range is a :class:`ParameterError` with a one-line message.
"""

from dataclasses import dataclass, field, replace
from typing import Any, Dict, Mapping, Tuple

from quad_smc_nn.core.controllers import ControllerParams, TUNING_GROUPS
from quad_smc_nn.core.params import (CheckParams, DisturbanceParams, ParameterError, ParamGroup,
                                     short, SimParams, TrajectoryParams, VehicleParams)
from quad_smc_nn.core.vehicles import carried, PRESETS

_OWN = {'vehicle': VehicleParams, 'sim': SimParams, 'disturbance': DisturbanceParams,
        'controller': ControllerParams}
SECTIONS = {**_OWN, **{g.GROUP: g for g in TUNING_GROUPS}, 'trajectory': TrajectoryParams,
            'check': CheckParams}
GROUPS = tuple(SECTIONS.values())  # every group of a flight, in the scenario's order


@dataclass(frozen=True)
class Scenario:
    """Everything that defines one flight."""

    name: str = 'flight'
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    sim: SimParams = field(default_factory=SimParams)
    disturbance: DisturbanceParams = field(default_factory=DisturbanceParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    trajectory: TrajectoryParams = field(default_factory=TrajectoryParams)
    check: CheckParams = field(default_factory=CheckParams)
    # Each controller's own group (TUNING_GROUPS' order); ``tuning`` is the selected one's.
    groups: Tuple[ParamGroup, ...] = field(default_factory=lambda: tuple(
        g() for g in TUNING_GROUPS))

    @property
    def tuning(self) -> ParamGroup:
        """Return the own group of the selected controller (``smc`` for smc and smc_nn)."""
        return self.section(self.controller.group.GROUP)

    def section(self, key: str) -> ParamGroup:
        """Return the group of section ``key`` (a name of :data:`SECTIONS`)."""
        if key not in SECTIONS:
            raise ParameterError(f'scenario: unknown section {key!r}')
        return getattr(self, key) if key in self.__dataclass_fields__ else next(
            g for g in self.groups if g.GROUP == key)

    def __post_init__(self):
        d = self.disturbance
        try:
            self.vehicle.scaled(1.0 + d.mass_mismatch, 1.0 + d.inertia_mismatch)
        except ParameterError as err:
            raise ParameterError(f'disturbance.mass_mismatch/inertia_mismatch: the plant they '
                                 f'make is out of range ({err})') from None

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'Scenario':
        """Build from a mapping with optional sections named as in :data:`SECTIONS`."""
        return cls().with_(**_checked_sections(values))

    def with_(self, **sections) -> 'Scenario':
        """
        Return a copy with some sections updated from mappings; ParameterError if bad.

        A ``vehicle.preset`` given applies first (:func:`preset_sections`), whatever
        the order: the other values given override it.
        """
        checked = _checked_sections(sections)
        preset = (checked.get('vehicle') or {}).get('preset')
        if preset is not None:
            VehicleParams().updated(preset=preset)  # an unknown preset: one line
            return self.with_(**preset_sections(preset))._with(checked)
        return self._with(checked)

    def _with(self, checked: Dict[str, Any]) -> 'Scenario':
        changes: Dict[str, Any] = {}
        groups = {g.GROUP: g for g in self.groups}
        for key, update in checked.items():
            if key == 'name':
                changes['name'] = str(update)
            elif key in groups:
                groups[key] = groups[key].updated(**update)
            else:
                changes[key] = getattr(self, key).updated(**update)
        return replace(self, **changes, groups=tuple(groups.values()))

    def as_dict(self) -> Dict[str, Any]:
        """Return the scenario as nested plain dicts (YAML/JSON ready)."""
        out: Dict[str, Any] = {'name': self.name}
        out.update({k: self.section(k).as_dict() for k in SECTIONS})
        return out


def preset_sections(name: str) -> Dict[str, Dict[str, Any]]:
    """Return what preset ``name`` sets: each field any preset carries, its value or default."""
    out = {}
    for section, names in carried().items():
        defaults, own = SECTIONS[section]().as_dict(), PRESETS[name].sections.get(section, {})
        out[section] = {field: own.get(field, defaults[field]) for field in names}
    return out


def _checked_sections(values: Any) -> Dict[str, Any]:
    """Return ``values`` if it is a mapping of known sections to mappings, else raise."""
    if not isinstance(values, Mapping):
        raise ParameterError(f'scenario: expected a mapping of sections, got {short(values)}')
    unknown = sorted(set(values) - set(SECTIONS) - {'name'}, key=str)
    if unknown:
        raise ParameterError(f'scenario: unknown section {unknown[0]!r} (known: '
                             f'{", ".join(["name", *SECTIONS])})')
    out: Dict[str, Any] = {}
    for key, update in values.items():
        if key != 'name' and update is not None and not isinstance(update, Mapping):
            raise ParameterError(f'scenario: section {key!r} must be a mapping of '
                                 f'parameters, got {short(update)}')
        if key == 'name' and not isinstance(update, (str, int, float)):
            raise ParameterError(f'scenario: name must be a string, got {short(update)}')
        names = [k for k in (update or {}) if not isinstance(k, str)] if key != 'name' else []
        if names:
            raise ParameterError(f'{key}: unknown parameter {short(names[0])}')
        out[key] = dict(update or {}) if key != 'name' else update
    return out
