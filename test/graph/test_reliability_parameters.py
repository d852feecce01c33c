"""
Reliability: bad parameters, at start (exit 2, one line) and at runtime (refused).

Table-driven over every node: wrong type, out of range, NaN, negative mass or rates,
unknown choices, a control rate that does not divide the physics rate, a bad time mode.
test_graph_parameters_faults.py has one start-up case per node and three runtime ones;
these extend them.
"""

import subprocess

import graph_harness as gh
import pytest

NAN = '.nan'  # YAML for a float NaN (ros_args passes a str through unchanged)
BAD_START = [
    ('quad_sim_node', {'sim.physics_rate': 'fast'}, 'sim.physics_rate'),
    ('quad_sim_node', {'sim.physics_rate': -1000.0}, 'sim.physics_rate'),
    ('quad_sim_node', {'sim.control_rate': 300.0}, 'control_rate'),
    ('quad_sim_node', {'vehicle.mass': -2.0}, 'vehicle.mass'),
    ('quad_sim_node', {'vehicle.mass': NAN}, 'vehicle.mass'),
    ('quad_sim_node', {'graph.time_mode': 'fast'}, 'graph.time_mode'),
    ('quad_sim_node', {'disturbance.gain_a': 500.0}, 'disturbance.gain_a'),
    ('quad_sim_node', {'sim_node.path_length': 1.5}, 'sim_node.path_length'),
    ('quad_sim_node', {'sim_node.command_timeout': -0.5}, 'sim_node.command_timeout'),
    ('trajectory_node', {'trajectory.kind': 3}, 'trajectory.kind'),
    ('trajectory_node', {'trajectory.hover_z': -1.0}, 'trajectory.hover_z'),
    ('trajectory_node', {'trajectory.hover_yaw': NAN}, 'trajectory.hover_yaw'),
    ('trajectory_node', {'sim.control_rate': 300.0}, 'control_rate'),
    ('smc_nn_controller_node', {'controller.kind': 'lqr'}, 'controller.kind'),
    ('smc_nn_controller_node', {'graph.time_mode': 'fast'}, 'graph.time_mode'),
    ('smc_nn_controller_node', {'vehicle.mass': -2.0}, 'vehicle.mass'),
    ('smc_nn_controller_node', {'vehicle.thrust_to_weight': NAN}, 'vehicle.thrust_to_weight'),
    ('smc_nn_controller_node', {'sim.control_rate': 300.0}, 'control_rate'),
    ('smc_nn_controller_node', {'controller.tilt_limit': 'steep'}, 'controller.tilt_limit'),
    ('smc_nn_controller_node', {'controller_node.state_timeout': -1.0},
     'controller_node.state_timeout'),
    # A group per controller: an old flat name is refused naming the new one; the selected
    # controller's group is validated at start.
    ('smc_nn_controller_node', {'controller.k1': 3.0}, 'controller.k1 is now smc.k1'),
    ('smc_nn_controller_node', {'controller.pid_position_kp': 3.0},
     'controller.pid_position_kp is now pid.position_kp'),
    ('smc_nn_controller_node', {'controller.kind': 'pid', 'pid.position_kp': -1.0},
     'pid.position_kp'),
    ('smc_nn_controller_node', {'controller.kind': 'ismc_adaptive', 'ismc.boundary_z': 0.0},
     'ismc.boundary_z'),
    ('mcap_recorder_node', {}, 'output'),
    ('mcap_recorder_node', {'compression': 'gzip'}, 'compression'),
    ('mcap_recorder_node', {'chunk_size': 10}, 'chunk_size'),
    ('mcap_recorder_node', {'chunk_size': 'big'}, 'chunk_size'),
    ('mcap_recorder_node', {'discovery_period': NAN}, 'discovery_period'),
    ('mcap_recorder_node', {'executor': 'multi'}, 'executor'),
]


def _reason_lines(err):
    return [line for line in err.splitlines() if 'RTPS_TRANSPORT_SHM' not in line]


