"""
ROS parameters from the ParamGroup tables: declare, read back, validate, update live.

Every field of a :class:`quad_smc_nn.core.params.ParamGroup` becomes the ROS parameter
``<group>.<field>`` (``vehicle.mass``, ``controller.kind``) with a descriptor built
from the field's metadata: the doc and unit in the description, a
FloatingPointRange or IntegerRange from its bounds, the choices in
additional_constraints, and read_only unless the node can apply a change while it
runs. Values are always validated by the dataclass, so a ParameterError message is
the one-line reason a node gives, at start-up and for ``set_parameters``.
"""

from dataclasses import fields
import math
from typing import Any, Callable, Dict, Iterable, Mapping, NamedTuple, Optional, Sequence, Tuple

from quad_smc_nn.core.controllers import ControllerParams, TUNING_GROUPS
from quad_smc_nn.core.node_params import (ControllerNodeParams, GraphParams, LiveViewParams,
                                          RecorderParams,
                                          SimNodeParams, TrajectoryNodeParams, VizParams)
from quad_smc_nn.core.params import (check_value, DisturbanceParams, ParameterError, ParamGroup,
                                     SimParams, TrajectoryParams, VehicleParams)
from quad_smc_nn.core.scenario import preset_sections


class GroupSpec(NamedTuple):
    """One group as a node declares it: which fields, and which of them may change live."""

    cls: type
    names: Optional[Tuple[str, ...]] = None  # None: every field
    runtime: Tuple[str, ...] = ()

    @property
    def group(self) -> str:
        """Return the ROS parameter prefix ('' for plain names)."""
        return self.cls.GROUP

    def name_of(self, field: str) -> str:
        """Return the ROS parameter name of a field: ``group.field``, or ``field``."""
        return f'{self.group}.{field}' if self.group else field

    def fields(self):
        """Yield the dataclass fields this node declares."""
        for f in fields(self.cls):
            if self.names is None or f.name in self.names:
                yield f


# What each node declares (docs/parameters.md has the tables; config/ the YAML files). The
# controller node declares of TUNING_GROUPS only the group of its controller.kind.
FIXED = ('kind', 'filter_omega', 'filter_zeta', 'adaptation')  # read at start only
NODE_PARAMETERS: Dict[str, Tuple[GroupSpec, ...]] = {
    'quad_sim_node': (
        GroupSpec(GraphParams),
        GroupSpec(SimNodeParams, runtime=('lockstep_timeout', 'lockstep_on_timeout',
                                          'command_timeout')),
        GroupSpec(SimParams),
        GroupSpec(VehicleParams),
        GroupSpec(DisturbanceParams, runtime=('gain_a', 'gain_b', 'gain_c', 'gain_d',
                                              'wind_x', 'wind_y', 'wind_z')),
        GroupSpec(VizParams, runtime=('marker_rate',)),
        GroupSpec(TrajectoryParams),  # sim.start = on_path starts at its initial state
    ),
    'trajectory_node': (
        GroupSpec(TrajectoryParams, runtime=('kind', 'hover_x', 'hover_y', 'hover_z',
                                             'hover_yaw', 'time_offset')),
        GroupSpec(SimParams, names=('physics_rate', 'control_rate')),
        GroupSpec(GraphParams),
        GroupSpec(TrajectoryNodeParams),
        GroupSpec(VizParams, runtime=('marker_rate',)),
    ),
    'smc_nn_controller_node': (
        GroupSpec(GraphParams),
        GroupSpec(ControllerNodeParams, runtime=('reference_timeout', 'reference_wait',
                                                 'state_timeout')),
        GroupSpec(SimParams, names=('physics_rate', 'control_rate')),
        GroupSpec(VehicleParams),
        *(GroupSpec(g, runtime=tuple(f.name for f in fields(g) if f.name not in FIXED))
          for g in (ControllerParams, *TUNING_GROUPS)),
    ),
    'mcap_recorder_node': (GroupSpec(RecorderParams),),
    'live_view_node': (GroupSpec(LiveViewParams),),
}


