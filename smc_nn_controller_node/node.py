"""
smc_nn_controller_node: the controllers (:mod:`quad_smc_nn.core.controllers`) as a ROS 2 node.

On each /quad/odom it computes the rotor speeds with the reference of the same
sample and publishes /quad/rotor_command (stamped with the state's stamp) and the
telemetry. lockstep: if the reference of the state is not there yet it waits for it
(``controller_node.reference_wait`` wall seconds at most). realtime: the reference
of the state's sample, else the newest one no older than
``controller_node.reference_timeout``. Without a usable reference it holds the
position measured when the reference went missing; a state older than
``controller_node.state_timeout`` against /clock is not answered (realtime, for a
moment after this node was stalled, against the /clock before the stall plus the wall
time since, if that is later). Both are logged
and counted on /diagnostics. A repeated state (the sim resends while it waits) is
answered with the same command, without a second adaptation step.
"""

import collections
import time

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from quad_smc_nn.core.controllers import make_controller, telemetry_labels, TUNING_GROUPS
from quad_smc_nn.core.params import ControllerFailed, SimParams, VehicleParams
from quad_smc_nn.core.trajectories import extrapolate
from quad_smc_nn.protocols.control import (diagnostics, FUTURE, PositionHold, ReferenceBook,
                                           ReferenceWait, REPEAT, STALE, StallClock,
                                           StateAdmission, StateWatch, summary)
from quad_smc_nn.ros import messages, topics, wire
from quad_smc_nn.ros.arbitration import ArbitratedSubscription
from quad_smc_nn.ros.clock_reader import ClockReader, NodeClockFeed
from quad_smc_nn.ros.parameters import LiveParameters, NODE_PARAMETERS
from quad_smc_nn.ros.peers import SingleClock
from quad_smc_nn.ros.runtime import run_node, say
from quad_smc_nn.ros.writers import GraphWriter, writer_depth
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

PARAMETERS = NODE_PARAMETERS['smc_nn_controller_node']
REFERENCE_DEPTH = 256  # queued references at most (a burst at the start: the lead's samples)