@pytest.mark.parametrize('node, params, name', BAD_START,
                         ids=[f'{n}-{next(iter(p), "output")}-{list(p.values())}'
                              for n, p, _ in BAD_START])
def test_bad_value_at_start_exits_2_naming_it(node, params, name, tmp_path):
    if node == 'mcap_recorder_node' and params:
        params = {'output': str(tmp_path / 'bag'), **params}
    code, out, err = gh.run_once(node, params, gh.next_domain())
    lines = _reason_lines(err)
    assert code == 2, (out, err)
    assert len(lines) == 1 and name in lines[0] and 'Traceback' not in err, err
    assert not (tmp_path / 'bag').exists()


# Runtime: (node, values, words in the reason). One running process per node kind.
BAD_RUNTIME = {
    'quad_sim_node': [
        ({'sim_node.command_timeout': -1.0}, 'command_timeout'),
        ({'sim_node.lockstep_on_timeout': 'panic'}, 'lockstep_on_timeout'),
        ({'disturbance.wind_x': float('nan')}, 'wind_x'),
        ({'disturbance.gain_b': 'strong'}, 'Wrong parameter type'),  # rclpy's own check
        ({'sim.physics_rate': 2000.0}, 'read-only'),
        ({'graph.time_mode': 'realtime'}, 'read-only'),
    ],
    'trajectory_node': [
        ({'trajectory.kind': 'square'}, 'trajectory.kind'),
        ({'trajectory.hover_z': -3.0}, 'hover_z'),
        ({'trajectory.time_offset': float('nan')}, 'time_offset'),
        ({'sim.control_rate': 300.0}, 'read-only'),
    ],
    'smc_nn_controller_node': [
        ({'controller.kind': 'pid'}, 'read-only'),
        ({'controller.tilt_limit': 120.0}, 'tilt_limit'),
        ({'smc.w_min': 300.0}, 'w_max'),
        ({'smc.eta_z': float('nan')}, 'eta_z'),
        ({'smc.adaptation': 'continuous'}, 'read-only'),
        ({'pid.position_kp': 5.0}, 'undeclared'),  # only the selected controller's group
        ({'controller_node.reference_wait': -1.0}, 'reference_wait'),
        ({'vehicle.mass': -1.0}, 'read-only'),
    ],
    'mcap_recorder_node': [
        ({'compression': 'zstd'}, 'read-only'),
        ({'chunk_size': 1024}, 'read-only'),
    ],
}
GOOD_RUNTIME = {
    'quad_sim_node': {'disturbance.wind_y': 0.5},
    'trajectory_node': {'trajectory.kind': 'hover'},
    'smc_nn_controller_node': {'smc.k1': 12.0},  # a retune
}


def test_bad_values_at_runtime_are_refused_and_every_node_keeps_answering(tmp_path):
    domain = gh.next_domain()
    observer = gh.Observer(domain, [])
    processes = {}
    try:
        for node in BAD_RUNTIME:
            params = {'output': str(tmp_path / 'bag')} if node == 'mcap_recorder_node' else {}
            processes[node] = subprocess.Popen(
                [str(gh.VENV / 'bin' / node), *gh.ros_args(params)], env=gh.node_env(domain),
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        for node, cases in BAD_RUNTIME.items():
            for values, words in cases:
                result = observer.set_parameters(node, values)[0]
                assert not result.successful, (node, values)
                assert words in result.reason, (node, values, result.reason)
            assert processes[node].poll() is None, node
            if node in GOOD_RUNTIME:  # still answering, and still accepting good values
                result = observer.set_parameters(node, GOOD_RUNTIME[node])[0]
                assert result.successful, (node, result.reason)
        for node, proc in processes.items():
            assert proc.poll() is None, node
    finally:
        for proc in processes.values():
            proc.terminate()
        errors = {node: proc.communicate(timeout=20)[1] for node, proc in processes.items()}
        observer.close()
    for node, err in errors.items():
        assert 'Traceback' not in err, (node, err)
