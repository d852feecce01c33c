"""
ROS parameters from the ParamGroup tables: declare, read back, validate, update live.

Every field of a :class:`quad_smc_nn.params.ParamGroup` becomes the ROS parameter
``<group>.<field>`` (``vehicle.mass``, ``controller.kind``) with a descriptor built
from the field's metadata: the doc and unit in the description, a
FloatingPointRange or IntegerRange from its bounds, the choices in
additional_constraints, and read_only unless the node can apply a change while it
runs. Values are always validated by the dataclass, so a ParameterError message is
the one-line reason a node gives, at start-up and for ``set_parameters``.
The node-level groups below (time mode, timeouts) are declared the same way.
"""

from dataclasses import dataclass, fields
import math
import os
import signal
import sys
from typing import Any, Callable, Dict, Iterable, NamedTuple, Optional, Sequence, Tuple

from quad_smc_nn.params import check_value, ParameterError, ParamGroup, spec

TIME_MODES = ('lockstep', 'realtime')
ACK_TIMEOUT = 5.0  # s: at exit, how long a publisher waits for its readers to acknowledge


@dataclass(frozen=True)
class GraphParams(ParamGroup):
    """What every node of one graph must agree on."""

    GROUP = 'graph'
    time_mode: str = spec('lockstep', '', 'lockstep: the sim steps once the command for the '
                          'current state arrives; realtime: physics paced by the wall clock',
                          choices=TIME_MODES)
    realtime_priority: int = spec(0, '', 'SCHED_FIFO priority (1-98) of every thread of the '
                                  'node, as real-time control loops run; 0: the default '
                                  'scheduler. Needs CAP_SYS_NICE or root: refused, the node '
                                  'warns once and runs on', 0, 98)


@dataclass(frozen=True)
class SimNodeParams(ParamGroup):
    """quad_sim_node's own behaviour (not the physics)."""

    GROUP = 'sim_node'
    lockstep_timeout: float = spec(1.0, 's (wall)', 'lockstep: warn (once per stall) when the '
                                   'command for the current state is this late', 0.01, 3600.0)
    lockstep_on_timeout: str = spec('wait', '', 'lockstep, after the timeout: keep waiting, or '
                                    'hold the last command and step on', choices=('wait', 'hold'))
    command_timeout: float = spec(0.5, 's (sim)', 'no valid command for this long: motors to '
                                  'idle (0 rad/s)', 0.001, 3600.0)
    wait_for_subscribers: int = spec(1, '', 'start once /quad/odom has this many matched '
                                     'subscribers (2: a controller and a recorder)', 1, 100)
    wait_for_recorder: bool = spec(False, '', 'also start only once mcap_recorder_node '
                                   'subscribes /quad/odom, /quad/control_inputs and '
                                   '/quad/disturbance')
    wait_for_reference: bool = spec(True, '', 'start only once /quad/reference has a publisher '
                                    '(besides a matched controller)')
    path_rate: float = spec(10.0, 'Hz (sim)', 'rate of /quad/path', 0.1, 100.0)
    path_length: int = spec(300, '', 'poses kept in /quad/path (oldest dropped)', 1, 100000)
    on_finish: str = spec('stay', '', 'at sim.duration: stay alive (stopped) or exit with code 0',
                          choices=('stay', 'exit'))


@dataclass(frozen=True)
class ControllerNodeParams(ParamGroup):
    """smc_nn_controller_node's handling of late or missing inputs."""

    GROUP = 'controller_node'
    reference_timeout: float = spec(0.1, 's (sim)', 'realtime: a reference older than this '
                                    'than the state is stale (hold position)', 0.0, 3600.0)
    reference_wait: float = spec(2.0, 's (wall)', 'lockstep: wait this long for the reference '
                                 'of the state, then hold position', 0.01, 3600.0)
    state_timeout: float = spec(0.1, 's (sim)', 'a state older than this (against /clock) is '
                                'stale: no command, and say so', 0.0, 3600.0)


