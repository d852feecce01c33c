"""
How each node behaves in the graph (not the physics): time mode, timeouts, recording.

Declared like the physical groups (:mod:`quad_smc_nn.core.params`): one spec per
parameter, read by the ROS declarations, the YAML files, the CLI and the docs.
"""

from dataclasses import dataclass

from quad_smc_nn.core.params import ParamGroup, spec

TIME_MODES = ('lockstep', 'realtime')


@dataclass(frozen=True)
class GraphParams(ParamGroup):
    """What every node of one graph must agree on."""

    GROUP = 'graph'
    time_mode: str = spec('realtime', '', 'realtime: physics paced by the wall clock (nodes '
                          'run by hand); lockstep: the sim steps once the command for the '
                          'current state arrives (quad_bringup and the studies set it); sim and '
                          'controller must agree', choices=TIME_MODES)
    realtime_priority: int = spec(0, '', 'SCHED_FIFO priority (1-98) of every thread of the '
                                  'node, as real-time control loops run; 0: the default '
                                  'scheduler. Needs CAP_SYS_NICE or root: refused, the node '
                                  'warns once and runs on', 0, 98)
    writer_history: float = spec(5.0, 's', 'realtime: how much of each stream its writer '
                                 'keeps for a reader that falls behind (the recorder): a '
                                 'publish never waits for a reader, and one further behind '
                                 'loses the oldest samples, which the bag counts (lockstep '
                                 'keeps all: the flight waits for its readers)', 0.01, 60.0)


@dataclass(frozen=True)
class SimNodeParams(ParamGroup):
    """quad_sim_node's own behaviour (not the physics)."""

    GROUP = 'sim_node'
    lockstep_timeout: float = spec(1.0, 's (wall)', 'lockstep: warn (once per stall) when the '
                                   'command for the current state is this late', 0.01, 3600.0)
    lockstep_on_timeout: str = spec('wait', '', 'lockstep, after the timeout: keep waiting, or '
                                    'hold the last command and step on', choices=('wait', 'hold'))
    observer_gate: int = spec(10000, 'samples', 'lockstep: every this many samples, and '
                              'before it exits, the sim waits until every reader acknowledged '
                              'its streams (a lagging recorder holds the flight, never a '
                              'writer in the middle of it)', 1, 30000)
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
    command_source: str = spec('', '', 'the node whose /quad/rotor_command the sim follows (one '
                               'source at a time); empty: the first publisher')


@dataclass(frozen=True)
class ControllerNodeParams(ParamGroup):
    """smc_nn_controller_node's handling of late or missing inputs."""

    GROUP = 'controller_node'
    reference_timeout: float = spec(0.1, 's (sim)', 'realtime: a reference older than this '
                                    'than the state is stale (hold position)', 0.0, 3600.0)
    reference_wait: float = spec(2.0, 's (wall)', 'lockstep: wait this long for the reference '
                                 'of the state, then hold position', 0.01, 3600.0)
    state_timeout: float = spec(0.1, 's (sim)', 'a state older than this (against /clock; '
                                'realtime, for 0.1 s after a stall, against the later of it '
                                'and the /clock before the stall plus the wall time since) is '
                                'stale: no command, and say so', 0.0, 3600.0)
    reference_source: str = spec('', '', 'the node whose /quad/reference the controller follows '
                                 '(one source at a time); empty: the first publisher')


@dataclass(frozen=True)
class TrajectoryNodeParams(ParamGroup):
    """trajectory_node's timing."""

    GROUP = 'trajectory_node'
    lead: float = spec(0.04, 's (sim)', 'publish each reference this long before its sample '
                       'time (at least one control period): a late or starved trajectory node '
                       'still finds the controller covered', 0.0, 0.25)
    backlog: float = spec(0.1, 's (sim)', 'after a /clock gap (the node was busy or frozen), '
                          'the references missed in the last this long are still published: '
                          'the controller answers states up to controller_node.state_timeout '
                          'old (older ones are never replayed)', 0.0, 1.0)
    poll_period: float = spec(0.002, 's (wall)', 'how often the newest /clock is read (one '
                              'wake-up per period, not one per tick: 1000 ticks per second in '
                              'realtime; every 0.02 s until the first tick); lead covers it',
                              0.0002, 0.02)


