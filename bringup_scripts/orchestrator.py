"""
Bring the graph up, fly one scenario, stop it in order, check the bag.

No launch system: the recorder and the three nodes are child processes
(:class:`quad_smc_nn.supervisor.Supervisor`) in a domain of their own with
LOCALHOST discovery. An rclpy observer in this process waits for the graph to be
connected (a condition, not a sleep) and follows sim time on /clock for the
progress bar. The flight ends when the sim reaches ``sim.duration`` and exits;
then the controller and the trajectory node get SIGINT, and the recorder last,
so that it finalizes the bag with everything the others sent.
"""

import os
import shutil
import signal
import sys
import time
from typing import Callable, Dict, List, Optional, Sequence

from bringup_scripts.bag_check import judge_flight, missing_samples
from quad_smc_nn import scenario_file
from quad_smc_nn.bag import reader, schema
from quad_smc_nn.bag.flight_log import SCENARIO_FILE
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.files import atomic_write
from quad_smc_nn.progress import Progress
from quad_smc_nn.protocols.outcome import RECORD_INCOMPLETE as INCOMPLETE
from quad_smc_nn.protocols.recording import Gap, summary_line
from quad_smc_nn.protocols.stops import install, restore, StopRule
from quad_smc_nn.ros import dds, topics
from quad_smc_nn.ros.clock_reader import DiagnosticsTimeReader
from quad_smc_nn.supervisor import LaunchError, Supervisor
import yaml

PACKAGE = 'quad_smc_nn'
RECORDER, TRAJECTORY, CONTROLLER, SIM = ('mcap_recorder_node', 'trajectory_node',
                                         'smc_nn_controller_node', 'quad_sim_node')
LIVE = 'live_view_node'  # an observer: started first, stopped last, its fate not the flight's
SERVING = 'serving the graph to Foxglove at '  # the live view's line once it listens
# Topics the recorder must have subscribed before the sim may start flying.
EARLY_TOPICS = (topics.REFERENCE, topics.COMMAND, topics.TELEMETRY)
# Streams for viewers, whose writers keep their newest only (topics.qos): a gap there is
# said, but the flight's record is complete without them.
VIEWER_TOPICS = (topics.PATH, topics.MARKERS)
FLIGHT_NODES = (SIM, CONTROLLER, TRAJECTORY)
# Publishers first (the controller and the trajectory node together), the recorder last.
STOP_ORDER = (SIM, (CONTROLLER, TRAJECTORY), RECORDER)


class RunError(RuntimeError):
    """The run failed: a child died, the graph never connected, the bag is bad."""


class RecordStopped(RunError):
    """Lockstep: the recorder could not go on (a full disk, killed), so the flight stopped."""


def executable(name: str) -> str:
    """Return the path of a node's executable: colcon install, this venv, or PATH."""
    try:
        from ament_index_python.packages import get_package_prefix
        candidate = os.path.join(get_package_prefix(PACKAGE), 'lib', PACKAGE, name)
        if os.access(candidate, os.X_OK):
            return candidate
    except (ImportError, LookupError, OSError, ValueError):
        pass
    candidate = os.path.join(os.path.dirname(sys.executable), name)
    if os.access(candidate, os.X_OK):
        return candidate
    found = shutil.which(name)
    if found is None:
        raise LaunchError(f'executable {name!r} not found (is the package installed? '
                          'run ./setup.sh)')
    return found


def domain_id(value: Optional[str]) -> int:
    """Return a usable ROS_DOMAIN_ID (0-101), or raise LaunchError with a one-line reason."""
    if value is None or value == '':
        return 1 + os.getpid() % 101
    try:
        number = int(value)
    except ValueError:
        raise LaunchError(f'ROS_DOMAIN_ID {value!r} is not an integer in 0-101') from None
    if not 0 <= number <= 101:
        raise LaunchError(f'ROS_DOMAIN_ID {number} is outside 0-101 (the range that keeps '
                          'DDS ports valid on one machine)')
    return number


def graph_env(domain: int) -> Dict[str, str]:
    """Return the children's environment: own domain, LOCALHOST unless set, DDS profile."""
    return dds.graph_env(domain, force_localhost=False)


