"""
What quad_sim_node decides besides the handshake: start, end, exit, viewers, its report.

Pure rules, fed counts and times (the node reads them from the graph and its clocks):

- :func:`ready_to_start`: the flight starts once its readers and writers are there
  (``sim_node.wait_for_*``, docs/graph.md "Start");
- :class:`Flight`: its course (waiting, running, finished), the samples flown, the
  exit code, when a finished node may exit, and the lines and diagnostics it reports;
- :class:`Stepper`: the plant stepped by the rules: a valid command applied, the motors
  idled after the command timeout, the control samples counted;
- :class:`ViewerPacer`: /quad/markers at ``viz.marker_rate`` in wall time, /quad/path
  at ``sim_node.path_rate`` in sim time and at most as often in wall time.
"""

import collections
from typing import Callable, Dict, Mapping, Optional, Tuple

from quad_smc_nn.protocols import Say
from quad_smc_nn.protocols.lockstep import CommandWatch

WAITING, RUNNING, FINISHED = 'waiting for a controller', 'running', 'finished'


def ready_to_start(options, odom_readers: int, inputs_readers: int, disturbance_readers: int,
                   command_writers: int, reference_writers: int,
                   recorder_reads: Callable[[], bool]) -> bool:
    """
    Return whether the flight may start (``options``: the sim_node group).

    /quad/odom has ``wait_for_subscribers`` readers and /quad/rotor_command a writer;
    with ``wait_for_reference``, /quad/reference has a writer; with
    ``wait_for_recorder``, /quad/control_inputs and /quad/disturbance have a reader
    each and ``recorder_reads()`` (asked last: it looks the recorder up by name, so a
    viewer cannot stand in for it) says the recorder reads all three.
    """
    recorders = 1 if options.wait_for_recorder else 0
    return (odom_readers >= options.wait_for_subscribers and inputs_readers >= recorders
            and disturbance_readers >= recorders and command_writers > 0
            and (not options.wait_for_reference or reference_writers > 0)
            and (not options.wait_for_recorder or recorder_reads()))


class Flight:
    """The course of one flight of ``samples`` control samples (0: unbounded)."""

    def __init__(self, samples: int, counters: Optional[collections.Counter] = None):
        self.samples = samples
        self.counters = counters if counters is not None else collections.Counter()
        self.sample, self.exit_code = 0, 0
        self.running = self.finished = False
        self.wall_start: Optional[float] = None
        self.last_rejection = ''

    @property
    def state(self) -> str:
        """Return waiting for a controller, running or finished."""
        return FINISHED if self.finished else RUNNING if self.running else WAITING

    def start(self, now: float) -> None:
        """Start the flight at wall time ``now``."""
        self.running, self.wall_start = True, now

    def stepped(self) -> bool:
        """Count one control sample flown; return whether that was the last one."""
        self.sample += 1
        return self.over

    @property
    def over(self) -> bool:
        """Return whether every sample of a bounded flight is flown."""
        return bool(self.samples) and self.sample >= self.samples

    def rejected(self, error) -> str:
        """Count a command rejected for ``error``; return the line that says so."""
        self.counters['rejected'] += 1
        self.last_rejection = str(error)
        return (f'rotor command rejected ({self.counters["rejected"]} so far): {error}; '
                'holding the last valid one')

    def end(self, code: int) -> None:
        """End the flight early with exit ``code`` (1: it failed, 2: refused)."""
        self.exit_code, self.finished = code, True

    def may_exit(self, on_finish: str, lockstep: bool, caught_up: Callable[[], bool]) -> bool:
        """
        Return whether a finished node exits now (``sim_node.on_finish``: exit).

        Lockstep exits once its readers have all (``caught_up()``, asked last), unless
        the flight ended on a failure.
        """
        return (self.finished and on_finish == 'exit'
                and (not lockstep or bool(self.exit_code) or caught_up()))

    def wall(self, now: float) -> float:
        """Return the wall time flown by ``now`` (0 before the start)."""
        return now - self.wall_start if self.wall_start is not None else 0.0

    def finish(self, sim_time: float, now: float, latency: str, source: str,
               refused: str) -> str:
        """Finish the flight; return its last line (``latency``: the histogram's words)."""
        self.finished = True
        wall, c = self.wall(now), self.counters
        return (f'flight finished at t = {sim_time:.3f} s after {wall:.2f} s wall (real-time '
                f'factor {sim_time / max(wall, 1e-9):.2f}); commands {c["received"]}, '
                f'rejected {c["rejected"]}, ignored {c["ignored"]}, command timeouts '
                f'{c["command_timeouts"]}, lockstep waits {c["lockstep_waits"]}, overruns '
                f'{c["overruns"]}; {latency}; command source {source or "none"}, {refused}')

    def status(self, time_mode: str, sim_time: float, now: float, idle: bool, stalled: bool,
               refused: int, extra: Mapping[str, str]) -> Tuple[str, bool, Dict[str, str]]:
        """
        Return the sim's /diagnostics status: its message, whether it warns, its values.

        It warns while the motors idle (``idle``), a lockstep wait timed out (``stalled``)
        or another command source was refused (``refused``), and once a command was rejected.
        """
        values = self.diagnostics(time_mode, sim_time, now, {'motors_idle': str(idle), **extra})
        warn = bool(idle or self.counters['rejected'] or stalled or refused)
        return values['state'] + (', motors idle' if idle else ''), warn, values

    def diagnostics(self, time_mode: str, sim_time: float, now: float,
                    extra: Mapping[str, str]) -> Dict[str, str]:
        """Return the values of the sim's /diagnostics status (``extra`` appended)."""
        c, wall = self.counters, self.wall(now)
        return {
            'time_mode': time_mode, 'state': self.state,
            'sim_time': f'{sim_time:.6f}', 'wall_time': f'{wall:.3f}',
            'real_time_factor': f'{sim_time / wall:.3f}' if wall > 0 else '0',
            'samples': str(self.sample),
            'commands_received': str(c['received']), 'commands_rejected': str(c['rejected']),
            'commands_ignored': str(c['ignored']), 'last_rejection': self.last_rejection,
            'command_timeouts': str(c['command_timeouts']),
            **{k: str(c[k]) for k in ('lockstep_waits', 'lockstep_resends', 'overruns')},
            **extra}


