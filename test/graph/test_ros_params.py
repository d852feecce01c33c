"""ROS parameter declarations from the ParamGroup tables (no graph, one node in-process)."""

from graph_harness import next_domain
import pytest
from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.ros.parameters import default_args, GroupSpec, LiveParameters


@pytest.fixture
def node():
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain(),
               signal_handler_options=SignalHandlerOptions.NO,
               args=['test', '--ros-args', '-p', 'disturbance.gain_a:=1',
                     '-p', 'trajectory.kind:=spiral'])
    n = rclpy.create_node('params_test', context=context)
    yield n
    n.destroy_node()
    context.try_shutdown()


def test_declare_describe_validate(node):
    from quad_smc_nn.core.params import DisturbanceParams, TrajectoryParams
    from rclpy.parameter import Parameter
    seen = []
    live = LiveParameters(node, (GroupSpec(DisturbanceParams, runtime=('gain_a',)),
                                 GroupSpec(TrajectoryParams)),
                          {'disturbance': seen.append})
    assert live['disturbance'].gain_a == 1.0  # an integer override taken as the float
    assert live['trajectory'].kind == 'spiral'
    d = node.describe_parameter('disturbance.gain_a')
    assert '1/s^2' in d.description and not d.read_only
    assert d.floating_point_range[0].from_value == -100.0
    assert node.describe_parameter('disturbance.seed').integer_range[0].to_value == 2**31 - 1
    assert 'circle' in node.describe_parameter('trajectory.kind').additional_constraints
    assert node.describe_parameter('disturbance.gain_b').read_only
    ok = node.set_parameters([Parameter('disturbance.gain_a', value=2)])[0]
    assert ok.successful and live['disturbance'].gain_a == 2.0 and seen[-1].gain_a == 2.0
    out_of_range = node.set_parameters([Parameter('disturbance.gain_a', value=500.0)])[0]
    assert not out_of_range.successful and 'disturbance.gain_a' in out_of_range.reason
    assert live['disturbance'].gain_a == 2.0
    fixed = node.set_parameters([Parameter('disturbance.gain_b', value=1.0)])[0]
    assert not fixed.successful and 'read-only' in fixed.reason


def test_bad_start_value_is_one_line(node):
    from quad_smc_nn.core.params import SimParams
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=next_domain(),
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO,
               args=['t', '--ros-args', '-p', 'sim.control_rate:=300.0',
                     '-p', 'sim.duration:=-1.0'])
    bad = rclpy.create_node('bad', context=context)
    try:
        with pytest.raises(ParameterError, match='sim.duration: -1.0 is below the minimum'):
            LiveParameters(bad, (GroupSpec(SimParams),))
    finally:
        bad.destroy_node()
        context.try_shutdown()


def test_default_args_are_defaults():
    argv = default_args(['prog', '--ros-args', '-p', 'use_sim_time:=false'], use_sim_time=True)
    assert argv[:5] == ['prog', '--ros-args', '-p', 'use_sim_time:=true', '--']
    assert argv[-1] == 'use_sim_time:=false'
