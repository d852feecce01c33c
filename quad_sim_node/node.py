"""
quad_sim_node: the plant (:class:`quad_smc_nn.core.plant.Quadrotor`) as a ROS 2 node.

It owns sim time: lockstep publishes the state of t_k and waits for the command stamped
t_k; realtime steps on a thread against wall-clock deadlines with the latest command.
Topics, QoS and the rules (quad_smc_nn/protocols/lockstep.py, flight.py): docs/graph.md.
"""

import collections
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from quad_smc_nn.core.params import DisturbanceParams, FlightDiverged, SimParams, VehicleParams
from quad_smc_nn.core.plant import Quadrotor
from quad_smc_nn.core.trajectories import make_trajectory
from quad_smc_nn.protocols import Say
from quad_smc_nn.protocols.flight import Flight, ready_to_start, Stepper
from quad_smc_nn.protocols.lockstep import BACK, Handshake, IGNORED, Pacer
from quad_smc_nn.protocols.observers import ReaderGate
from quad_smc_nn.ros import messages, topics, wire
from quad_smc_nn.ros.arbitration import ArbitratedSubscription
from quad_smc_nn.ros.latency import LatencyMeter
from quad_smc_nn.ros.markers import VehicleView
from quad_smc_nn.ros.parameters import LiveParameters, NODE_PARAMETERS
from quad_smc_nn.ros.peers import reads_all, SingleClock, TimeModes
from quad_smc_nn.ros.runtime import NodeThread, run_node, say
from quad_smc_nn.ros.writers import GraphWriter, writer_depth
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import JointState

PARAMETERS = NODE_PARAMETERS['quad_sim_node']
RECORDER = 'mcap_recorder_node'  # sim_node.wait_for_recorder waits for this node by name
COMMAND_DEPTH = 4  # commands queued at most
FIRST_COMMAND_RESEND = 0.02  # s wall: realtime resends the first state this often until answered
GATE_WAIT = 0.1  # s wall: how long the gate waits for them at once (then at each watchdog)


