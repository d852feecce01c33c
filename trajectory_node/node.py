"""
trajectory_node: the reference (:mod:`quad_smc_nn.core.trajectories`) as a ROS 2 node.

It follows /clock: every ``trajectory_node.poll_period`` (2 ms wall) it reads the newest
/clock (best effort, keep last 1, on a reader no executor spins: one wake-up per
period, not one per tick) and publishes, once each, the reference samples up to
``trajectory_node.lead`` (0.04 s: 10 samples at 250 Hz; one control period at least)
ahead of that time, stamped with their own sample time, so that a trajectory node
late by a poll, or starved of CPU for a while, still finds the controller covered.
After a gap (the node was busy or frozen) it reads /clock again for a moment (the
ticks queued meanwhile come oldest first), then publishes for the newest tick and the
missed samples of the last ``trajectory_node.backlog`` (0.1 s: the controller answers
states up to ``controller_node.state_timeout`` old), never a replay of older ones,
which the controller could not use. In lockstep the reference for t_k is therefore on
its way while the plant still steps towards t_k, and the critical path of a control
cycle is the state and the command only. A /clock that stands still for RESEND s wall
(the sim waits, and republishes) makes it publish the current sample and those ahead
again, so a lost reference cannot stall the graph.
"""

import time

from quad_smc_nn.core.params import SimParams, TrajectoryParams
from quad_smc_nn.core.trajectories import make_trajectory
from quad_smc_nn.protocols.control import STALL
from quad_smc_nn.ros import topics, wire
from quad_smc_nn.ros.clock_reader import ClockReader, NodeClockFeed
from quad_smc_nn.ros.markers import reference_markers
from quad_smc_nn.ros.parameters import LiveParameters, NODE_PARAMETERS
from quad_smc_nn.ros.peers import SingleClock
from quad_smc_nn.ros.runtime import run_node
from quad_smc_nn.ros.writers import GraphWriter, writer_depth
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

PARAMETERS = NODE_PARAMETERS['trajectory_node']
# A /clock that goes back to at most this (ns) is a restarted sim; further back, a late tick.
RESTART = 500_000_000
# A /clock standing still this long (s wall) is republished by a waiting sim: publish again.
RESEND = 0.1
IDLE_POLL = 0.02  # s wall: how often /clock is looked for before its first tick


class TrajectoryNode(Node):
    """Publish /quad/reference at the control rate, in sim time."""

    def __init__(self):
        super().__init__('trajectory_node')
        self.params = LiveParameters(self, PARAMETERS, {'trajectory': self._rebuild,
                                                        'viz': self._set_viz})
        self.realtime_priority = self.params['graph'].realtime_priority  # run_node applies it
        sim: SimParams = self.params['sim']
        self.period, self.rate = sim.control_period, sim.control_rate
        # Samples published ahead of /clock: trajectory_node.lead, one control period at least.
        self.lead = max(1, int(round(self.params['trajectory_node'].lead * self.rate)))
        # After a /clock gap: the samples missed in the last trajectory_node.backlog.
        self.backlog = int(round(self.params['trajectory_node'].backlog * self.rate))
        self.trajectory = make_trajectory(self.params['trajectory'])
        self.publisher = GraphWriter(self, MultiDOFJointTrajectory, topics.REFERENCE,
                                     writer_depth(self.params['graph'], self.rate))
        # CDR bytes in and out: quad_smc_nn/ros/wire.py. The newest /clock, read each poll.
        self.clock_reader = ClockReader(self.context, f'_{self.get_name()}_clock')
        self.markers_pub = self.create_publisher(MarkerArray, topics.MARKERS,
                                                 topics.qos(topics.MARKERS))
        self.marker_rate = self.params['viz'].marker_rate
        self.next_markers = 0.0  # wall time of the next reference markers
        self.published = -1  # last sample index published
        self.last_clock = None
        self.single_clock = SingleClock(self)
        self.node_clock = NodeClockFeed(self)  # fed from the polls: no /clock callback
        self.still_since = time.monotonic()  # when /clock last changed (wall)
        self.last_poll = time.monotonic()  # wall time of the previous poll
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self.single_clock.check, clock=steady)
        # Until the first /clock (a graph brought up before its sim), look every IDLE_POLL s
        # only: waiting at poll_period took 40 ms of CPU a second here, now 12 ms.
        self.steady = steady
        self.poll_timer = self.create_timer(IDLE_POLL, self._poll, clock=steady)
        self.polling_fast = False

    def _poll(self):
        """Read the newest /clock; publish what it calls for (nothing when it stood still)."""
        wall = time.monotonic()
        stalled = wall - self.last_poll > STALL
        self.last_poll = wall
        ns = self.clock_reader.now()
        if not self.clock_reader.seen:
            return
        if not self.polling_fast:
            self.polling_fast = True
            self.destroy_timer(self.poll_timer)
            self.poll_timer = self.create_timer(self.params['trajectory_node'].poll_period,
                                                self._poll, clock=self.steady)
        if stalled:  # frozen or starved: else the frozen window's samples could go out
            ns = self.clock_reader.fresh(ns)
        if ns == self.last_clock:
            wall = time.monotonic()
            if wall - self.still_since < RESEND:
                return
            self.still_since = wall  # the sim waits and republishes: so do we
        else:
            self.still_since = time.monotonic()
        self._on_clock(ns)

    def _on_clock(self, ns: int):
        self.node_clock.set_time(ns)
        current = topics.sample_index(ns, self.rate)
        if self.last_clock is not None and ns < self.last_clock:
            if ns > RESTART:  # an older tick handed on late (after a freeze): nothing new
                return
            self.published = -1  # the sim restarted
        if self.published < 0:
            first = current
        else:
            first = max(self.published + 1, current - self.backlog)
        if ns == self.last_clock:
            first = current  # a resend: the controller may have missed these
        self.last_clock = ns
        for k in range(first, current + self.lead + 1):
            t = k * self.period
            self.publisher.publish(wire.reference_to_trajectory_cdr(self.trajectory.sample(t), t))
        self.published = max(self.published, current + self.lead)
        now = time.monotonic()
        if self.marker_rate and now >= self.next_markers:
            self.next_markers = now + 1.0 / self.marker_rate
            t = current * self.period
            ref = self.trajectory.sample(t)
            self.markers_pub.publish(reference_markers(ref.position, ref.yaw, t))

    def destroy_node(self):
        """Destroy the /clock reader's node too."""
        self.clock_reader.destroy()
        return super().destroy_node()

    def _rebuild(self, params: TrajectoryParams):
        self.trajectory = make_trajectory(params)

    def _set_viz(self, viz):
        self.marker_rate = viz.marker_rate


def main(args=None):
    """Run trajectory_node; use_sim_time defaults to true (a later -p overrides it)."""
    return run_node(TrajectoryNode, 'trajectory_node', args, use_sim_time=True)


if __name__ == '__main__':
    raise SystemExit(main())