def node_parameters(scenario: Scenario, time_mode: str, realtime_priority: int = 0,
                    writer_history: Optional[float] = None) -> Dict[str, Dict]:
    """Return each node's ``ros__parameters`` for a scenario (nested by group)."""
    graph = {'time_mode': time_mode, 'realtime_priority': realtime_priority}
    if writer_history is not None:
        graph['writer_history'] = writer_history
    sim = scenario.sim.as_dict()
    return {
        SIM: {'graph': graph, 'sim': sim, 'vehicle': scenario.vehicle.as_dict(),
              'disturbance': scenario.disturbance.as_dict(),
              'sim_node': {'on_finish': 'exit', 'wait_for_subscribers': 2,
                           'wait_for_recorder': True, 'command_source': CONTROLLER}},
        TRAJECTORY: {'use_sim_time': True, 'trajectory': scenario.trajectory.as_dict(),
                     'sim': sim, 'graph': graph},
        CONTROLLER: {'use_sim_time': True, 'graph': graph, 'sim': sim,
                     'vehicle': scenario.vehicle.as_dict(),
                     'controller': scenario.controller.as_dict(),
                     scenario.tuning.GROUP: scenario.tuning.as_dict(),
                     'controller_node': {'reference_source': TRAJECTORY}},
    }


def check_free_space(scenarios: Sequence[Scenario], out_dir: str, time_mode: str) -> None:
    """Raise LaunchError (one line) if the disk under ``out_dir`` cannot hold the bags."""
    from quad_smc_nn.bag.writer import estimated_size
    need = sum(estimated_size(s.sim.duration, s.sim.control_rate, s.sim.physics_rate,
                              time_mode == 'realtime') for s in scenarios)
    folder = os.path.abspath(out_dir)
    while not os.path.isdir(folder):
        folder = os.path.dirname(folder)
    free = shutil.disk_usage(folder).free
    if free < need:
        what = 'bags of this study need' if len(scenarios) > 1 else 'bag of this run needs'
        raise LaunchError(f'{folder} has {free / 1e6:.1f} MB free and the {what} about '
                          f'{need / 1e6:.1f} MB; free some, choose another --out, or go on '
                          'anyway with --no-space-check')


class Observer:
    """
    An rclpy node in its own context: graph introspection and sim time, never spun.

    The graph queries read the DDS discovery cache, and the sim time is the stamp of
    the newest /diagnostics (1 Hz, each stamped in sim time), taken only when asked:
    the orchestrator reads no /clock (a spinning /clock observer took a fifth of the
    graph's CPU; a keep-last-1 /clock reader still cost its middleware 30 us and the
    sim one more send per control cycle in lockstep).
    """

    def __init__(self, domain: int):
        import rclpy
        self._rclpy = rclpy
        dds.use_profile(os.environ)  # this process's participant too (before its first init)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self._clock = DiagnosticsTimeReader(self.context, 'quad_bringup_observer')
        self.node = self._clock.node

    @property
    def sim_time(self) -> float:
        """Return the latest sim time reported on /diagnostics (s), 0 before the first."""
        return self._clock.now() * 1e-9

    def subscribers(self, topic: str) -> List[str]:
        """Return the node names subscribed to ``topic``."""
        return [i.node_name for i in self.node.get_subscriptions_info_by_topic(topic)]

    def close(self):
        """Destroy the node and shut the context down."""
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


def _affinity(pid: int) -> Optional[List[int]]:
    """Return the CPUs a process may run on, None if it is gone."""
    try:
        return sorted(os.sched_getaffinity(pid))
    except OSError:
        return None


class Stopped(Exception):
    """SIGINT or SIGTERM reached the orchestrator (``signum`` says which)."""

    def __init__(self, message: str = '', signum: int = signal.SIGINT):
        super().__init__(message, signum)  # both in args: it crosses a process pool
        self.message, self.signum = message, signum

    def __str__(self) -> str:
        return self.message