class ControllerNode(Node):
    """Answer every state with a rotor command."""

    def __init__(self):
        super().__init__('smc_nn_controller_node')
        self.done, self.exit_code = Future(), 0  # run_node: a controller that raised ends it
        self.params = LiveParameters(self, [s for s in PARAMETERS if s.cls not in TUNING_GROUPS])
        own = next(s for s in PARAMETERS if s.cls is self.params['controller'].group)
        self.params.declare(own)  # the selected controller's group only
        self.params.on_change.update({'controller': self._retune, own.group: self._retune})
        self.realtime_priority = self.params['graph'].realtime_priority  # run_node applies it
        self.lockstep = self.params['graph'].time_mode == 'lockstep'
        sim: SimParams = self.params['sim']
        self.period, self.rate = sim.control_period, sim.control_rate
        self.vehicle: VehicleParams = self.params['vehicle']
        self.controller = make_controller(self.vehicle, self.params['controller'],
                                          self.params[own.group], self.period)
        self.labels = telemetry_labels(self.controller.telemetry())
        self.encode_telemetry = wire.TelemetryEncoder(self.labels)
        depth = writer_depth(self.params['graph'], self.rate)
        self.command_pub = GraphWriter(self, JointState, topics.COMMAND, depth)
        self.telemetry_pub = GraphWriter(self, Float64MultiArray, topics.TELEMETRY, depth)
        self.diagnostics_pub = GraphWriter(self, DiagnosticArray, topics.DIAGNOSTICS,
                                           writer_depth(self.params['graph'], 1.0))
        # The per-sample messages travel as CDR bytes: quad_smc_nn/ros/wire.py. The newest
        # state wins (keep last 1): fallen behind, the controller answers the newest state
        # and skips the superseded ones; references are kept by sample (a few queued).
        # References are taken at each state (they come trajectory_node.lead ahead): no
        # doorbell, no executor callback per reference.
        self.reference_sub = ArbitratedSubscription(
            self, MultiDOFJointTrajectory, topics.REFERENCE, REFERENCE_DEPTH, self._on_reference,
            preferred=self.params['controller_node'].reference_source,  # one source at a time
            doorbell=False)
        self.single_clock = SingleClock(self)
        self.create_subscription(Odometry, topics.ODOM, self._on_state, topics.latest_qos(1),
                                 raw=True)
        # A state's age against the newest /clock, taken when it is judged (no callback per
        # tick: the node's own clock is fed from these reads, not by rclpy's TimeSource).
        self.clock_reader = ClockReader(self.context, f'_{self.get_name()}_clock')
        self.node_clock = NodeClockFeed(self)
        # The rules (quad_smc_nn/protocols/control.py), one counter for the diagnostics.
        self.counters = collections.Counter()
        self.admission = StateAdmission(self.period, self.counters)
        self.stall_clock = StallClock()
        self.references = ReferenceBook(self.period)
        self.state_watch = StateWatch(self.counters)
        self.waiting = ReferenceWait(self.counters)  # lockstep: a state awaiting its reference
        self.hold = PositionHold(self.counters)
        self.command = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self._watchdog, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self.create_timer(1.0, self.single_clock.check, clock=steady)
        self.get_logger().info(
            f'{self.params["controller"].kind} controller, {self.rate:g} Hz, '
            f'{self.params["graph"].time_mode}')

    def _on_reference(self, data: bytes, source: bytes):
        try:
            ns, reference = wire.trajectory_cdr_to_reference(data, MultiDOFJointTrajectory)
            messages.check_reference(reference)
        except ValueError as error:  # kept out: it must not replace a valid one
            self.counters['references_rejected'] += 1
            self.get_logger().warning(f'reference rejected ({self.counters["references_rejected"]}'
                                      f' so far): {error}', throttle_duration_sec=1.0)
            return
        if not self.reference_sub.admit(source):
            return  # another publisher than the followed one: refused and counted
        index = topics.sample_index(ns, self.rate)
        self.references.add(index, reference)
        odom = self.waiting.came(index)
        if odom is not None:
            self._answer(index, odom, reference)

    def _on_state(self, data: bytes):
        odom = wire.odometry_cdr_to_state(data)  # (stamp ns, state)
        index = topics.sample_index(odom[0], self.rate)
        arrival = self.admission.arrived(index)
        if arrival == REPEAT:
            self.command_pub.publish(self.command)
        if arrival is not None:
            return
        stamp, now = odom[0] * 1e-9, self._sim_now()
        if not self.lockstep:
            now = self.stall_clock.now(now, time.monotonic(), self._fresh_clock)
        limit = self.params['controller_node'].state_timeout
        verdict, age = self.admission.judge(index, stamp, now * 1e-9, limit), now * 1e-9 - stamp
        if verdict == FUTURE:  # (a throttle of its own per warning: one hides no other)
            self.get_logger().warning(f'state of t = {stamp:.3f} s is {-age:.3f} s ahead of '
                                      '/clock: not answered', throttle_duration_sec=1.0)
            return
        if verdict == STALE:
            self.get_logger().warning(f'state of t = {stamp:.3f} s is {age:.3f} s old: not '
                                      'answered', throttle_duration_sec=1.0)
            return
        reference = self.references.exact(index)  # taken after the last answer
        if reference is None:
            self.reference_sub.take_pending()  # every reference queued by now
            reference = self.references.exact(index)
        if reference is None and self.lockstep:
            reference = self.waiting.poll(index, self.references, self.reference_sub.take_pending,
                                          time.monotonic, time.sleep)
        if reference is None and self.lockstep:
            self.waiting.wait(index, odom, time.monotonic())  # the watchdog looks again
            return
        recent = None if reference is not None else self.references.recent(
            index, self.params['controller_node'].reference_timeout)
        if recent is not None:
            self.counters['extrapolated_references'] += 1
            reference = extrapolate(*recent)
        self._answer(index, odom, reference)
        self.reference_sub.take_pending()  # for the next states, after the command went out

    def _answer(self, index, odom, reference):
        """Compute and publish the command of (stamp ns, state); no reference: hold position."""
        ns, state = odom
        t = ns * 1e-9
        reference, line = self.hold.reference(t, state, reference)
        say(self.get_logger(), line)
        try:
            speeds = self.controller.compute(state, reference)
        except Exception as error:  # noqa: B902 - the node ends with this one line (exit 1)
            if not self.done.done():
                self.get_logger().fatal(str(ControllerFailed.of(
                    self.params['controller'].kind, t, error)))
                self.exit_code = 1
                self.done.set_result(True)
            return
        self.command = wire.rotor_speeds_to_joint_state_cdr(speeds, ns)
        self.command_pub.publish(self.command)  # the critical path; then the telemetry
        self.admission.answered(index)
        self.telemetry_pub.publish(self.encode_telemetry(self.controller.telemetry(), t))

    def _fresh_clock(self, clock_ns: int) -> int:
        """After a stall (StallClock): the /clock read again, the node's clock set to it."""
        clock_ns = self.clock_reader.fresh(clock_ns)
        self.node_clock.set_time(clock_ns)
        return clock_ns

    def _sim_now(self) -> int:
        """Return the newest /clock time (ns); the node's clock says it from now on."""
        ns = self.clock_reader.now()
        self.node_clock.set_time(ns)
        return ns

    def _watchdog(self):
        options = self.params['controller_node']
        if self.waiting.pending is not None:
            self.reference_sub.take_pending()  # answers the pending state if its reference came
        timed_out = self.waiting.timed_out(time.monotonic(), options.reference_wait)
        if timed_out is not None:
            self._answer(*timed_out, None)
        newest = self.admission.last_state_time
        change = None if newest is None else self.state_watch.look(
            newest, self._sim_now() * 1e-9, options.state_timeout)
        if change == 'missing':
            self.get_logger().warning(f'no state since t = {newest:.3f} s: not commanding')
        elif change == 'back':
            self.get_logger().info('states are back')

    def _retune(self, _):
        """Take new parameters: the controller carries over what its class declares."""
        self.controller = self.controller.retuned(
            self.params['controller'], self.params[self.controller.Params.GROUP])

    def finish(self, executor):
        """Say what the flight was (run_node calls this once spinning ends)."""
        arbiter = self.reference_sub.arbiter
        self.get_logger().info(summary(self.counters, arbiter.followed_name(), arbiter.summary()))
        self._publish_diagnostics()
        if self.clock_reader is not None:
            self.clock_reader.destroy()
        self.reference_sub.destroy()

    def _publish_diagnostics(self):
        arbiter = self.reference_sub.arbiter
        status = diagnostics(self.params['graph'].time_mode, self.hold.holding,
                             self.state_watch.missing, self.counters, arbiter.followed_name(),
                             arbiter.refused_total, zip(self.labels[1:], self.controller.gains()))
        self.diagnostics_pub.publish(messages.diagnostics(
            'smc_nn_controller_node: controller', *status, self.get_clock().now().to_msg()))


def main(args=None):
    """Run smc_nn_controller_node; use_sim_time defaults to true (a later -p overrides it)."""
    return run_node(ControllerNode, 'smc_nn_controller_node', args, use_sim_time=True)


if __name__ == '__main__':
    raise SystemExit(main())