@dataclass(frozen=True)
class VizParams(ParamGroup):
    """What the nodes show a viewer (the MarkerArray on /quad/markers)."""

    GROUP = 'viz'
    marker_rate: float = spec(20.0, 'Hz (wall)', 'rate of /quad/markers in wall time (a viewer '
                              'takes 10-30 Hz); 0: no markers', 0.0, 100.0)


COMPRESSIONS = ('none', 'zstd', 'lz4')
EXECUTORS = ('single', 'events')


@dataclass(frozen=True)
class RecorderParams(ParamGroup):
    """mcap_recorder_node: where and how it records (plain names, as ros2 bag record has)."""

    GROUP = ''
    output: str = spec('', '', 'bag directory to create (required; must not exist or be empty)')
    topics: tuple = spec((), '', 'topics to record (exact names); empty: every topic')
    exclude: tuple = spec((), '', 'topics never to record (exact names)')
    compression: str = spec('none', '', 'chunk compression: none (rosbag2 default), zstd or lz4',
                            choices=COMPRESSIONS)
    chunk_size: int = spec(1 << 20, 'B', 'MCAP chunk size (a kill -9 loses the open chunk and '
                           'what is in flight)', 256, 1 << 30)
    discovery_period: float = spec(0.5, 's', 'how often to look for new topics', 0.01, 60.0)
    executor: str = spec('events', '', 'executor of the timers and parameter services: events '
                         '(EventsExecutor, less CPU) or single (SingleThreadedExecutor); '
                         'messages are taken by the recorder itself', choices=EXECUTORS)
    nice: int = spec(5, '', 'niceness added at start: a CPU weight below the flight nodes (the '
                     'recorder, with its queues, can wait when the CPU is short); 0: the '
                     'default weight', 0, 19)
    batch: bool = spec(True, '', 'SCHED_BATCH for every thread: a woken recorder thread does '
                       'not preempt a running flight node, so a burst of messages is taken '
                       'in one wake-up (its CPU share is unchanged); false: the default policy')
    poll_period: float = spec(0.01, 's (wall)', 'how often every queued message is taken and '
                              'written, all at once (a delay into the bag, not a loss: the '
                              'queues keep them)', 0.0005, 1.0)
    idle: bool = spec(True, '', 'SCHED_IDLE for every thread while the recorder keeps up: it '
                      'runs on CPU time the flight leaves and a woken flight thread preempts '
                      'it at once; once it falls behind (idle_lag) it returns to the batch '
                      'policy for the rest of the recording. Without the right to return '
                      '(CAP_SYS_NICE, as root, or RLIMIT_NICE) it stays in the batch policy')
    on_write_error: str = spec('continue', '', 'when the bag cannot be written any more (a '
                               'full disk): finalize it and go on counting what it lacks '
                               '(continue: realtime, the flight flies on) or finalize it and '
                               'exit (stop: lockstep, whose flight then stops); exit code 3 '
                               'either way', choices=('continue', 'stop'))
    idle_lag: float = spec(0.5, 's (wall)', 'under SCHED_IDLE, how long one of its threads '
                           'may wait for a CPU on end before the recorder returns to the batch '
                           "policy (its queues and its writers' histories hold what arrives "
                           'meanwhile)', 0.05, 10.0)


@dataclass(frozen=True)
class LiveViewParams(ParamGroup):
    """live_view_node: the Foxglove WebSocket server it runs (docs/live.md)."""

    GROUP = 'live_view'
    host: str = spec('127.0.0.1', '', 'address to listen on: 127.0.0.1 (this machine only); '
                     'another is served with a warning (the protocol has no authentication)')
    port: int = spec(8765, '', 'TCP port (0: any free one; the URL printed says which)',
                     0, 65535)
    max_rate: float = spec(50.0, 'Hz (sim)', 'at most this many messages per second of sim '
                           'time per topic go to the viewers (the bag gets every one); 0: '
                           'all', 0.0, 1e5)
    backlog: int = spec(1024, 'messages', 'per viewer: what waits to be sent to it; when '
                        'full its oldest is dropped (a slow viewer loses messages, no one '
                        'waits)', 16, 1 << 20)
    discovery_period: float = spec(0.5, 's (wall)', 'how often to look for new topics and '
                                   'nodes', 0.05, 60.0)


NODE_GROUPS = (GraphParams, SimNodeParams, ControllerNodeParams, TrajectoryNodeParams, VizParams,
               RecorderParams, LiveViewParams)
