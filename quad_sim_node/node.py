"""
quad_sim_node: the plant (:class:`quad_smc_nn.core.plant.Quadrotor`) as a ROS 2 node.

It owns sim time. Topics, QoS, time modes and the lockstep protocol: docs/graph.md. In
short, lockstep publishes /quad/odom then /clock for t_k, waits for the command stamped
t_k (republishing both every 0.1 s wall meanwhile, so a lost message cannot hang the
graph), applies it and steps one control period; realtime steps the physics on a thread
of its own against absolute wall-clock deadlines, with the latest valid command. Both
start once a controller is matched and, by default, /quad/reference has a publisher.
"""

import collections
import threading
import time
import traceback

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry, Path
from quad_smc_nn.core.params import DisturbanceParams, FlightDiverged, SimParams, VehicleParams
from quad_smc_nn.core.plant import Quadrotor
from quad_smc_nn.core.trajectories import make_trajectory
from quad_smc_nn.protocols.flight import Flight, ready_to_start, ViewerPacer
from quad_smc_nn.protocols.lockstep import BACK, CommandWatch, Handshake, IGNORED, Pacer
from quad_smc_nn.protocols.observers import ObserverGate, StallWatch
from quad_smc_nn.ros import messages, topics, wire
from quad_smc_nn.ros.arbitration import ArbitratedSubscription
from quad_smc_nn.ros.latency import LatencyMeter
from quad_smc_nn.ros.markers import vehicle_markers
from quad_smc_nn.ros.parameters import LiveParameters, NODE_PARAMETERS
from quad_smc_nn.ros.peers import SingleClock, TimeModes
from quad_smc_nn.ros.runtime import run_node
from quad_smc_nn.ros.writers import GraphWriter, writer_depth
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

PARAMETERS = NODE_PARAMETERS['quad_sim_node']
RECORDER = 'mcap_recorder_node'  # sim_node.wait_for_recorder waits for this node by name
COMMAND_DEPTH = 4  # commands queued at most
FIRST_COMMAND_RESEND = 0.02  # s wall: realtime resends the first state this often until answered
GATE_WAIT = 0.1  # s wall: how long the gate waits for them at once (then at each watchdog)