def describe(spec_: GroupSpec, f) -> 'ParameterDescriptor':  # noqa: F821
    """Return the ParameterDescriptor of one field."""
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                    ParameterType)
    m = f.metadata
    unit = f' [{m["unit"]}]' if m['unit'] else ''
    constraints = []
    if m['choices']:
        constraints.append('one of: ' + ', '.join(m['choices']))
    if m['min'] is not None or m['max'] is not None:
        constraints.append(f'range [{m["min"]}, {m["max"]}]')
    descriptor = ParameterDescriptor(
        name=spec_.name_of(f.name), description=m['doc'] + unit,
        additional_constraints='; '.join(constraints),
        read_only=f.name not in spec_.runtime)
    if isinstance(f.default, tuple):
        descriptor.type = ParameterType.PARAMETER_STRING_ARRAY
    bounded = m['min'] is not None and m['max'] is not None
    if bounded and isinstance(f.default, int) and not isinstance(f.default, bool):
        descriptor.integer_range = [IntegerRange(
            from_value=int(m['min']), to_value=int(m['max']), step=0)]
    elif bounded and isinstance(f.default, float):
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(m['min']), to_value=float(m['max']), step=0.0)]
    return descriptor


def _declare(node, spec_: GroupSpec, f, default: Any = None) -> Any:
    """
    Declare one parameter and return its value; a bad override raises ParameterError.

    ``default``: the value when none is given (None: the field's; a preset's otherwise).
    """
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                                  ParameterUninitializedException)
    from rclpy.parameter import Parameter
    name = spec_.name_of(f.name)
    if node.has_parameter(name):  # declared before the others (vehicle.preset)
        return node.get_parameter(name).value
    descriptor = describe(spec_, f)
    given = f.default if default is None else default
    # rclpy types an empty list as a byte array: a string list is declared by its type.
    default = Parameter.Type.STRING_ARRAY if given == () else given
    try:
        value = node.declare_parameter(name, default, descriptor).value
        return given if value is None else value  # a list not given stays uninitialized
    except ParameterUninitializedException:
        return f.default
    except (InvalidParameterTypeException, InvalidParameterValueException):
        pass
    # rclpy refused the override (type or range): read it untyped, so the dataclass gives
    # the reason (and an integer for a float field is simply taken as that float).
    raw = node.declare_parameter(name, given, ParameterDescriptor(dynamic_typing=True)).value
    node.undeclare_parameter(name)
    value = check_value(spec_.group, f.name, f.metadata, f.default, raw)
    return node.declare_parameter(name, value, descriptor, ignore_override=True).value


def preset_defaults(node, specs: Sequence[GroupSpec]) -> Dict[str, Dict[str, Any]]:
    """
    Return the defaults ``vehicle.preset`` sets, declaring it first (when the node has it).

    The preset's values (:func:`quad_smc_nn.core.scenario.preset_sections`) become the
    declared defaults of its groups, so a value given at start still overrides them.
    """
    vehicle = next((s for s in specs if s.cls is VehicleParams), None)
    if vehicle is None:
        return {}
    name = _declare(node, vehicle, VehicleParams.__dataclass_fields__['preset'])
    VehicleParams().updated(preset=name)  # an unknown preset: one line
    return preset_sections(name)


def overridden(node) -> frozenset:
    """
    Return the names of the parameters given to ``node`` (``-p``, ``--params-file``).

    rclpy keeps them in ``Node._parameter_overrides`` (no public accessor in Jazzy);
    test_ros_params.py starts a node with an old name and fails if this stops seeing it.
    """
    return frozenset(node._parameter_overrides)