class Run:
    """One flight of one scenario through the graph, recorded to ``out_dir/bag``."""

    def __init__(self, scenario: Scenario, out_dir: str, time_mode: str = 'lockstep',
                 domain: Optional[int] = None, progress: bool = True,
                 connect_timeout: float = 60.0, realtime_priority: int = 0,
                 cpus: Optional[Sequence[int]] = None, writer_history: Optional[float] = None,
                 stops: Optional[StopRule] = None, live=None,
                 on_live: Callable[[str], None] = lambda url: None):
        self.scenario, self.out_dir, self.time_mode = scenario, out_dir, time_mode
        self.cpus = sorted(cpus) if cpus else None  # the graph's processes run on these only
        self.realtime_priority, self.writer_history = realtime_priority, writer_history
        self.domain = domain_id(os.environ.get('ROS_DOMAIN_ID')) if domain is None else domain
        self.progress, self.connect_timeout = progress, connect_timeout
        self.bag_dir = os.path.join(out_dir, 'bag')
        self.log_dir = os.path.join(out_dir, 'logs')
        # The command's stop rule (its handlers record SIGINT and SIGTERM); None: this Run
        # makes one and routes the signals to it while it runs.
        self.stops, self._own_stops = stops or StopRule(), stops is None
        self.wall_time = 0.0
        self.live, self.on_live = live, on_live  # live: (host, port) of a live view, or None

    def _wall_limit(self) -> float:
        duration = self.scenario.sim.duration
        if self.time_mode == 'realtime':
            return 2.0 * duration + 30.0
        return 30.0 + 10.0 * duration  # lockstep: even a real-time factor of 0.1 passes

    def _write_params(self) -> Dict[str, str]:
        params_dir = os.path.join(self.out_dir, 'params')
        os.makedirs(params_dir, exist_ok=True)
        paths = {}
        values_by_node = node_parameters(self.scenario, self.time_mode, self.realtime_priority,
                                         self.writer_history)
        for node, values in values_by_node.items():
            paths[node] = os.path.join(params_dir, f'{node}.yaml')
            atomic_write(paths[node], yaml.safe_dump({node: {'ros__parameters': values}},
                                                     sort_keys=False))
        return paths

    def _check_children(self, supervisor: Supervisor, allowed=()):
        for child in supervisor.dead():
            if child.name in allowed and child.returncode() == 0:
                continue
            if child.name == LIVE:  # an observer: the flight flies on without it
                continue
            if child.name == RECORDER:
                if self.time_mode == 'realtime':  # an observer: the flight flies on
                    continue
                code = child.returncode()
                how = (f'was killed by {signal.Signals(-code).name}' if code < 0
                       else f'exited with code {code}')
                raise RecordStopped(f'the recorder {how}, so the flight was stopped '
                                    '(lockstep waits for its recorder)')
            raise RunError(child.describe())
        if self.stops.requested:
            raise Stopped()

    def _wait(self, supervisor, condition, what: str, timeout: float, allowed=()):
        deadline = time.monotonic() + timeout
        while not condition():
            self._check_children(supervisor, allowed)
            if time.monotonic() > deadline:
                raise RunError(f'timed out after {timeout:g} s waiting for {what}')
            time.sleep(0.02)

    def _start_live(self, supervisor: Supervisor) -> None:
        """Start the live view; once it listens, hand its URL on; LaunchError if it cannot."""
        host, port = self.live
        live = supervisor.start(LIVE, [executable(LIVE), '--ros-args', '-p',
                                       f'live_view.host:={host}', '-p',
                                       f'live_view.port:={port}'])
        deadline = time.monotonic() + self.connect_timeout
        while True:
            said = [line for line in list(live.tail) if SERVING in line]
            if said:
                self.on_live(said[-1].split(SERVING, 1)[1].split()[0])
                return
            if live.returncode() is not None:
                last = ([line for line in live.tail if line.strip()] or ['(nothing said)'])[-1]
                raise LaunchError(f'the live view did not start: {last.split("]: ")[-1]}')
            if time.monotonic() > deadline:
                raise LaunchError(f'the live view did not listen within '
                                  f'{self.connect_timeout:g} s')
            time.sleep(0.02)

    def execute(self) -> Dict:
        """Fly; return a dict with the bag path, wall time and checks; raise on failure."""
        if os.path.exists(self.bag_dir):
            raise LaunchError(f'{self.bag_dir} exists: choose another --out')
        os.makedirs(self.out_dir, exist_ok=True)
        params = self._write_params()
        argv = {name: [executable(name)] for name in (RECORDER, TRAJECTORY, CONTROLLER, SIM)}
        supervisor = Supervisor(graph_env(self.domain), self.log_dir)
        previous = install(self.stops) if self._own_stops else {}
        observer = None
        failure: Optional[BaseException] = None
        start = time.monotonic()
        own_cpus = os.sched_getaffinity(0)
        sim_cpus = None
        try:
            if self.cpus:  # inherited by every process started from this thread from now on
                os.sched_setaffinity(0, self.cpus)
            observer = Observer(self.domain)
            if self.live is not None:
                self._start_live(supervisor)
            supervisor.start(RECORDER, argv[RECORDER] + [
                '--ros-args', '-p', f'output:={self.bag_dir}', '-p', 'discovery_period:=0.05',
                '-p', f'on_write_error:={"stop" if self.time_mode == "lockstep" else "continue"}'])
            for name in (TRAJECTORY, CONTROLLER):
                supervisor.start(name, argv[name] + ['--ros-args', '--params-file',
                                                     params[name]])
            self._wait(supervisor, lambda: all(RECORDER in observer.subscribers(t)
                                               for t in EARLY_TOPICS),
                       'the recorder to subscribe to the controller and the reference',
                       self.connect_timeout)
            sim = supervisor.start(SIM, argv[SIM] + ['--ros-args', '--params-file', params[SIM]])
            sim_cpus = _affinity(sim.process.pid) if self.cpus else None
            self._fly(supervisor, observer)
        except (RunError, LaunchError, Stopped) as error:
            failure = error
        finally:
            codes = supervisor.stop(STOP_ORDER[1:] if failure is None else STOP_ORDER,
                                    hurry=lambda: self.stops.hurried)
            if observer is not None:
                observer.close()
            os.sched_setaffinity(0, own_cpus)
            self.wall_time = time.monotonic() - start
        try:
            return self._outcome(failure, supervisor, codes, sim_cpus)
        finally:
            restore(previous)

    def _outcome(self, failure, supervisor, codes, sim_cpus) -> Dict:
        """Check the bag after the flight; return the result, or raise what the run was."""
        result = {'bag': self.bag_dir, 'wall_time': self.wall_time, 'domain': self.domain,
                  'exit_codes': codes, 'logs': self.log_dir,
                  'cpus': sim_cpus}  # the sim's CPUs (the graph's) if pinned, else None
        if failure is None and not self.stops.requested:
            result['bag_check'] = self.check_bag(complete=True)
            if not self.stops.requested:  # a stop during the check: said below
                result['flight'] = judge_flight(self.bag_dir, self.scenario)  # None: it flew
                result['record'] = self._record(supervisor, codes, result['bag_check'])
                return result
        if failure is None or self.stops.requested:
            failure = Stopped()
        try:
            self.check_bag(complete=False)
            state = f'the bag in {self.bag_dir} is finalized'
        except (RunError, schema.BagError, OSError) as error:
            state = f'bag: {error}'
        if isinstance(failure, Stopped):
            raise Stopped(state, self.stops.signum) from None
        if isinstance(failure, RecordStopped):
            record = _record_of(self.bag_dir)
            why = (f'the writing stopped ({record["write_error"]}): '
                   if record and record['write_error'] else '')
            raise RecordStopped(f'{why}{failure}; {state}; logs: {self.log_dir}')
        raise RunError(f'{failure}\n{state}; logs: {self.log_dir}')

    def _record(self, supervisor, codes, check) -> Dict:
        """Return whether the record is complete and, if not, the one line that says why."""
        problems = []
        if codes.get(RECORDER) not in (0, INCOMPLETE):
            problems.append(supervisor.children[RECORDER].describe(lines=2))
        if not check['finalized']:
            problems.append(f'the bag is not finalized: its {check["message_count"]} complete '
                            'messages are readable')
        record = check.get('record')
        gaps = [Gap(g['topic'], g['missing'], _ns(g['after_s']), _ns(g['before_s']),
                    g['cause'], bool(g.get('to_end')), g.get('writer', ''))
                for g in (record or {}).get('gaps', ())]
        # The flight's streams: those of its nodes (a writer not named: counted too).
        flight = [g for g in gaps if g.topic not in VIEWER_TOPICS
                  and (not g.writer or g.writer in FLIGHT_NODES)]
        if flight:
            problems.append(summary_line(flight))
        others = [g for g in gaps if g not in flight]
        notes = [f'{summary_line(others).replace("the record is incomplete: ", "")}: of '
                 'viewer streams or foreign writers, which keep only their newest (the '
                 'record of the flight does not count them)'] if others else []
        if record is not None and record['write_error']:
            problems.append(f'the writing stopped ({record["write_error"]}); the bag holds '
                            f'the {check["message_count"]:,} messages before it'
                            + ('; the flight flew on to its end unrecorded'
                               if self.time_mode == 'realtime' else ''))
        if check.get('missing') and (record is None or record['complete']
                                     or record['write_error']):
            # (a gap the recorder counted is said above; this one it could not know of)
            problems.append('the bag lacks samples: ' + '; '.join(check['missing']))
        return {'complete': not problems, 'problems': problems, 'notes': notes}

    def _fly(self, supervisor: Supervisor, observer: Observer):
        duration = self.scenario.sim.duration
        bar = Progress(duration, f'{self.scenario.name} ({self.time_mode})', ' s sim') if (
            self.progress) else None
        deadline = time.monotonic() + self._wall_limit()
        sim = supervisor.children[SIM]
        while sim.returncode() is None:
            # The sim may end the flight (exit 0) between the loop's test and this look.
            self._check_children(supervisor, allowed=(SIM,))
            if time.monotonic() > deadline:
                raise RunError(f'the flight did not finish within {self._wall_limit():g} s wall '
                               f'(sim time {observer.sim_time:.2f} of {duration:g} s)')
            if bar:
                bar.update(observer.sim_time)
            time.sleep(0.05)
        if bar:
            bar.update(duration)
            bar.close()
        self._check_children(supervisor, allowed=(SIM,))

    def check_bag(self, complete: bool) -> Dict:
        """
        Check that the bag is readable and, after a full flight, which samples it holds.

        Writes the scenario beside it (whole or not at all). A bag that lacks samples
        (``missing``) or is not finalized is a record incomplete, not a failed flight.
        """
        if not os.path.isdir(self.bag_dir):
            raise RunError(f'no bag was written in {self.bag_dir}')
        try:
            scenario_file.write(self.scenario, os.path.join(self.bag_dir, SCENARIO_FILE),
                                topics.CONVENTIONS)
        except OSError as error:
            raise RunError(f'{SCENARIO_FILE} could not be written beside the bag: '
                           f'{error}') from None
        info = reader.summary(self.bag_dir)
        if not complete and not info.get('finalized'):
            raise RunError(f'{self.bag_dir} was not finalized (a crashed recorder); its '
                           f'{info["message_count"]} complete messages are readable')
        counts = {t: v['count'] for t, v in info['topics'].items()}
        result = {'finalized': bool(info.get('finalized')), 'counts': counts,
                  'message_count': info['message_count'], 'record': info.get('record'),
                  'expected_samples': int(round(self.scenario.sim.duration
                                                * self.scenario.sim.control_rate)) + 1}
        if complete:
            result['samples'], result['missing'] = missing_samples(
                self.bag_dir, self.scenario.sim, self.time_mode)
        return result


def _record_of(bag_dir: str) -> Optional[Dict]:
    """Return the bag's record of completeness, None if it has none or is unreadable."""
    try:
        return reader.record(bag_dir)
    except (schema.BagError, OSError):
        return None


def _ns(seconds: Optional[float]) -> Optional[int]:
    return None if seconds is None else int(round(seconds * 1e9))
