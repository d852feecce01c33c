"""The orchestrator's bag check: unique sample stamps 0..N on every per-sample topic."""

from bringup_scripts.bag_check import check_samples, LOCKSTEP, MissingSamples, REALTIME
import pytest
from quad_smc_nn.bag.writer import BagWriter
from quad_smc_nn.core.params import SimParams
from quad_smc_nn.core.trajectories import Hover
from quad_smc_nn.ros import topics, wire

SIM = SimParams(duration=0.2, control_rate=250.0)  # N = 50
TYPES = {topics.ODOM: 'nav_msgs/msg/Odometry', topics.CLOCK: 'rosgraph_msgs/msg/Clock',
         topics.DISTURBANCE: 'geometry_msgs/msg/WrenchStamped',
         topics.CONTROL_INPUTS: 'geometry_msgs/msg/WrenchStamped',
         topics.REFERENCE: 'trajectory_msgs/msg/MultiDOFJointTrajectory',
         topics.COMMAND: 'sensor_msgs/msg/JointState',
         topics.TELEMETRY: 'std_msgs/msg/Float64MultiArray'}
ENCODE = {
    topics.ODOM: lambda t: wire.state_to_odometry_cdr([0.0] * 12, t)[0],
    topics.CLOCK: wire.clock_cdr,
    topics.DISTURBANCE: lambda t: wire.disturbance_to_wrench_cdr((0.0,) * 7, 2.0, (1.0,) * 3,
                                                                 [0.0] * 12, t),
    topics.CONTROL_INPUTS: lambda t: wire.inputs_to_wrench_cdr((0.0,) * 4, 0.45, t),
    topics.REFERENCE: lambda t: wire.reference_to_trajectory_cdr(Hover().sample(t), t),
    topics.COMMAND: lambda t: wire.rotor_speeds_to_joint_state_cdr(
        (1.0,) * 4, int(round(t * 1e9))),
    topics.TELEMETRY: lambda t: wire.TelemetryEncoder(('stamp', 'u1'))({'demand': (1.0,)}, t),
}


def write_bag(path, samples, resend=()):
    """Write a bag with samples[topic] (indices) on each topic; ``resend`` repeats some."""
    with BagWriter(str(path)) as writer:
        for topic, type_name in TYPES.items():
            writer.add_topic(topic, type_name)
        for topic, indices in samples.items():
            for k in list(indices) + list(resend):
                writer.write(topic, ENCODE[topic](k / SIM.control_rate))
    return str(path)


def complete(required):
    last = int(round(SIM.duration * SIM.control_rate))
    return {topic: range(last + offset + 1) for topic, offset in required.items()}


@pytest.mark.parametrize('mode, required', [('lockstep', LOCKSTEP), ('realtime', REALTIME)])
def test_a_complete_bag_passes(tmp_path, mode, required):
    counts = check_samples(write_bag(tmp_path / 'bag', complete(required)), SIM, mode)
    assert counts == {t: len(r) for t, r in complete(required).items()}


@pytest.mark.parametrize('topic', sorted(LOCKSTEP))
def test_one_missing_sample_fails_with_the_topic_and_the_stamp(tmp_path, topic):
    samples = complete(LOCKSTEP)
    samples[topic] = [k for k in samples[topic] if k != 17]
    with pytest.raises(MissingSamples, match=rf'{topic} lacks the sample of t = 0\.068 s '
                       r'\(k = 17; 1 of samples'):
        check_samples(write_bag(tmp_path / 'bag', samples), SIM, 'lockstep')


def test_resends_do_not_stand_in_for_a_missing_sample(tmp_path):
    samples = complete(LOCKSTEP)
    samples[topics.CLOCK] = [k for k in samples[topics.CLOCK] if k != 49]
    # As many messages as a complete topic has, by resending sample 3.
    with pytest.raises(MissingSamples, match=r'/clock lacks the sample of t = 0\.196 s'):
        check_samples(write_bag(tmp_path / 'bag', samples, resend=(3,)), SIM, 'lockstep')


def test_the_last_sample_is_required_on_the_sims_own_streams(tmp_path):
    samples = complete(REALTIME)
    samples[topics.DISTURBANCE] = range(50)  # 0..N-1: the final state's is missing
    with pytest.raises(MissingSamples, match=r'/quad/disturbance lacks the sample of t = '
                       r'0\.200 s \(k = 50'):
        check_samples(write_bag(tmp_path / 'bag', samples), SIM, 'realtime')