class LiveParameters:
    """
    A node's parameter groups: declared, validated, and kept current at runtime.

    ``values[group]`` is the validated dataclass. ``on_change[group]`` (optional) is
    called with the new dataclass after a successful ``set_parameters``; a change
    that fails validation is refused with the ParameterError message as the reason.
    """

    def __init__(self, node, specs: Sequence[GroupSpec],
                 on_change: Optional[Dict[str, Callable[[ParamGroup], None]]] = None):
        self.node, self.specs = node, {}
        self.on_change = dict(on_change or {})
        self.values: Dict[str, ParamGroup] = {}
        self._fields: Dict[str, Tuple[str, Any]] = {}  # ROS name -> (group, field)
        self.defaults = preset_defaults(node, specs)
        for s in specs:
            self.declare(s)
        self._pending: Dict[str, ParamGroup] = {}
        node.add_pre_set_parameters_callback(self._coerce)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    def declare(self, s: GroupSpec) -> ParamGroup:
        """Declare one more group and return its value; an old name given is refused."""
        given = overridden(self.node)
        for old, new in s.cls.RENAMED.items():
            if s.name_of(old) in given:
                raise ParameterError(f'{s.name_of(old)} is now {new} (a group of parameters '
                                     'per controller)')
        own = self.defaults.get(s.group, {})
        declared = {f.name: _declare(self.node, s, f, own.get(f.name)) for f in s.fields()}
        # Known to the set callbacks from now on (declaring calls them, for their own checks).
        self._fields.update({s.name_of(f.name): (s.group, f) for f in s.fields()})
        self.specs[s.group] = s
        self.values[s.group] = s.cls.from_mapping(declared)
        return self.values[s.group]

    def __getitem__(self, group: str) -> ParamGroup:
        return self.values[group]

    def _split(self, parameters) -> Dict[str, Dict[str, Any]]:
        changes: Dict[str, Dict[str, Any]] = {}
        for p in parameters:
            if p.name in self._fields:
                group, f = self._fields[p.name]
                value = p.value
                changes.setdefault(group, {})[f.name] = (
                    tuple(value) if isinstance(f.default, tuple) else value)
        return changes

    def _coerce(self, parameters):
        """Pre-set: an integer for a float field is that float (as the YAML loader does)."""
        from rclpy.parameter import Parameter
        out = []
        for p in parameters:
            f = self._fields.get(p.name, (None, None))[1]
            if (f is not None and isinstance(f.default, float)
                    and p.type_ == Parameter.Type.INTEGER):
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            out.append(p)
        return out

    def _validate(self, parameters):
        from rcl_interfaces.msg import SetParametersResult
        pending = {}
        for group, changes in self._split(parameters).items():
            try:
                pending[group] = self.values[group].updated(**changes)
            except ParameterError as error:
                self.node.get_logger().warning(f'set_parameters refused: {error}')
                return SetParametersResult(successful=False, reason=str(error))
        self._pending = pending
        return SetParametersResult(successful=True)

    def _apply(self, parameters):
        pending, self._pending = self._pending, {}
        for group, value in pending.items():
            old, self.values[group] = self.values[group], value
            changed = sorted(k for k, v in value.as_dict().items() if old.as_dict()[k] != v)
            if changed:
                spec_ = self.specs[group]
                self.node.get_logger().info(
                    'parameters changed: ' + ', '.join(
                        f'{spec_.name_of(k)}={getattr(value, k)!r}' for k in changed))
            callback = self.on_change.get(group)
            if callback is not None:
                callback(value)


def yaml_scalar(value) -> str:
    """Return a value as ROS 2 reads a parameter on the command line or in YAML."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    if isinstance(value, float):
        text = repr(value)
        mantissa, e, exponent = text.partition('e')
        if '.' not in mantissa and math.isfinite(value):
            text = mantissa + '.0' + e + exponent
        return text
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(yaml_scalar(v) for v in value) + ']'
    return str(value)


def ros_args(params: Mapping[str, Any]) -> list:
    """Return ``--ros-args -p name:=value ...`` of a mapping (a str passes through as is)."""
    args = ['--ros-args']
    for name, value in params.items():
        args += ['-p', f'{name}:={value if isinstance(value, str) else yaml_scalar(value)}']
    return args


def default_yaml(node_groups: Iterable[GroupSpec], node: str = '/**') -> str:
    """Return the ``--params-file`` YAML with every declared parameter at its default."""
    lines = [f'{node}:', '  ros__parameters:']
    for s in node_groups:
        indent = '      ' if s.group else '    '
        if s.group:
            lines.append(f'    {s.group}:')
        for f in s.fields():
            m = f.metadata
            notes = [m['doc'] + (f' [{m["unit"]}]' if m['unit'] else '')]
            if m['choices']:
                notes.append('one of ' + ', '.join(m['choices']))
            if m['min'] is not None or m['max'] is not None:
                notes.append(f'range [{m["min"]}, {m["max"]}]')
            if f.name in s.runtime:
                notes.append('settable at runtime')
            lines.append(f'{indent}{f.name}: {yaml_scalar(f.default)}  # {"; ".join(notes)}')
    return '\n'.join(lines) + '\n'


def default_args(args: Optional[Sequence[str]], **defaults) -> list:
    """
    Return argv with ``--ros-args -p name:=value`` defaults placed first.

    Later ``-p`` and ``--params-file`` arguments override them, so they are defaults
    and not overrides (``use_sim_time`` for the nodes that follow /clock).
    """
    import sys
    argv = list(sys.argv if args is None else args)
    return argv[:1] + ros_args({k: yaml_scalar(v) for k, v in defaults.items()}) + ['--'] + \
        argv[1:]