class QuadSimNode(Node):
    """Simulate the quadrotor; publish its state, inputs, disturbance, path and /clock."""

    def __init__(self):
        super().__init__('quad_sim_node')
        self.params = LiveParameters(self, PARAMETERS, {  # the runtime-settable groups
            'disturbance': lambda group: self.plant.retune(group),
            'viz': lambda group: self.view.retune(group)})
        self.realtime_priority = self.params['graph'].realtime_priority  # run_node applies it
        self.sim: SimParams = self.params['sim']
        self.vehicle: VehicleParams = self.params['vehicle']
        disturbance: DisturbanceParams = self.params['disturbance']
        self.lockstep = self.params['graph'].time_mode == 'lockstep'
        self.plant = Quadrotor(self.vehicle, self.sim, disturbance)
        if self.sim.start == 'on_path':
            self.plant.start_on(make_trajectory(self.params['trajectory']).sample(0.0))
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
        options = self.params['sim_node']
        self.view = VehicleView(self, self.vehicle, self.speed_max, self.params['viz'].marker_rate,
                                options.path_rate, options.path_length)
        # Lockstep: the readers of the sim's streams catch up every so many samples.
        self.gate = ReaderGate(self.params['sim_node'].observer_gate)
        # CDR bytes (ros/wire.py); one command source at a time (ros/arbitration.py); the
        # newest command wins: a few queued at most (realtime applies the latest).
        self.command_sub = ArbitratedSubscription(
            self, JointState, topics.COMMAND, COMMAND_DEPTH, self._on_command,
            preferred=self.params['sim_node'].command_source)
        self.single_clock = SingleClock(self)

        # The rules (quad_smc_nn/protocols/lockstep.py, flight.py), one counter for them all.
        self.counters = collections.Counter()
        self.handshake = Handshake(self.counters)
        self.flight = Flight(int(round(self.sim.duration * self.sim.control_rate)),
                             self.counters)  # 0 samples: unbounded
        self.stepper = Stepper(self.plant, self.flight, self.sim.steps_per_control)
        self.latency = LatencyMeter()  # state publish to command arrival, wall
        self.cached = ()  # (publisher, bytes) of the awaited state's /clock and odom: resends
        self.latest = collections.deque(maxlen=1)  # realtime: the newest command
        self.physics = NodeThread('physics', self._run_realtime, lambda line: self._end(1, line),
                                  (FlightDiverged,), lambda: f' at t = {self.plant.time:.3f} s')
        self.time_modes = TimeModes(self, topics.COMMAND, self.params['graph'].time_mode,
                                    'quad_sim_node')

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

    def _try_start(self):
        if self.flight.running:
            return
        self.clock_pub.publish(wire.clock_cdr(self.plant.time))
        if not ready_to_start(
                self.params['sim_node'], self.odom_pub.get_subscription_count(),
                self.inputs_pub.get_subscription_count(),
                self.disturbance_pub.get_subscription_count(),
                self.command_sub.get_publisher_count(), self.count_publishers(topics.REFERENCE),
                lambda: reads_all(self, RECORDER, (topics.ODOM, topics.CONTROL_INPUTS,
                                                   topics.DISTURBANCE))):
            return
        verdict = self.time_modes.check()  # None: not yet, '': all agree, else a mismatch
        if verdict:
            return self._end(2, verdict)
        if verdict is None:
            return
        self.flight.start(time.monotonic())
        self.get_logger().info('controller matched: flight starts')
        if self.lockstep:
            self._publish_sample()
        else:
            self.physics.start()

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
        self.physics.close()
        self.command_sub.destroy()
        return super().destroy_node()

    def _on_command(self, data: bytes, source: bytes):
        try:
            ns, speeds = wire.joint_state_cdr_to_rotor_speeds(data, self.speed_max, JointState)
        except ValueError as error:
            return self.get_logger().warning(self.flight.rejected(error),
                                             throttle_duration_sec=1.0)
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
        say(self.get_logger(), self.stepper.apply(speeds))
        self._advance()

    def _check_command_timeout(self):
        say(self.get_logger(), self.stepper.idle_check(self.params['sim_node'].command_timeout))

    def _advance(self):
        """Step one control period with the command in force and publish the next state."""
        try:
            inputs, t = self.stepper.control_period()
        except FlightDiverged as error:
            return self._end(1, str(error))
        if self.gate.hold(self.flight.sample, (inputs, t)):
            return self._open_gate(GATE_WAIT)
        self._publish_sample(inputs, t)

    def _caught_up(self, wait=0.0) -> bool:
        """Lockstep: return whether every reader acknowledged the streams; say a long wait."""
        deadline = time.monotonic() + wait
        acked = all(w.acknowledged(max(0.0, deadline - time.monotonic())) for w in self.streams)
        say(self.get_logger(), self.gate.looked(acked, time.monotonic(), self.odom_pub.readers))
        return acked

    def _open_gate(self, wait=0.0):
        """Lockstep: publish the held sample once the readers caught up."""
        if self._caught_up(wait):
            self._publish_sample(*self.gate.release())

    def _end(self, code, message):
        """End the node: 2 (time modes differ: one ERROR line), 1 (the flight failed: FATAL)."""
        say(self.get_logger(), Say('fatal' if code == 1 else 'error', message))
        self.flight.end(code)
        self.done.set_result(True)

    def _publish_sample(self, inputs=None, inputs_time=0.0):
        """Lockstep: publish the state and /clock of sample k (then the rest); await it."""
        ns, odom, clock = self._publish_state(self.plant.time, inputs, inputs_time)
        if self.flight.over:
            return self._finish()
        self.cached = ((self.clock_pub, clock), (self.odom_pub, odom))
        self.handshake.sent(ns, time.monotonic())

    def _publish_state(self, t, inputs, inputs_time):
        """Publish the state of t first (the controller answers it at once), then the rest."""
        # (Lockstep: /clock just after it; realtime sent it already: a state ahead is dropped.)
        odom, ns = wire.state_to_odometry_cdr(self.plant.measure(), t)
        self.odom_pub.publish(odom)
        clock = wire.clock_cdr(t) if self.lockstep else None
        if clock is not None:
            self.clock_pub.publish(clock)
        self.latency.sent(ns, time.monotonic())  # thread-safe: _on_command answers it
        if inputs is not None:
            self.inputs_pub.publish(wire.inputs_to_wrench_cdr(inputs, self.arm, inputs_time))
        plant = self.plant
        self.disturbance_pub.publish(wire.disturbance_to_wrench_cdr(
            plant.disturbance(), plant.mass_at(t), plant.inertia, plant.state, t))
        self.view.publish(plant, t, time.monotonic(), self.flight.over)
        return ns, odom, clock

    def _watchdog(self):
        if self.flight.finished:
            if not self.done.done() and self.flight.may_exit(
                    self.params['sim_node'].on_finish, self.lockstep, self._caught_up):
                self.done.set_result(True)
            return
        if not (self.lockstep and self.flight.running):
            return
        if self.gate.held is not None:
            return self._open_gate()
        now = time.monotonic()
        if self.handshake.should_take(now) and self.command_sub.take_pending():
            return  # a command that came without its doorbell
        options = self.params['sim_node']
        look = self.handshake.look(now, options.lockstep_timeout, options.lockstep_on_timeout)
        if look.resend:
            for publisher, msg in self.cached:
                publisher.publish(msg)
        say(self.get_logger(), look.say)
        if look.advance:
            self._check_command_timeout()
            self._advance()

    def _run_realtime(self):
        """Realtime, on the physics thread (a failure in it ends the node, exit 1)."""
        # Time starts with the first command: discovery (seconds without this package's DDS
        # profile) must not leave the motors idle at t = 0. The state of t = 0 is resent.
        self._publish_realtime(True)
        stop = self.physics.stop
        while not stop.wait(FIRST_COMMAND_RESEND) and not self.latest:
            self._publish_realtime(True)
        self.flight.wall_start = time.monotonic()  # (sim time starts now)
        pacer = Pacer(self.plant.dt, self.flight.wall_start, self.counters)
        while not stop.is_set():
            delay = pacer.delay(time.monotonic())
            if delay > 0.0:
                time.sleep(delay)
            if self.latest:
                say(self.get_logger(), self.stepper.apply(self.latest.popleft()))
            self._check_command_timeout()
            control_instant, last = self.stepper.physics_step()
            self._publish_realtime(control_instant)
            if last:
                return self._finish()

    def _publish_realtime(self, control_instant):
        t = self.plant.time
        self.clock_pub.publish(wire.clock_cdr(t))
        if control_instant:
            self._publish_state(t, self.plant.inputs, t)

    def _publish_diagnostics(self):
        arbiter = self.command_sub.arbiter
        line, warn, values = self.flight.status(
            self.params['graph'].time_mode, self.plant.time, time.monotonic(),
            self.stepper.watch.idle, self.lockstep and self.handshake.timed_out,
            arbiter.refused, {
                'observer_waits': str(self.gate.watch.stalls),  # lockstep: the gate held long
                'publishes_dropped': str(sum(w.refused for w in self.streams)),
                **self.latency.diagnostics(), **arbiter.diagnostics()})
        self.diagnostics_pub.publish(messages.diagnostics(
            'quad_sim_node: simulation', line, warn, values, messages.stamp(self.plant.time)))


def main(args=None):
    """Run quad_sim_node (its own clock is the plant's: use_sim_time does not matter)."""
    return run_node(QuadSimNode, 'quad_sim_node', args)


if __name__ == '__main__':
    raise SystemExit(main())