class GroupSpec(NamedTuple):
    """One group as a node declares it: which fields, and which of them may change live."""

    cls: type
    names: Optional[Tuple[str, ...]] = None  # None: every field
    runtime: Tuple[str, ...] = ()

    @property
    def group(self) -> str:
        """Return the ROS parameter prefix."""
        return self.cls.GROUP

    def fields(self):
        """Yield the dataclass fields this node declares."""
        for f in fields(self.cls):
            if self.names is None or f.name in self.names:
                yield f


def describe(spec_: GroupSpec, f) -> 'ParameterDescriptor':  # noqa: F821
    """Return the ParameterDescriptor of one field."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    m = f.metadata
    unit = f' [{m["unit"]}]' if m['unit'] else ''
    constraints = []
    if m['choices']:
        constraints.append('one of: ' + ', '.join(m['choices']))
    if m['min'] is not None or m['max'] is not None:
        constraints.append(f'range [{m["min"]}, {m["max"]}]')
    descriptor = ParameterDescriptor(
        name=f'{spec_.group}.{f.name}', description=m['doc'] + unit,
        additional_constraints='; '.join(constraints),
        read_only=f.name not in spec_.runtime)
    bounded = m['min'] is not None and m['max'] is not None
    if bounded and isinstance(f.default, int) and not isinstance(f.default, bool):
        descriptor.integer_range = [IntegerRange(
            from_value=int(m['min']), to_value=int(m['max']), step=0)]
    elif bounded and isinstance(f.default, float):
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(m['min']), to_value=float(m['max']), step=0.0)]
    return descriptor


def _declare(node, spec_: GroupSpec, f) -> Any:
    """Declare one parameter and return its value; a bad override raises ParameterError."""
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    name = f'{spec_.group}.{f.name}'
    descriptor = describe(spec_, f)
    try:
        return node.declare_parameter(name, f.default, descriptor).value
    except (InvalidParameterTypeException, InvalidParameterValueException):
        pass
    # rclpy refused the override (type or range): read it untyped, so the dataclass gives
    # the reason (and an integer for a float field is simply taken as that float).
    raw = node.declare_parameter(name, f.default, ParameterDescriptor(dynamic_typing=True)).value
    node.undeclare_parameter(name)
    value = check_value(spec_.group, f.name, f.metadata, f.default, raw)
    return node.declare_parameter(name, value, descriptor, ignore_override=True).value


class LiveParameters:
    """
    A node's parameter groups: declared, validated, and kept current at runtime.

    ``values[group]`` is the validated dataclass. ``on_change[group]`` (optional) is
    called with the new dataclass after a successful ``set_parameters``; a change
    that fails validation is refused with the ParameterError message as the reason.
    """

    def __init__(self, node, specs: Sequence[GroupSpec],
                 on_change: Optional[Dict[str, Callable[[ParamGroup], None]]] = None):
        self.node, self.specs = node, {s.group: s for s in specs}
        self.on_change = dict(on_change or {})
        self.values: Dict[str, ParamGroup] = {}
        for s in specs:
            declared = {f.name: _declare(node, s, f) for f in s.fields()}
            self.values[s.group] = s.cls.from_mapping(declared)
        self._pending: Dict[str, ParamGroup] = {}
        node.add_pre_set_parameters_callback(self._coerce)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    def __getitem__(self, group: str) -> ParamGroup:
        return self.values[group]

    def _split(self, parameters) -> Dict[str, Dict[str, Any]]:
        changes: Dict[str, Dict[str, Any]] = {}
        for p in parameters:
            group, _, name = p.name.partition('.')
            if group in self.specs:
                changes.setdefault(group, {})[name] = p.value
        return changes

    def _coerce(self, parameters):
        """Pre-set: an integer for a float field is that float (as the YAML loader does)."""
        from rclpy.parameter import Parameter
        out = []
        for p in parameters:
            group, _, name = p.name.partition('.')
            f = self.specs[group].cls.__dataclass_fields__.get(name) if group in self.specs \
                else None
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
                self.node.get_logger().info(
                    'parameters changed: ' + ', '.join(
                        f'{group}.{k}={getattr(value, k)!r}' for k in changed))
            callback = self.on_change.get(group)
            if callback is not None:
                callback(value)


def _yaml_scalar(value) -> str:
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
    return str(value)


def default_yaml(node_groups: Iterable[GroupSpec], node: str = '/**') -> str:
    """Return the ``--params-file`` YAML with every declared parameter at its default."""
    lines = [f'{node}:', '  ros__parameters:']
    for s in node_groups:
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
            lines.append(f'      {f.name}: {_yaml_scalar(f.default)}  # {"; ".join(notes)}')
    return '\n'.join(lines) + '\n'


def parameter_table(node_groups: Iterable[GroupSpec]) -> str:
    """Return a Markdown table of the parameters (for docs/graph.md)."""
    rows = ['| parameter | default | unit | range / choices | runtime | meaning |',
            '| --- | --- | --- | --- | --- | --- |']
    for s in node_groups:
        for f in s.fields():
            m = f.metadata
            limits = ', '.join(m['choices']) if m['choices'] else (
                f'[{m["min"]}, {m["max"]}]' if m['min'] is not None else '')
            rows.append(f'| `{s.group}.{f.name}` | `{_yaml_scalar(f.default)}` | {m["unit"]} '
                        f'| {limits} | {"yes" if f.name in s.runtime else ""} | {m["doc"]} |')
    return '\n'.join(rows) + '\n'


def default_args(args: Optional[Sequence[str]], **defaults) -> list:
    """
    Return argv with ``--ros-args -p name:=value`` defaults placed first.

    Later ``-p`` and ``--params-file`` arguments override them, so they are defaults
    and not overrides (``use_sim_time`` for the nodes that follow /clock).
    """
    argv = list(sys.argv if args is None else args)
    head = ['--ros-args']
    for name, value in defaults.items():
        head += ['-p', f'{name}:={_yaml_scalar(value)}']
    return argv[:1] + head + ['--'] + argv[1:]


def make_executor(context=None):
    """Return rclpy's EventsExecutor (measured faster here), or a SingleThreadedExecutor."""
    try:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    except ImportError:  # an rclpy without the experimental executor
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=context)


