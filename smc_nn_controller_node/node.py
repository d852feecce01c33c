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
from quad_smc_nn.core.controllers import make_controller, telemetry_labels
from quad_smc_nn.core.params import ControllerParams, SimParams, VehicleParams
from quad_smc_nn.core.state import PSI, X, Y, Z
from quad_smc_nn.core.trajectories import extrapolate, Hover
from quad_smc_nn.protocols.control import (FUTURE, ReferenceBook, REPEAT, STALE, StallClock,
                                           StateAdmission, StateWatch)
from quad_smc_nn.ros import messages, topics, wire
from quad_smc_nn.ros.arbitration import ArbitratedSubscription
from quad_smc_nn.ros.clock_reader import ClockReader, NodeClockFeed
from quad_smc_nn.ros.parameters import LiveParameters, NODE_PARAMETERS
from quad_smc_nn.ros.peers import SingleClock
from quad_smc_nn.ros.runtime import run_node
from quad_smc_nn.ros.writers import GraphWriter, writer_depth
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

PARAMETERS = NODE_PARAMETERS['smc_nn_controller_node']
CARRIED = ('roll_filter', 'pitch_filter', 'omega_bar', 'integral')  # controller state kept
REFERENCE_DEPTH = 256  # queued references at most (a burst at the start: the lead's samples)
# Lockstep, a state whose reference has not come: look again for this long (s, wall), then
# leave it pending (the watchdog looks every 0.05 s, until controller_node.reference_wait).
REFERENCE_POLL = 0.005