class Stepper:
    """
    The plant (a one-world :class:`quad_smc_nn.core.plant.Quadrotor`) as the rules step it.

    :meth:`apply` a valid command, :meth:`idle_check` before a step; lockstep steps a
    :meth:`control_period` at a time, realtime a :meth:`physics_step`; either counts the
    control samples flown in ``flight``. A state no longer finite raises FlightDiverged.
    """

    def __init__(self, plant, flight: Flight, steps_per_control: int):
        self.plant, self.flight, self.steps_per_control = plant, flight, steps_per_control
        self.watch = CommandWatch(flight.counters)  # the command timeout

    def apply(self, speeds) -> Optional[Say]:
        """Command rotor speeds (rad/s); return the line to say if the motors resume."""
        self.plant.command(speeds)
        return self.watch.applied(self.plant.time)

    def idle_check(self, command_timeout: float) -> Optional[Say]:
        """Idle the motors (0 rad/s) once no command came for ``command_timeout`` s (sim)."""
        line = self.watch.look(self.plant.time, command_timeout)
        if line is not None:
            self.plant.command((0.0, 0.0, 0.0, 0.0))
        return line

    def control_period(self) -> Tuple[tuple, float]:
        """Step one control period; return the inputs flown in it and its start time."""
        inputs, t = self.plant.inputs, self.plant.time
        self.plant.step_finite(self.steps_per_control)
        self.flight.stepped()
        return inputs, t

    def physics_step(self) -> Tuple[bool, bool]:
        """Step once; return (a control instant now, the flight's last sample flown)."""
        self.plant.step_finite(1)
        control = self.plant.steps % self.steps_per_control == 0
        return control, control and self.flight.stepped()


class ViewerPacer:
    """When the viewers' topics go out: markers in wall time, the path in sim and wall time."""

    def __init__(self, marker_rate: float, path_rate: float):
        self.marker_rate, self.path_period = marker_rate, 1.0 / path_rate
        self.next_markers = 0.0  # wall
        self.next_path, self.path_sent = 0.0, -1e9  # sim, wall

    def markers_due(self, now: float) -> bool:
        """Return whether /quad/markers goes out at wall time ``now`` (rate 0: never)."""
        if not self.marker_rate or now < self.next_markers:
            return False
        self.next_markers = now + 1.0 / self.marker_rate
        return True

    def path_due(self, t: float, now: float, last: bool) -> Tuple[bool, bool]:
        """
        Return (append the pose of sim time ``t``, publish the path) at wall time ``now``.

        A pose every path period of sim time; the path (a long one costs milliseconds to
        publish) at most once per path period of wall time, and with the ``last`` sample.
        """
        if t < self.next_path - 1e-9:
            return False, False
        self.next_path += self.path_period
        if now - self.path_sent >= self.path_period or last:
            self.path_sent = now
            return True, True
        return True, False