class QuadSimNode(Node):
    """Simulate the quadrotor; publish its state, inputs, disturbance, path and /clock."""

    def __init__(self):
        super().__init__('quad_sim_node')
        self.params = LiveParameters(self, PARAMETERS, {'disturbance': self._retune,
                                                        'viz': self._set_viz})
        self.realtime_priority = self.params['graph'].realtime_priority  # run_node applies it
        self.sim: SimParams = self.params['sim']
        self.vehicle: VehicleParams = self.params['vehicle']
        disturbance: DisturbanceParams = self.params['disturbance']
        self.lockstep = self.params['graph'].time_mode == 'lockstep'
        self.plant = Quadrotor(self.vehicle, self.sim, disturbance)
        if self.sim.start == 'on_path':
            self.plant.start_on(make_trajectory(self.params['trajectory']).sample(0.0))
        plant_vehicle = self.vehicle.scaled(1.0 + disturbance.mass_mismatch,
                                            1.0 + disturbance.inertia_mismatch)
        self.inertia = (plant_vehicle.ixx, plant_vehicle.iyy, plant_vehicle.izz)
        self.arm = self.vehicle.arm_length  # U2, U3 -> moments d U2, d U3 (N m)
        self.speed_max = max(self.vehicle.rotor_speed_max,
                             self.plant.coefficients.rotor_speed_max) * (1.0 + 1e-9)
        self.done = Future()

        # Realtime: /clock at every physics step; lockstep: keep all (writer_depth gives 0).
        pub = lambda kind, topic, rate=self.sim.control_rate: GraphWriter(  # noqa: E731
            self, kind, topic, writer_depth(self.params['graph'], rate))
        self.clock_pub = pub(ClockMessage, topics.CLOCK, self.sim.physics_rate)
        self.odom_pub = pub(Odometry, topics.ODOM)
        self.inputs_pub = pub(WrenchStamped, topics.CONTROL_INPUTS)
        self.disturbance_pub = pub(WrenchStamped, topics.DISTURBANCE)
        self.streams = (self.odom_pub, self.clock_pub, self.inputs_pub, self.disturbance_pub)
        self.diagnostics_pub = pub(DiagnosticArray, topics.DIAGNOSTICS, 1.0)
        self.path_pub, self.markers_pub = (self.create_publisher(kind, topic, topics.qos(topic))
                                           for kind, topic in ((Path, topics.PATH),
                                                               (MarkerArray, topics.MARKERS)))
        # Lockstep: the readers of the sim's streams catch up every so many samples.
        self.gate, self.gated = ObserverGate(self.params['sim_node'].observer_gate), None
        self.gate_watch = StallWatch('lockstep: the flight waits for the readers of its '
                                     'streams to take what they were sent', 1.0)
        # CDR bytes (ros/wire.py); one command source at a time (ros/arbitration.py); the
        # newest command wins: a few queued at most (realtime applies the latest).
        self.command_sub = ArbitratedSubscription(
            self, JointState, topics.COMMAND, COMMAND_DEPTH, self._on_command,
            preferred=self.params['sim_node'].command_source)
        self.single_clock = SingleClock(self)

        # The rules (quad_smc_nn/protocols/lockstep.py, flight.py), one counter for them all.
        self.counters = collections.Counter()
        self.handshake, self.command_watch = (Handshake(self.counters),
                                              CommandWatch(self.counters))
        self.flight = Flight(int(round(self.sim.duration * self.sim.control_rate)),
                             self.counters)  # 0 samples: unbounded
        self.path = wire.PathEncoder(self.params['sim_node'].path_length)
        self.viewers = ViewerPacer(self.params['viz'].marker_rate,
                                   self.params['sim_node'].path_rate)
        self.latency = LatencyMeter()  # state publish to command arrival, wall
        self.cached = None  # (clock, odom) serialized messages of the awaited state, resends
        self.latest, self.thread = collections.deque(maxlen=1), None  # realtime
        self.stop = threading.Event()
        self.time_modes = TimeModes(self, topics.COMMAND, self.params['graph'].time_mode,
                                    'quad_sim_node')
        self.weight = self.vehicle.mass * self.vehicle.gravity

        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # (Not cancelled once started: cancelling a timer in its callback hangs the
        # EventsExecutor of rclpy 7.1.6.)
        self.create_timer(0.02, self._try_start, clock=steady)
        self.create_timer(0.05 if self.lockstep else 0.1, self._watchdog, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self.create_timer(1.0, self.single_clock.check, clock=steady)
        self.get_logger().info(
            f'{self.params["graph"].time_mode}: {self.sim.physics_rate:g} Hz physics, '
            f'{self.sim.control_rate:g} Hz control, duration {self.sim.duration:g} s; '
            'waiting for a controller')

    # Start, stop ------------------------------------------------------------------------

    def _try_start(self):
        if self.flight.running:
            return
        self.clock_pub.publish(wire.clock_cdr(self.plant.time))
        readers = lambda t: {i.node_name for i in self.get_subscriptions_info_by_topic(t)}  # noqa
        if not ready_to_start(
                self.params['sim_node'], self.odom_pub.get_subscription_count(),
                self.inputs_pub.get_subscription_count(),
                self.disturbance_pub.get_subscription_count(),
                self.command_sub.get_publisher_count(), self.count_publishers(topics.REFERENCE),
                lambda: all(RECORDER in readers(t) for t in (
                    topics.ODOM, topics.CONTROL_INPUTS, topics.DISTURBANCE))):
            return
        if not self._time_modes_agree():
            return
        self.flight.start(time.monotonic())
        self.get_logger().info('controller matched: flight starts')
        if self.lockstep:
            self._publish_sample()
        else:
            self.thread = threading.Thread(target=self._physics, daemon=True)
            self.thread.start()

    def _time_modes_agree(self) -> bool:
        """Return whether every command publisher has our graph.time_mode; else end (2)."""
        verdict = self.time_modes.check()
        if verdict:
            self._end(2, verdict)
        return verdict == ''

    def _finish(self):
        self.get_logger().info(self.flight.finish(
            self.plant.time, time.monotonic(), self.latency.histogram.describe(),
            self.command_sub.arbiter.followed_name(), self.command_sub.arbiter.summary()))
        self._publish_diagnostics()

    @property
    def exit_code(self) -> int:
        """Return the node's exit code (run_node reads it): the flight's."""
        return self.flight.exit_code

    def destroy_node(self):
        """Stop the physics thread, then destroy the node."""
        self.stop.set()
        if self.thread is not None:
            self.thread.join(timeout=2.0)
        self.command_sub.destroy()
        return super().destroy_node()

    # Commands -----------------------------------------------------------------------------

    def _on_command(self, data: bytes, source: bytes):
        try:
            ns, speeds = wire.joint_state_cdr_to_rotor_speeds(data, self.speed_max, JointState)
        except ValueError as error:
            self.counters['rejected'] += 1
            self.flight.last_rejection = str(error)
            self.get_logger().warning(f'rotor command rejected ({self.counters["rejected"]} so '
                                      f'far): {error}; holding the last valid one',
                                      throttle_duration_sec=1.0)
            return
        if not self.command_sub.admit(source):
            return  # another publisher than the followed one: refused and counted
        self.latency.answered(ns, time.monotonic())
        if not self.lockstep:
            self.counters['received'] += 1
            self.latest.append(speeds)  # (one slot: the newest wins; atomic, no lock)
            return
        verdict = self.handshake.command(ns, self.flight.running and not self.flight.finished)
        if verdict == IGNORED:  # an answer to a resent or earlier state
            return
        if verdict == BACK:
            self.get_logger().info(f'lockstep: commands are back at t = {self.plant.time:.3f} s')
        self._apply(speeds)
        self._advance()

    def _apply(self, speeds):
        """Apply a valid command (sim time of arrival restarts the command timeout)."""
        self.plant.command(speeds)
        if self.command_watch.applied(self.plant.time):
            self.get_logger().info(f'commands resumed at t = {self.plant.time:.3f} s')

    def _check_command_timeout(self):
        timeout = self.params['sim_node'].command_timeout
        if self.command_watch.look(self.plant.time, timeout):
            self.plant.command((0.0, 0.0, 0.0, 0.0))
            self.get_logger().warning(
                f'no valid command for {timeout:g} s (sim) at t = {self.plant.time:.3f} s: '
                'motors idle (0 rad/s)')

    # Lockstep -------------------------------------------------------------------------------

    def _advance(self):
        """Step one control period with the command in force and publish the next state."""
        inputs, t = self.plant.inputs, self.plant.time
        try:
            self.plant.step_finite(self.sim.steps_per_control)
        except FlightDiverged as error:
            return self._end(1, str(error))
        self.flight.stepped()
        if self.gate.due(self.flight.sample):
            self.gated = (inputs, t)
            return self._open_gate(GATE_WAIT)
        self._publish_sample(inputs, t)

    def _caught_up(self, wait=0.0) -> bool:
        """Lockstep: return whether every reader acknowledged the streams; say a long wait."""
        deadline = time.monotonic() + wait
        acked = all(w.acknowledged(max(0.0, deadline - time.monotonic())) for w in self.streams)
        line = (self.gate_watch.ended(time.monotonic()) if acked else
                self.gate_watch.waiting(time.monotonic(), self.odom_pub.readers()))
        if line and acked:  # (one severity per call site: rclpy refuses a change)
            self.get_logger().info(line)
        elif line:
            self.get_logger().warning(line)
        return acked

    def _open_gate(self, wait=0.0):
        """Lockstep: publish the gated sample once the readers caught up."""
        if self._caught_up(wait):
            (inputs, t), self.gated = self.gated, None
            self._publish_sample(inputs, t)

    def _end(self, code, message):
        """End the node: 2 (time modes differ: one ERROR line), 1 (the flight failed: FATAL)."""
        if code == 1:  # (one severity per call site: rclpy refuses a change)
            self.get_logger().fatal(message)
        else:
            self.get_logger().error(message)
        self.flight.end(code)
        self.done.set_result(True)

    def _publish_sample(self, inputs=None, inputs_time=0.0):
        """Lockstep: publish the state and /clock of sample k (then the rest); await it."""
        ns, odom, clock = self._publish_state(self.plant.time, inputs, inputs_time)
        if self.flight.over:
            return self._finish()
        self.cached = (clock, odom)
        self.handshake.sent(ns, time.monotonic())

    def _publish_state(self, t, inputs, inputs_time):
        """
        Publish the state of sample t (and its /clock, in lockstep), the inputs, the rest.

        The state first: the controller answers it at once (realtime sent its /clock
        already: a state ahead of /clock is not answered).
        """
        odom, ns = wire.state_to_odometry_cdr(self.plant.measure(), t)
        self.odom_pub.publish(odom)
        clock = wire.clock_cdr(t) if self.lockstep else None
        if clock is not None:
            self.clock_pub.publish(clock)
        self.latency.sent(ns, time.monotonic())  # thread-safe: _on_command answers it
        if inputs is not None:
            self.inputs_pub.publish(wire.inputs_to_wrench_cdr(inputs, self.arm, inputs_time))
        self._publish_extras(t)
        return ns, odom, clock

    def _publish_extras(self, t):
        self.disturbance_pub.publish(wire.disturbance_to_wrench_cdr(
            self.plant.disturbance(), self.plant.mass_at(t), self.inertia, self.plant.state, t))
        now = time.monotonic()
        if self.viewers.markers_due(now):
            self.markers_pub.publish(vehicle_markers(
                self.plant.state, self.plant.rotor_speeds, self.speed_max,
                self.plant.inputs[0], self.weight, self.arm, t))
        append, publish = self.viewers.path_due(t, now, self.flight.over)
        if append:
            self.path.append(self.plant.state, t)
        if publish:
            self.path_pub.publish(self.path.encode(t))

    def _watchdog(self):
        if self.flight.finished:
            if not self.done.done() and self.flight.may_exit(
                    self.params['sim_node'].on_finish, self.lockstep, self._caught_up):
                self.done.set_result(True)
            return
        if not (self.lockstep and self.flight.running):
            return
        if self.gated is not None:
            return self._open_gate()
        now = time.monotonic()
        if self.handshake.should_take(now) and self.command_sub.take_pending():
            return  # a command that came without its doorbell
        options = self.params['sim_node']
        look = self.handshake.look(now, options.lockstep_timeout)
        if look.resend:
            for publisher, msg in zip((self.clock_pub, self.odom_pub), self.cached):
                publisher.publish(msg)
        if not look.timed_out:
            return
        if look.stall_began:
            action = ('holding the last command and stepping on'
                      if options.lockstep_on_timeout == 'hold' else 'still waiting')
            self.get_logger().warning(
                f'lockstep: no command for t = {self.plant.time:.3f} s after {look.waited:.2f} '
                f's wall ({action})')
        if options.lockstep_on_timeout == 'hold':
            self._check_command_timeout()
            self._advance()

    # Realtime --------------------------------------------------------------------------------

    def _physics(self):
        """Run the realtime physics thread: a failure in it ends the node (exit 1), no hang."""
        try:
            self._run_realtime()
        except Exception as error:  # noqa: B902 - reported, and the node exits 1
            self._end(1, f'the physics thread stopped: {error}'
                      if isinstance(error, FlightDiverged) else
                      f'the physics thread failed at t = {self.plant.time:.3f} s: {error!r}\n'
                      f'{traceback.format_exc()}')

    def _run_realtime(self):
        # Time starts with the first command: discovery (seconds without this package's DDS
        # profile) must not leave the motors idle at t = 0. The state of t = 0 is resent.
        self._publish_realtime(True)
        while not self.stop.wait(FIRST_COMMAND_RESEND) and not self.latest:
            self._publish_realtime(True)
        self.flight.wall_start = time.monotonic()  # (sim time starts now)
        pacer = Pacer(self.plant.dt, self.flight.wall_start, self.counters)
        while not self.stop.is_set():
            delay = pacer.delay(time.monotonic())
            if delay > 0.0:
                time.sleep(delay)
            if self.latest:
                self._apply(self.latest.popleft())
            self._check_command_timeout()
            self.plant.step_finite(1)
            control_instant = self.plant.steps % self.sim.steps_per_control == 0
            last = control_instant and self.flight.stepped()
            self._publish_realtime(control_instant)
            if last:
                return self._finish()

    def _publish_realtime(self, control_instant):
        t = self.plant.time
        self.clock_pub.publish(wire.clock_cdr(t))
        if control_instant:
            self._publish_state(t, self.plant.inputs, t)

    # Parameters, diagnostics -------------------------------------------------------------------

    def _set_viz(self, viz):
        self.viewers.marker_rate = viz.marker_rate

    def _retune(self, disturbance: DisturbanceParams):
        self.plant.retune(disturbance)  # the runtime-settable disturbance parameters

    def _publish_diagnostics(self):
        c, idle, arbiter = self.counters, self.command_watch.idle, self.command_sub.arbiter
        values = self.flight.diagnostics(self.params['graph'].time_mode, self.plant.time,
                                         time.monotonic(), {
            'motors_idle': str(idle),
            'observer_waits': str(self.gate_watch.stalls),  # lockstep: the gate held so long
            'publishes_dropped': str(sum(w.refused for w in self.streams)),
            **self.latency.diagnostics(), 'command_source': arbiter.followed_name(),
            'commands_refused': str(arbiter.refused_total), 'refused_sources': arbiter.summary()})
        warn = (idle or c['rejected'] or (self.lockstep and self.handshake.timed_out)
                or arbiter.refused)
        self.diagnostics_pub.publish(messages.diagnostics(
            'quad_sim_node: simulation', values['state'] + (', motors idle' if idle else ''),
            warn, values, messages.stamp(self.plant.time)))


def main(args=None):
    """Run quad_sim_node (its own clock is the plant's: use_sim_time does not matter)."""
    return run_node(QuadSimNode, 'quad_sim_node', args)


if __name__ == '__main__':
    raise SystemExit(main())