class ControllerNode(Node):
    """Answer every state with a rotor command."""

    def __init__(self):
        super().__init__('smc_nn_controller_node')
        self.params = LiveParameters(self, PARAMETERS, {'controller': self._retune})
        self.realtime_priority = self.params['graph'].realtime_priority  # run_node applies it
        self.lockstep = self.params['graph'].time_mode == 'lockstep'
        sim: SimParams = self.params['sim']
        self.period, self.rate = sim.control_period, sim.control_rate
        self.vehicle: VehicleParams = self.params['vehicle']
        self.controller = make_controller(self.vehicle, self.params['controller'], self.period)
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
        self.pending = None  # lockstep: (index, (stamp ns, state), wall time) awaiting its ref.
        self.command = None
        self.hold = None  # the Reference held while no usable reference comes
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
        if self.pending is not None and self.pending[0] == index:
            _, odom, _ = self.pending
            self.pending = None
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
            reference = self._await_reference(index)
        if reference is None and self.lockstep:
            self.pending = (index, odom, time.monotonic())  # the watchdog looks again
            self.counters['reference_waits'] += 1
            return
        recent = None if reference is not None else self.references.recent(
            index, self.params['controller_node'].reference_timeout)
        if recent is not None:
            self.counters['extrapolated_references'] += 1
            reference = extrapolate(*recent)
        self._answer(index, odom, reference)
        self.reference_sub.take_pending()  # for the next states, after the command went out

    def _await_reference(self, index: int):
        """Lockstep: look for the reference of sample ``index`` for up to REFERENCE_POLL s."""
        deadline = time.monotonic() + REFERENCE_POLL
        while time.monotonic() < deadline:
            time.sleep(REFERENCE_POLL / 50.0)
            self.reference_sub.take_pending()
            if self.references.exact(index) is not None:
                return self.references.exact(index)
        return None

    def _answer(self, index, odom, reference):
        """Compute and publish the command of (stamp ns, state); no reference: hold position."""
        ns, state = odom
        t = ns * 1e-9
        if reference is None:
            if self.hold is None:
                self.hold = Hover(state[X], state[Y], state[Z], state[PSI]).sample(0.0)
                self.counters['holds'] += 1
                self.get_logger().warning(
                    f'no usable reference for t = {t:.3f} s: holding position '
                    f'({state[X]:.2f}, {state[Y]:.2f}, {state[Z]:.2f}) m')
            reference = self.hold
        elif self.hold is not None:
            self.hold = None
            self.get_logger().info(f'reference back at t = {t:.3f} s: tracking again')
        speeds = self.controller.compute(state, reference)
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
        if self.pending is not None:
            self.reference_sub.take_pending()  # answers the pending state if its reference came
        waited = time.monotonic() - self.pending[2] if self.pending is not None else 0.0
        if waited > options.reference_wait:
            index, odom, _ = self.pending
            self.pending = None
            self.counters['reference_timeouts'] += 1
            self._answer(index, odom, None)
        newest = self.admission.last_state_time
        change = None if newest is None else self.state_watch.look(
            newest, self._sim_now() * 1e-9, options.state_timeout)
        if change == 'missing':
            self.get_logger().warning(f'no state since t = {newest:.3f} s: not commanding')
        elif change == 'back':
            self.get_logger().info('states are back')

    def _retune(self, params: ControllerParams):
        """
        Rebuild the controller with new gains, keeping its filters and adapted gains.

        An adaptive gain whose initial value was changed restarts from the new value.
        """
        old, old_params = self.controller, self.controller.params[0]
        new = make_controller(self.vehicle, params, self.period)
        for name in CARRIED:
            if hasattr(old, name):
                setattr(new, name, getattr(old, name))
        if hasattr(old, 'eps'):
            keep = lambda names, was, now: tuple(  # noqa: E731
                w if getattr(old_params, n) == getattr(params, n) else v
                for n, w, v in zip(names, was, now))
            new.eps = keep(('eps_z', 'eps_phi', 'eps_theta', 'eps_psi'), old.eps, new.eps)
            new.slope = keep(('w_z', 'w_phi', 'w_theta', 'w_psi'), old.slope, new.slope)
        self.controller = new

    def finish(self, executor):
        """Say what the flight was (run_node calls this once spinning ends)."""
        c = self.counters
        self.get_logger().info(
            f'states answered {c["commands"]}, skipped {c["superseded_states"]} (superseded by '
            f'a newer one), stale {c["stale_states"]}, future {c["future_states"]}, repeated '
            f'{c["repeated_states"]}; references extrapolated {c["extrapolated_references"]}, '
            f'position holds {c["holds"]}, references rejected '
            f'{c["references_rejected"]}; reference source '
            f'{self.reference_sub.arbiter.followed_name() or "none"}, '
            f'{self.reference_sub.arbiter.summary()}')
        self._publish_diagnostics()
        if self.clock_reader is not None:
            self.clock_reader.destroy()
        self.reference_sub.destroy()

    def _publish_diagnostics(self):
        c = self.counters
        values = {'time_mode': self.params['graph'].time_mode,
                  'holding_position': str(self.hold is not None),
                  'state_missing': str(self.state_watch.missing)}
        values.update({k: str(c[k]) for k in (
            'states', 'commands', 'superseded_states', 'repeated_states', 'old_states',
            'stale_states', 'future_states', 'references_rejected',
            'reference_waits', 'reference_timeouts', 'extrapolated_references', 'holds',
            'state_timeouts')})
        values.update(reference_source=self.reference_sub.arbiter.followed_name(),
                      references_refused=str(self.reference_sub.arbiter.refused_total))
        if self.controller.gains():
            values.update({n: f'{v:.6g}' for n, v in zip(
                self.labels[1:], self.controller.gains())})
        warn = self.hold is not None or self.state_watch.missing
        self.diagnostics_pub.publish(messages.diagnostics(
            'smc_nn_controller_node: controller', 'holding position' if self.hold is not None
            else 'no state' if self.state_watch.missing else 'tracking', warn, values,
            self.get_clock().now().to_msg()))


def main(args=None):
    """Run smc_nn_controller_node; use_sim_time defaults to true (a later -p overrides it)."""
    return run_node(ControllerNode, 'smc_nn_controller_node', args, use_sim_time=True)


if __name__ == '__main__':
    raise SystemExit(main())