def set_fifo_priority(priority: int) -> Optional[str]:
    """
    Run every thread of this process under SCHED_FIFO at ``priority``; return the error, if any.

    Threads started later (the sim's physics thread) inherit it from their creator.
    """
    try:
        param = os.sched_param(priority)
        for tid in sorted(os.listdir('/proc/self/task')):
            try:
                os.sched_setscheduler(int(tid), os.SCHED_FIFO, param)
            except ProcessLookupError:
                continue  # the thread ended meanwhile
    except (OSError, AttributeError, ValueError) as error:
        return str(error)
    return None


def run_node(factory: Callable[[], Any], name: str, args=None, **defaults) -> int:
    """
    Run a node in the canonical main() style: init, build, spin, clean up; return the exit code.

    A ParameterError while the node is built is logged as one line and gives 2. The
    node may have a ``done`` future (spinning stops when it completes) and an
    ``exit_code``. ``defaults`` are parameter defaults placed before the user's args.
    SIGINT and SIGTERM end the spin loop cleanly (our own handlers, not rclpy's,
    which would shut the context down at once): before the node is destroyed,
    every publisher waits until its readers (a recorder) acknowledged what it
    sent, so a clean stop loses nothing.
    """
    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(args=default_args(args, **defaults) if defaults else args,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    previous = {s: signal.signal(s, lambda signum, frame: stop.append(signum))
                for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        node = factory()
        executor = make_executor()
        executor.add_node(node)
        priority = getattr(node, 'realtime_priority', 0)
        if priority:
            error = set_fifo_priority(priority)
            if error:
                node.get_logger().warning(f'graph.realtime_priority {priority}: SCHED_FIFO '
                                          f'refused ({error}); the default scheduler runs on')
            else:
                node.get_logger().info(f'SCHED_FIFO priority {priority} for every thread')
        done = getattr(node, 'done', None)
        # spin_once in a loop: EventsExecutor.spin() of rclpy 7.1.6 stalls timers here.
        while rclpy.ok() and not stop and not (done is not None and done.done()):
            executor.spin_once(timeout_sec=0.1)
    except ParameterError as error:
        rclpy.logging.get_logger(name).error(str(error))
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            for publisher in node.publishers:
                try:
                    publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
                except Exception:  # noqa: B902 (a context already shut down: nothing to wait for)
                    break
            node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return getattr(node, 'exit_code', 0)
